"""ConditionalPathPoints, which MuJoCo cannot switch off, fitted to keep OpenSim's moment arms.

OpenSim drops a ConditionalPathPoint from the path while its coordinate is outside the point's
range. Kept as a fixed site it bends the path where OpenSim's runs straight. Instead the point
becomes a site on a massless carrier body on its own body, at its location, moved by three slides
that follow the point's coordinate through polynomials (MuJoCo joint equalities, degree <= 4).

The polynomials are fitted by least squares so that the muscle's moment arm about every coordinate
it spans, and lightly its length, match OpenSim's over a sweep of each coordinate's range (the
others at their defaults), each sweep weighed by the bar its pair is held to. A quartic cannot
switch a point off, so the fit is a compromise, started from three places and kept from the best:
the fixed point; OpenSim's own path (the point at its location while active, on the straight
segment between its active neighbours while not); and the same with the inactive point on the
neighbour that moves least relative to it (on its own body: not at all), which keeps the carrier
off the path's way whatever the other coordinates do. The fixed point is the fallback: a fit never
makes a muscle worse. A wrapped muscle keeps its points fixed (its IR path has no wraps to fit
against)."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from mbuild.core.model import Body, Coupling, Dof, Inertial, Joint, Model, Waypoint
from mbuild.core.kinematics import Kinematics, MusclePaths, moment_arm_bar

N_SWEEP = 31  # not the validation's 21 (they share 11): the fit also sees between the points it is checked at
LENGTH_WEIGHT = 0.3  # lengths count less than moment arms (as in io/wrapping.py)
DEGREE = 4
PASSES = 2  # over a muscle's points: the first fitted, refitted once the others are
ACTIVE_TOL = 1e-9  # a coordinate this close to a point's range counts as in it (a [0, 0] range on a coupled one)
MAX_STEP = 0.02  # m: the largest change of one Chebyshev coefficient of a slide in one fitting step


def fit_conditional(opensim, osim, state, model: Model, pending: list[dict], notes, min_mass, min_inertia,
                    armature_per_n: float) -> None:
    """`pending`: per conditional point {muscle, index, point, body, location, driver, coordinate, range}
    (a driver is the independent coordinate its coordinate follows). Rewrites those waypoints onto
    fitted carriers."""
    by_muscle: dict[str, list[dict]] = {}
    for p in pending:
        by_muscle.setdefault(p["muscle"], []).append(p)
    for mname, points in by_muscle.items():
        _add_carriers(model, model.muscles[mname], points, min_mass, min_inertia, armature_per_n)
    index = {n: i for i, n in enumerate(model.dof_names())}
    sweeps = {}
    for mname, points in by_muscle.items():
        drivers = sorted({p["driver"] for p in points})
        # every coordinate the muscle spans is swept: a carrier displaced at the driver's default
        # also moves the moment arms about the others
        spanned = model.spanned_dofs([w.body for w in model.muscles[mname].waypoints])
        sweeps[mname] = drivers + [d for d in spanned if d not in drivers and d not in model.couplings]
    samples = _opensim_samples(osim, state, model, sweeps, index)
    for mname, points in by_muscle.items():
        with threadpool_limits(1):  # small matrices: BLAS threads only contend (100x slower on 2 loaded cores)
            rms0, rms = _fit_muscle(model, model.muscles[mname], points, samples[mname], index)
        for p in points:
            for n in notes.conditional_points:
                if n["muscle"] == mname and n["point"] == p["point"]:
                    n["how"] = ("site on a massless carrier body whose slides follow the coordinate by "
                                "polynomials fitted to OpenSim's moment arms")
                    n["moment_arm_rms_m"] = {"fixed point": rms0, "fitted": rms}
        # the carrier's slide range: what its polynomial spans over the driver's range
        for p in points:
            lo, hi = _driver_range(model, p["driver"])
            for dof in (f"{mname}_{p['point']}_{a}" for a in "xyz"):
                v = np.polynomial.polynomial.polyval(np.linspace(lo, hi, 201), model.couplings[dof].coefs)
                d = next(x for x in model.joints[f"{mname}_{p['point']}"].dofs if x.name == dof)
                d.lower, d.upper = float(v.min()), float(v.max())


def _add_carriers(model: Model, m, points: list[dict], min_mass, min_inertia, armature_per_n) -> None:
    arm = model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})
    for p in points:
        carrier = f"{m.name}_{p['point']}"
        dofs = []
        for k, axis in enumerate("xyz"):
            dof = f"{carrier}_{axis}"
            dofs.append(Dof(dof, np.eye(3)[k], -0.05, 0.05, kind="slide", limited=False))
            model.couplings[dof] = Coupling(dof, p["driver"], np.zeros(DEGREE + 1),
                                            f"ConditionalPathPoint {p['point']} of {m.name} (fitted)")
            arm[dof] = armature_per_n * m.f_max
        model.bodies[carrier] = Body(carrier, "conditional_point", None,
                                     Inertial(min_mass, np.zeros(3), np.eye(3) * min_inertia))
        model.joints[carrier] = Joint(f"{carrier}_joint", p["body"], carrier, np.asarray(p["location"]),
                                      np.eye(3), dofs)
        m.waypoints[p["index"]] = Waypoint(carrier, np.zeros(3))


def _opensim_samples(osim, state, model: Model, sweeps: dict[str, list[str]], index: dict) -> dict:
    """Per muscle: poses Q (one row per sample), the swept DoF's column per row, and OpenSim's moment
    arm and length there. Each coordinate swept over N_SWEEP points of its range, the others at their
    defaults; OpenSim posed once per sample for all the muscles that sweep that coordinate."""
    cs = osim.getCoordinateSet()
    independent = [c for c in cs if not c.isDependent(state)]
    muscles = osim.getMuscles()
    base = model.pose_vector({n: v for n, v in model.poses.get("rest", {}).items() if n in index})
    out = {m: {"Q": [], "cols": [], "r": [], "L": []} for m in sweeps}
    for d in sorted({d for ds in sweeps.values() for d in ds}):
        users = [m for m, ds in sweeps.items() if d in ds]
        c = cs.get(d)
        for x in np.linspace(c.getRangeMin(), c.getRangeMax(), N_SWEEP):
            for other in independent:
                other.setValue(state, other.getDefaultValue(), False)
            c.setValue(state, float(x), False)
            if osim.getConstraintSet().getSize():
                osim.assemble(state)
            osim.realizePosition(state)
            q = base.copy()
            q[index[d]] = x
            for mname in users:
                mu = muscles.get(mname)
                o = out[mname]
                o["r"].append(mu.computeMomentArm(state, c))
                o["L"].append(mu.getLength(state))
                o["Q"].append(q)
                o["cols"].append(index[d])
    return {m: {k: np.array(v) for k, v in o.items()} for m, o in out.items()}


def _fit_muscle(model: Model, m, points: list[dict], sample: dict, index: dict) -> tuple[float, float]:
    """Fit one muscle's carriers; returns the moment arms' RMS error with the fixed points and fitted."""
    Q, cols, target_r, target_L = sample["Q"], sample["cols"], sample["r"], sample["L"]
    # each sweep weighed by the bar its pair is held to (5 % of its peak, at least 0.1 mm): a small
    # moment arm about one coordinate counts as much as a large one about another
    weight = np.empty(len(Q))
    for col in np.unique(cols):
        rows = cols == col
        weight[rows] = 1.0 / moment_arm_bar(float(np.max(np.abs(target_r[rows]))))
    kin = Kinematics(model, only=[w.body for w in m.waypoints])  # the muscle's bones alone
    paths = MusclePaths(kin, [m])

    def moment_arms():
        L, dL = paths.lengths_and_derivatives(Q)
        return -dL[np.arange(len(Q)), 0, cols], L[:, 0]

    def cost():
        r, L = moment_arms()
        c = float(np.sum((weight * (r - target_r)) ** 2 + (LENGTH_WEIGHT * weight * (L - target_L)) ** 2))
        return c if np.isfinite(c) else np.inf  # carriers on their neighbours: no direction there

    r_fixed, _ = moment_arms()
    rms0 = float(np.sqrt(np.mean((r_fixed - target_r) ** 2)))
    spans = [_driver_range(model, p["driver"]) for p in points]
    zero = [np.zeros(3 * (DEGREE + 1)) for _ in points]
    best = (cost(), zero)
    # starts: the fixed points, and OpenSim's path (each point where OpenSim puts it: on the straight
    # segment between its active neighbours while inactive) in two forms; the lowest cost wins (a
    # quartic cannot switch a point off, so which compromise fits best differs from muscle to muscle)
    for start in (zero, *(straight_start(model, kin, m, points, Q, index, onto) for onto in (False, True))):
        for p, theta, span in zip(points, start, spans):
            _set_coefs(model, m.name, p, theta, span)
        for k in [k for _ in range(PASSES) for k in range(len(points))]:
            _fit_point(model, kin, paths, m, points[k], Q, cols, weight, target_r, target_L, index)
        c = cost()
        if c < best[0]:
            best = (c, [_chebyshev(model, [f"{m.name}_{p['point']}_{a}" for a in "xyz"], *span)
                        for p, span in zip(points, spans)])
    for p, theta, span in zip(points, best[1], spans):
        _set_coefs(model, m.name, p, theta, span)
    r, _ = moment_arms()
    return rms0, float(np.sqrt(np.mean((r - target_r) ** 2)))


def _fit_point(model: Model, kin, paths, m, p: dict, Q, cols, weight, target_r, target_L, index) -> None:
    """One point's slides, the others as fitted so far: the path's length and moment arm as closed
    forms of the point's displacement (the segments to its neighbours), so the fit costs no kinematics."""
    dofs = [f"{m.name}_{p['point']}_{a}" for a in "xyz"]
    lo, hi = _driver_range(model, p["driver"])
    theta0 = _chebyshev(model, dofs, lo, hi)
    for dof in dofs:
        model.couplings[dof].coefs = np.zeros(DEGREE + 1)
    j = p["index"]
    L0, dL0 = paths.lengths_and_derivatives(Q)
    L0, dL0 = L0[:, 0], dL0[np.arange(len(Q)), 0, cols]
    bi = kin.index[p["body"]]
    h = 1e-7
    Qh = Q.copy()
    Qh[np.arange(len(Q)), cols] += h

    def neighbours(QQ):
        R, P = kin.forward(QQ)
        out = []
        for k in (j - 1, j + 1):
            if 0 <= k < len(m.waypoints):
                w = m.waypoints[k]
                x = np.einsum("pij,j->pi", R[:, kin.index[w.body]], w.point) + P[:, kin.index[w.body]]
                out.append(np.einsum("pji,pj->pi", R[:, bi], x - P[:, bi]))  # in the body's frame
        return out

    nb, nbh = neighbours(Q), neighbours(Qh)
    dnb = [(y - x) / h for x, y in zip(nb, nbh)]
    c0 = np.asarray(p["location"], float)
    on_driver = (cols == index[p["driver"]]).astype(float)
    x_driver = Q[:, index[p["driver"]]]
    u = (2 * x_driver - lo - hi) / (hi - lo) if hi > lo else np.zeros_like(x_driver)
    # the displacement and its rate over the sweep are linear in the Chebyshev coefficients
    B = np.polynomial.chebyshev.chebvander(u, DEGREE)
    scale = 2.0 / (hi - lo) if hi > lo else 0.0
    D = np.stack([np.polynomial.chebyshev.chebval(u, np.polynomial.chebyshev.chebder(np.eye(DEGREE + 1)[k]))
                  for k in range(DEGREE + 1)], axis=1) * (scale * on_driver)[:, None]

    def local(delta, ddelta):
        Lc, dLc = 0.0, 0.0
        for x, dx in zip(nb, dnb):
            v = x - (c0 + delta)
            n = np.maximum(np.linalg.norm(v, axis=1), 1e-12)  # a point fitted onto its neighbour
            Lc = Lc + n
            dLc = dLc + np.einsum("pi,pi->p", v / n[:, None], dx - ddelta)
        return Lc, dLc

    zero = np.zeros((len(Q), 3))
    Lc0, dLc0 = local(zero, zero)

    def residuals(theta):
        T = theta.reshape(3, DEGREE + 1).T
        Lc, dLc = local(B @ T, D @ T)
        L = L0 - Lc0 + Lc
        r = -(dL0 - dLc0 + dLc)
        return np.concatenate([weight * (r - target_r), LENGTH_WEIGHT * weight * (L - target_L)])

    def jacobian(theta):
        """d residuals / d theta in closed form: per neighbour, the segment's unit vector u and
        length n give dn/d(delta) = -u and d(u . w)/d(delta) = -(w - u (u . w)) / n, w its rate."""
        T = theta.reshape(3, DEGREE + 1).T
        delta, dd = B @ T, D @ T
        gL, gr, grd = (np.zeros((len(Q), 3)) for _ in range(3))
        for x, dx in zip(nb, dnb):
            v = x - (c0 + delta)
            n = np.maximum(np.linalg.norm(v, axis=1), 1e-12)[:, None]
            u, w = v / n, dx - dd
            gL -= u
            gr -= (w - u * np.einsum("pi,pi->p", u, w)[:, None]) / n
            grd -= u
        JL = (gL[:, :, None] * B[:, None, :]).reshape(len(Q), -1)
        JdL = (gr[:, :, None] * B[:, None, :] + grd[:, :, None] * D[:, None, :]).reshape(len(Q), -1)
        return np.vstack([-weight[:, None] * JdL, LENGTH_WEIGHT * weight[:, None] * JL])

    _set_coefs(model, m.name, p, gauss_newton(residuals, theta0, jacobian=jacobian), (lo, hi))


def gauss_newton(residuals, theta, iterations: int = 60, step: float = 1e-7, jacobian=None) -> np.ndarray:
    """Least squares by Levenberg-Marquardt, with `jacobian` or else a forward-difference one: the
    residuals are nearly linear in the slides' coefficients, so a few steps reach the minimum
    (scipy's least_squares spends thousands of evaluations on the same)."""
    f = residuals(theta)
    cost = float(f @ f)
    lam = 1e-3
    for _ in range(iterations):
        if jacobian is not None:
            J = jacobian(theta)
        else:
            J = np.empty((f.size, theta.size))
            for k in range(theta.size):
                t = theta.copy()
                t[k] += step
                J[:, k] = (residuals(t) - f) / step
        A, g = J.T @ J, J.T @ f
        # Marquardt's scaling, floored: a coefficient the residuals hardly see (a slide across the
        # path's plane, to first order) must not take a huge step
        D = np.diag(np.diag(A) + 1e-2 * np.mean(np.diag(A)) + 1e-30)
        improved = False
        for _ in range(8):
            delta = np.linalg.solve(A + lam * D, -g)
            delta *= min(1.0, MAX_STEP / max(np.abs(delta).max(), 1e-300))
            trial = theta + delta
            h = residuals(trial)
            if float(h @ h) < cost:
                improved = True
                lam = max(lam / 10, 1e-9)
                break
            lam *= 10
        if not improved:
            break
        gain = cost - float(h @ h)
        theta, f, cost = trial, h, float(h @ h)
        if gain < 1e-4 * cost or cost < 1e-20:
            break
    return theta


def straight_start(model: Model, kin, m, points: list[dict], Q: np.ndarray, index: dict,
                   onto_neighbour: bool) -> list[np.ndarray]:
    """Per conditional point, Chebyshev coefficients (3 x (DEGREE + 1), flat) of a displacement that
    follows OpenSim's path: zero where the point is active; where it is not, onto the straight segment
    between the nearest active points either side (no extra length, as in OpenSim): its foot on it, or
    (`onto_neighbour`) the end that moves least in the point's body over those poses (the same body's:
    not at all), so that one position of the carrier at a driver's value serves every other
    coordinate. Least squares over the poses `Q`."""
    Qc = model.apply_couplings(Q)
    R, P = kin.forward(Q)
    W = len(m.waypoints)
    X = np.stack([np.einsum("pij,j->pi", R[:, kin.index[w.body]], w.point) + P[:, kin.index[w.body]]
                  for w in m.waypoints], axis=1)  # (P, W, 3), the carriers at their locations
    active = np.ones((len(Q), W), bool)
    for p in points:
        if p.get("coordinate") in index:
            v = Qc[:, index[p["coordinate"]]]
            active[:, p["index"]] = (v >= p["range"][0] - ACTIVE_TOL) & (v <= p["range"][1] + ACTIVE_TOL)
    out = []
    for p in points:
        j, bi = p["index"], kin.index[p["body"]]
        c0 = np.asarray(p["location"], float)
        # every waypoint in the point's body frame, relative to the point's location
        Y = np.einsum("pji,pwj->pwi", R[:, bi], X - P[:, bi][:, None]) - c0
        target = np.zeros((len(Q), 3))
        off = np.flatnonzero(~active[:, j])
        choice = {}
        for row in off:
            before = [k for k in range(j) if active[row, k]]
            after = [k for k in range(j + 1, W) if active[row, k]]
            if before and after:
                choice[row] = (before[-1], after[0])
        if choice:
            spread = {}
            for k in {k for pair in choice.values() for k in pair}:
                rows = [row for row, pair in choice.items() if k in pair]
                spread[k] = float(np.sum(np.var(Y[rows, k], axis=0)))
            for row, (ka, kb) in choice.items():
                if onto_neighbour:
                    target[row] = Y[row, min((ka, kb), key=lambda k: (spread[k], k))]
                else:
                    seg = Y[row, kb] - Y[row, ka]
                    t = np.clip(float(-Y[row, ka] @ seg) / max(float(seg @ seg), 1e-300), 0.0, 1.0)
                    target[row] = Y[row, ka] + t * seg
        lo, hi = _driver_range(model, p["driver"])
        x = Q[:, index[p["driver"]]]
        u = (2 * x - lo - hi) / (hi - lo) if hi > lo else np.zeros_like(x)
        out.append(np.concatenate([np.polynomial.chebyshev.chebfit(u, target[:, k], DEGREE) for k in range(3)]))
    return out


def _set_coefs(model: Model, mname: str, p: dict, theta: np.ndarray, span: tuple[float, float]) -> None:
    """The point's three slide polynomials (in the driver's value) from Chebyshev coefficients."""
    for k, a in enumerate("xyz"):
        cheb = np.polynomial.Chebyshev(theta[k * (DEGREE + 1):(k + 1) * (DEGREE + 1)], domain=span)
        coefs = cheb.convert(kind=np.polynomial.Polynomial).coef
        model.couplings[f"{mname}_{p['point']}_{a}"].coefs = np.pad(coefs, (0, DEGREE + 1 - len(coefs)))


def _chebyshev(model: Model, dofs: list[str], lo: float, hi: float) -> np.ndarray:
    """The slides' polynomials back as Chebyshev coefficients over the driver's range (flat)."""
    out = []
    for dof in dofs:
        poly = np.polynomial.Polynomial(model.couplings[dof].coefs)
        c = poly.convert(kind=np.polynomial.Chebyshev, domain=(lo, hi)).coef if hi > lo else poly.coef
        out.append(np.pad(c, (0, DEGREE + 1 - len(c))))
    return np.concatenate(out)


def _driver_range(model: Model, name: str) -> tuple[float, float]:
    d = next(x for x in model.dofs() if x.name == name)
    return d.lower, d.upper
