"""ConditionalPathPoints, which MuJoCo cannot switch off, fitted to keep OpenSim's moment arms.

OpenSim drops a ConditionalPathPoint from the path while its coordinate is outside the point's
range. Kept as a fixed site it bends the path where OpenSim's runs straight. Instead the point
becomes a site on a massless carrier body on its own body, at its location, moved by three slides
that follow the point's coordinate through polynomials (MuJoCo joint equalities, degree <= 4). The
polynomials' coefficients are fitted by least squares so that the muscle's moment arm about that
coordinate, and lightly its length, match OpenSim's over a sweep of the coordinate's range (the
other coordinates at their defaults). They start at zero: the fixed point, which the fit can only
improve on. A wrapped muscle keeps its points fixed (its IR path has no wraps to fit against)."""

from __future__ import annotations

import numpy as np

from ..model import Body, Coupling, Dof, Inertial, Joint, Model, Waypoint

N_SWEEP = 21
LENGTH_WEIGHT = 0.3  # lengths count less than moment arms (as in io/wrapping.py)
DEGREE = 4
MAX_STEP = 0.02  # m: the largest change of one Chebyshev coefficient of a slide in one fitting step


def fit_conditional(opensim, osim, state, model: Model, pending: list[dict], notes, min_mass, min_inertia,
                    armature_per_n: float) -> None:
    """`pending`: per conditional point {muscle, index, point, body, location, driver} (a driver is the
    independent coordinate its coordinate follows). Rewrites those waypoints onto fitted carriers."""
    from ..kinematics import Kinematics, MusclePaths

    by_muscle: dict[str, list[dict]] = {}
    for p in pending:
        by_muscle.setdefault(p["muscle"], []).append(p)
    index = {n: i for i, n in enumerate(model.dof_names())}
    arm = model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})
    for mname, points in by_muscle.items():
        m = model.muscles[mname]
        names = []
        for p in points:
            carrier = f"{mname}_{p['point']}"
            dofs = []
            for k, axis in enumerate("xyz"):
                dof = f"{carrier}_{axis}"
                dofs.append(Dof(dof, np.eye(3)[k], -0.05, 0.05, kind="slide", limited=False))
                model.couplings[dof] = Coupling(dof, p["driver"], np.zeros(DEGREE + 1),
                                                f"ConditionalPathPoint {p['point']} of {mname} (fitted)")
                arm[dof] = armature_per_n * m.f_max
                names.append(dof)
            model.bodies[carrier] = Body(carrier, "conditional_point", None,
                                         Inertial(min_mass, np.zeros(3), np.eye(3) * min_inertia))
            model.joints[carrier] = Joint(f"{carrier}_joint", p["body"], carrier, np.asarray(p["location"]),
                                          np.eye(3), dofs)
            m.waypoints[p["index"]] = Waypoint(carrier, np.zeros(3))
        index = {n: i for i, n in enumerate(model.dof_names())}
        drivers = sorted({p["driver"] for p in points})
        # every coordinate the muscle spans is swept: a carrier displaced at the driver's default
        # also moves the moment arms about the others
        spanned = [d for d in model.spanned_dofs([w.body for w in m.waypoints]) if d not in drivers
                   and d not in model.couplings]
        drivers = drivers + spanned
        # OpenSim's moment arms and lengths over each driver's sweep, the rest at their defaults
        mu = osim.getMuscles().get(mname)
        cs = osim.getCoordinateSet()
        rows, target_r, target_L, cols = [], [], [], []
        base = model.pose_vector({n: v for n, v in model.poses.get("rest", {}).items() if n in index})
        for d in drivers:
            c = cs.get(d)
            grid = np.linspace(c.getRangeMin(), c.getRangeMax(), N_SWEEP)
            for x in grid:
                for other in cs:
                    if not other.isDependent(state):
                        other.setValue(state, other.getDefaultValue(), False)
                c.setValue(state, float(x), False)
                if osim.getConstraintSet().getSize():
                    osim.assemble(state)
                osim.realizePosition(state)
                target_r.append(mu.computeMomentArm(state, c))
                target_L.append(mu.getLength(state))
                q = base.copy()
                q[index[d]] = x
                rows.append(q)
                cols.append(index[d])
        Q = np.array(rows)
        target_r, target_L = np.array(target_r), np.array(target_L)
        cols = np.array(cols)
        kin = Kinematics(model)
        paths = MusclePaths(kin, [m])

        def moment_arms(theta_all=None):
            L, dL = paths.lengths_and_derivatives(Q)
            return -dL[np.arange(len(Q)), 0, cols], L[:, 0]

        r_fixed, _ = moment_arms()
        r0 = np.concatenate([r_fixed - target_r])
        # one point at a time, the others as fitted so far: the path's length and moment arm as
        # closed forms of the point's displacement (the segments to its neighbours), so the fit
        # costs no kinematics
        for p in points:
            dofs = [f"{mname}_{p['point']}_{a}" for a in "xyz"]
            lo, hi = _driver_range(model, p["driver"])
            for dof in dofs:
                model.couplings[dof].coefs = np.zeros(DEGREE + 1)
            j = p["index"]
            L0, dL0 = paths.lengths_and_derivatives(Q)
            L0, dL0 = L0[:, 0], -(-dL0[np.arange(len(Q)), 0, cols])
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

            def local(delta, ddelta):
                Lc, dLc = 0.0, 0.0
                for x, dx in zip(nb, dnb):
                    v = x - (c0 + delta)
                    n = np.linalg.norm(v, axis=1)
                    Lc = Lc + n
                    dLc = dLc + np.einsum("pi,pi->p", v / n[:, None], dx - ddelta)
                return Lc, dLc

            zero = np.zeros((len(Q), 3))
            Lc0, dLc0 = local(zero, zero)
            scale = 2.0 / (hi - lo) if hi > lo else 0.0
            u = (2 * x_driver - lo - hi) / (hi - lo) if hi > lo else np.zeros_like(x_driver)

            def residuals(theta, detail=False):
                T = theta.reshape(3, DEGREE + 1)
                delta = np.stack([np.polynomial.chebyshev.chebval(u, t) for t in T], axis=1)
                dd = np.stack([np.polynomial.chebyshev.chebval(u, np.polynomial.chebyshev.chebder(t)) * scale
                               for t in T], axis=1) * on_driver[:, None]
                Lc, dLc = local(delta, dd)
                L = L0 - Lc0 + Lc
                r = -(dL0 - dLc0 + dLc)
                if detail:
                    return r, L
                return np.concatenate([r - target_r, LENGTH_WEIGHT * (L - target_L)])

            theta = gauss_newton(residuals, np.zeros(3 * (DEGREE + 1)))
            for k, dof in enumerate(dofs):
                cheb = np.polynomial.Chebyshev(theta[k * (DEGREE + 1):(k + 1) * (DEGREE + 1)], domain=(lo, hi))
                coefs = cheb.convert(kind=np.polynomial.Polynomial).coef
                model.couplings[dof].coefs = np.pad(coefs, (0, DEGREE + 1 - len(coefs)))
        r, L = moment_arms()
        rms0 = float(np.sqrt(np.mean(r0 ** 2)))
        rms = float(np.sqrt(np.mean((r - target_r) ** 2)))
        if not rms < rms0:  # the fixed points are the fallback: a fit never makes a muscle worse
            for p in points:
                for a in "xyz":
                    model.couplings[f"{mname}_{p['point']}_{a}"].coefs = np.zeros(DEGREE + 1)
            rms = rms0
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


def gauss_newton(residuals, theta, iterations: int = 60, step: float = 1e-7) -> np.ndarray:
    """Least squares by Levenberg-Marquardt with a forward-difference Jacobian: the residuals are
    nearly linear in the slides' coefficients, so a few steps reach the minimum (scipy's
    least_squares spends thousands of evaluations on the same)."""
    f = residuals(theta)
    cost = float(f @ f)
    lam = 1e-3
    for _ in range(iterations):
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


def _driver_range(model: Model, name: str) -> tuple[float, float]:
    d = next(x for x in model.dofs() if x.name == name)
    return d.lower, d.upper
