"""ConditionalPathPoints, which MuJoCo cannot switch off, fitted to keep OpenSim's moment arms.

OpenSim drops a ConditionalPathPoint from the path while its coordinate is outside the point's
range. Kept as a fixed site it bends the path where OpenSim's runs straight. Instead the point
becomes a site on a massless carrier body on its own body, at its location, moved by three slides
that follow the point's coordinate through polynomials (MuJoCo joint equalities, degree <= 4).

The polynomials are fitted by least squares so that the muscle's moment arm about every coordinate
it spans, and lightly its length, match OpenSim's over a sweep of each coordinate's range (the
others at their defaults) and at random combined poses, each sweep weighed by the bar its pair is
held to; a pair whose sweep shows a length jump no continuous path can follow weighs less. A quartic cannot
switch a point off, so the fit is a compromise, started from three places and kept from the best:
the fixed point; OpenSim's own path (the point at its location while active, on the straight
segment between its active neighbours while not); and the same with the inactive point on the
neighbour that moves least relative to it (on its own body: not at all), which keeps the carrier
off the path's way whatever the other coordinates do. The fixed point is the fallback: a fit never
makes a muscle worse. A wrapped muscle keeps its points fixed (its IR path has no wraps to fit
against)."""

from __future__ import annotations

import functools

import numpy as np
from threadpoolctl import threadpool_limits

from mbuild.core.model import Body, Coupling, Dof, Inertial, Joint, Model, Waypoint
from mbuild.core.kinematics import Kinematics, length_jumps, moment_arm_bar
from mbuild.inputs.osim_forces import path_forces

N_SWEEP = 31  # not the validation's 21 (they share 11): the fit also sees between the points it is checked at
LENGTH_WEIGHT = 0.3  # lengths count less than moment arms (as in io/wrapping.py)
DEGREE = 4
PASSES = 2  # over a muscle's points: the first fitted, refitted once the others are
ACTIVE_TOL = 1e-9  # a coordinate this close to a point's range counts as in it (a [0, 0] range on a coupled one)
MAX_STEP = 0.02  # m: the largest change of one Chebyshev coefficient of a slide in one fitting step
N_COMBINED = 160  # random poses of every free coordinate at once, fitted beside the sweeps
COMBINED_SEED = 7  # not the validation's: the fit is checked at poses it has not seen
COMBINED_WEIGHT = 0.5  # the combined rows of one coordinate weigh as this many of its sweeps
N_GROUP = 1 << 20  # a combined row's group: N_GROUP + its column
MAX_TERMS = 2  # carriers per point: its own coordinate and up to two that move its neighbours
# the rows of a coordinate along whose sweep OpenSim's length jumps by more than any continuous path
# can follow (validate.continuity: |J| / range above the bar) weigh this much: the fit is not spent on
# what it cannot reach (Gait2354's psoas about hip flexion) at the cost of what it can (the same
# muscle about adduction and rotation at combined poses: 2 of 4 pairs came within the bar)
UNREACHABLE_WEIGHT = 0.1


def fit_conditional(opensim, osim, state, model: Model, pending: list[dict], notes, min_mass, min_inertia,
                    armature_per_n: float) -> None:
    """`pending`: per conditional point {muscle, index, point, body, location, driver, coordinate, range}
    (a driver is the independent coordinate its coordinate follows). Rewrites those waypoints onto
    fitted carriers."""
    by_muscle: dict[str, list[dict]] = {}
    for p in pending:
        by_muscle.setdefault(p["muscle"], []).append(p)
    for mname, points in by_muscle.items():
        _terms(model, model.muscles[mname], points)
        _add_carriers(model, model.muscles[mname], points, min_mass, min_inertia, armature_per_n)
    index = {n: i for i, n in enumerate(model.dof_names())}
    sweeps = {}
    for mname, points in by_muscle.items():
        drivers = sorted({p["driver"] for p in points})
        # every coordinate the muscle spans is swept: a carrier displaced at the driver's default
        # also moves the moment arms about the others
        spanned = model.spanned_dofs([w.body for w in model.muscles[mname].waypoints])
        sweeps[mname] = drivers + [d for d in spanned if d not in drivers and d not in model.couplings]
    samples = _opensim_samples(opensim, osim, state, model, sweeps, index)
    for mname, points in by_muscle.items():
        with threadpool_limits(1):  # small matrices: BLAS threads only contend (100x slower on 2 cores)
            rms0, rms = _choose_fit(model, model.muscles[mname], points, samples[mname], index)
        for p in points:
            for n in notes.conditional_points:
                if n["muscle"] == mname and n["point"] == p["point"]:
                    n["how"] = ("site on a massless carrier body whose slides follow the coordinate by "
                                "polynomials fitted to OpenSim's moment arms" if len(p["terms"]) == 1 else
                                "site on chained massless carrier bodies whose slides follow the coordinate and "
                                "those that move its neighbours by polynomials fitted to OpenSim's moment arms "
                                "over sweeps and random combined poses")
                    n["carrier_coordinates"] = [c for c, _ in p["terms"]]
                    n["moment_arm_rms_m"] = {"fixed point": rms0, "fitted": rms}
    for mname, points in by_muscle.items():
        _drop_unused(model, model.muscles[mname], points)
        # each carrier's slide range: what its polynomial spans over its coordinate's range
        for p in points:
            for coord, carrier in p["terms"]:
                lo, hi = _driver_range(model, coord)
                for dof in (f"{carrier}_{a}" for a in "xyz"):
                    v = np.polynomial.polynomial.polyval(np.linspace(lo, hi, 201), model.couplings[dof].coefs)
                    d = next(x for x in model.joints[carrier].dofs if x.name == dof)
                    d.lower, d.upper = float(v.min()), float(v.max())


def _terms(model: Model, m, points: list[dict]) -> None:
    """Per point, the coordinates its carriers follow (`p["terms"]`: (coordinate, carrier body)): its
    own driver, then every other free coordinate that moves the bodies between the nearest fixed
    points either side (where OpenSim's path runs while the point is off: with the wrist's flexion
    also its deviation), each by a carrier of its own chained on the one before, so the point's
    displacement is a sum of one polynomial per coordinate."""
    conditional = {p["index"] for p in points}
    W = len(m.waypoints)
    moved: dict[str, set] = {}  # per independent coordinate, the joints (by child body) it moves
    for j in model.ordered_joints():
        for x in j.dofs:
            moved.setdefault(model.independent(x.name), set()).add(j.child)
    for p in points:
        j = p["index"]
        a = max([k for k in range(j) if k not in conditional], default=0)
        b = min([k for k in range(j + 1, W) if k not in conditional], default=W - 1)
        bodies = [w.body for w in m.waypoints[a:b + 1]] + [p["body"]]
        extra = [d for d in model.spanned_dofs(bodies) if d != p["driver"] and d not in model.couplings
                 and not _locked(model, d)] if len(set(bodies)) > 1 else []
        # first those that move a joint the driver moves (the wrist's deviation beside its flexion,
        # the hip's adduction beside its flexion): they turn the same bones about the same centre
        own = moved.get(p["driver"], set())
        extra = sorted(extra, key=lambda d: not (moved.get(d, set()) & own))[:MAX_TERMS - 1]
        p["terms"] = [(p["driver"], f"{m.name}_{p['point']}")] + [(d, f"{m.name}_{p['point']}_{d}") for d in extra]


def _locked(model: Model, name: str) -> bool:
    d = next(x for x in model.dofs() if x.name == name)
    return bool(d.locked) or not d.upper > d.lower


def _add_carriers(model: Model, m, points: list[dict], min_mass, min_inertia, armature_per_n) -> None:
    arm = model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})
    for p in points:
        parent, at = p["body"], np.asarray(p["location"])
        for coord, carrier in p["terms"]:
            dofs = []
            for k, axis in enumerate("xyz"):
                dof = f"{carrier}_{axis}"
                dofs.append(Dof(dof, np.eye(3)[k], -0.05, 0.05, kind="slide", limited=False))
                model.couplings[dof] = Coupling(dof, coord, np.zeros(DEGREE + 1),
                                                f"ConditionalPathPoint {p['point']} of {m.name} (fitted)")
                arm[dof] = armature_per_n * m.f_max
            model.bodies[carrier] = Body(carrier, "conditional_point", None,
                                         Inertial(min_mass, np.zeros(3), np.eye(3) * min_inertia))
            model.joints[carrier] = Joint(f"{carrier}_joint", parent, carrier, at, np.eye(3), dofs)
            parent, at = carrier, np.zeros(3)
        m.waypoints[p["index"]] = Waypoint(parent, np.zeros(3))


def _opensim_samples(opensim, osim, state, model: Model, sweeps: dict[str, list[str]], index: dict) -> dict:
    """Per muscle: poses Q (one row per sample), the DoF's column per row, the row's group (a sweep's
    column, or N_GROUP + column at combined poses) and OpenSim's moment arm and length there. Each
    coordinate swept over N_SWEEP points of its range, the others at their defaults; then N_COMBINED
    random poses of every free coordinate at once (their own seed, not the validation's), the moment
    arm about each coordinate the muscle spans. OpenSim posed once per pose for all the muscles."""
    cs = osim.getCoordinateSet()
    independent = [c for c in cs if not c.isDependent(state)]
    muscles = path_forces(opensim, osim)  # the muscles and path actuators, by name
    base = model.pose_vector({n: v for n, v in model.poses.get("rest", {}).items() if n in index})
    out = {m: {"Q": [], "cols": [], "groups": [], "r": [], "L": []} for m in sweeps}

    def pose(values: dict):
        for other in independent:
            other.setValue(state, values.get(other.getName(), other.getDefaultValue()), False)
        if osim.getConstraintSet().getSize():
            osim.assemble(state)
        osim.realizePosition(state)

    for d in sorted({d for ds in sweeps.values() for d in ds}):
        users = [m for m, ds in sweeps.items() if d in ds]
        c = cs.get(d)
        for x in np.linspace(c.getRangeMin(), c.getRangeMax(), N_SWEEP):
            pose({d: float(x)})
            q = base.copy()
            q[index[d]] = x
            for mname in users:
                mu = muscles[mname]
                o = out[mname]
                o["r"].append(mu.computeMomentArm(state, c))
                o["L"].append(mu.getLength(state))
                o["Q"].append(q)
                o["cols"].append(index[d])
                o["groups"].append(index[d])
    free = [c for c in independent if c.getName() in index and not c.getLocked(state)
            and c.getRangeMax() > c.getRangeMin()]
    rng = np.random.default_rng(COMBINED_SEED)
    for _ in range(N_COMBINED):
        values = {c.getName(): float(rng.uniform(c.getRangeMin(), c.getRangeMax())) for c in free}
        pose(values)
        q = base.copy()
        for n, v in values.items():
            q[index[n]] = v
        for mname, ds in sweeps.items():
            mu = muscles[mname]
            o = out[mname]
            L = mu.getLength(state)
            for d in ds:
                if d not in values:
                    continue
                o["r"].append(mu.computeMomentArm(state, cs.get(d)))
                o["L"].append(L)
                o["Q"].append(q)
                o["cols"].append(index[d])
                o["groups"].append(N_GROUP + index[d])
    return {m: {k: np.array(v) for k, v in o.items()} for m, o in out.items()}


def _choose_fit(model: Model, m, points: list[dict], sample: dict, index: dict) -> tuple[float, float]:
    """One carrier per point (its own coordinate) and the chained carriers (`_terms`), each fitted
    over the sweeps and the combined poses (over the sweeps alone, a fit that passes them can put a
    switch between their samples and miss at random poses: Gait2354's psoas); the chained fit is kept only
    where it has more of the muscle's coordinates within the bar at the combined poses (or as many,
    closer) and loses no sweep that the single carrier holds within it. Else the extra carriers go."""
    every = [p["terms"] for p in points]
    sweep_rows = sample["groups"] < N_GROUP
    for p in points:
        p["terms"] = p["terms"][:1]
    _fit_muscle(model, m, points, sample, index)
    sweeps = {k: v[sweep_rows] for k, v in sample.items()}
    rms0 = _fixed_rms(model, m, points, sweeps, index)
    single = ([_chebyshev(model, p) for p in points], rms0, _score(model, m, points, sweeps, index)[3])
    if all(len(t) == 1 for t in every):
        return single[1], single[2]
    score_single = _score(model, m, points, sample, index)
    for p, terms in zip(points, every):
        p["terms"] = terms
        _set_coefs(model, p, np.zeros(3 * (DEGREE + 1) * len(terms)))  # from the fixed point, as the single fit
    _fit_muscle(model, m, points, sample, index)
    score_multi = _score(model, m, points, sample, index)
    lost = any(score_single[0][g] and not score_multi[0][g] for g in score_single[0] if g < N_GROUP)
    better = (score_multi[1], -score_multi[2]) > (score_single[1], -score_single[2])
    if better and not lost:
        r = _score(model, m, points, {k: v[sweep_rows] for k, v in sample.items()}, index)[3]
        return rms0, r
    for p, terms, theta in zip(points, every, single[0]):
        _set_coefs(model, p, np.concatenate([theta, np.zeros(3 * (DEGREE + 1) * (len(terms) - 1))]))
        p["unused"] = terms[1:]  # identities now; removed once every muscle is fitted (the DoFs' order)
        p["terms"] = terms[:1]
    return single[1], single[2]


def _fixed_rms(model: Model, m, points: list[dict], sample: dict, index: dict) -> float:
    """The moment arms' RMS error over `sample` with every point fixed at its location (the frames'
    own waypoints, no carrier displaced)."""
    r, _ = _Frames(model, m, points, sample["Q"], sample["cols"], index).path(model, [])
    return float(np.sqrt(np.mean((r - sample["r"]) ** 2)))


def _drop_unused(model: Model, m, points: list[dict]) -> None:
    """The extra carriers of a point that keeps its single one: out of the model, the point back on
    its own carrier."""
    for p in points:
        for _, carrier in p.pop("unused", []):
            for a in "xyz":
                model.couplings.pop(f"{carrier}_{a}")
                model.simulation["mujoco"]["dof_armature"].pop(f"{carrier}_{a}", None)
            model.bodies.pop(carrier)
            model.joints.pop(carrier)
            m.waypoints[p["index"]] = Waypoint(p["terms"][0][1], np.zeros(3))


def _score(model: Model, m, points: list[dict], sample: dict, index: dict) -> tuple[dict, int, float, float]:
    """Per group (a sweep, or a coordinate's combined rows) whether its moment arms are within the
    bar; how many combined groups are; their error summed in bars (squared); the RMS error over all."""
    r, _ = _Frames(model, m, points, sample["Q"], sample["cols"], index).path(model, points)
    d = r - sample["r"]
    within, n, err = {}, 0, 0.0
    for g in np.unique(sample["groups"]):
        rows = sample["groups"] == g
        bar = moment_arm_bar(float(np.max(np.abs(sample["r"][rows]))))
        e = float(np.sqrt(np.mean(d[rows] ** 2))) if np.all(np.isfinite(d[rows])) else np.inf
        within[int(g)] = e <= bar
        if g >= N_GROUP:
            n += int(e <= bar)
            err += (e / bar) ** 2
    return within, n, err, float(np.sqrt(np.mean(d ** 2)))


H = 1e-7  # rad or m: the step along each row's coordinate that gives the bones' frames their rates


def _basis(model: Model, p: dict, Q: np.ndarray, cols: np.ndarray, index: dict) -> tuple[list, list]:
    """Per carrier of `p`, its Chebyshev basis at the poses `Q`, and the basis's rate along each row's
    coordinate (zero where that is not the carrier's): the displacement and its rate are linear in
    the coefficients."""
    Bs, Ds = [], []
    for coord, _ in p["terms"]:
        lo, hi = _driver_range(model, coord)
        x = Q[:, index[coord]]
        u = (2 * x - lo - hi) / (hi - lo) if hi > lo else np.zeros_like(x)
        scale = 2.0 / (hi - lo) if hi > lo else 0.0
        on = (cols == index[coord]).astype(float)
        Bs.append(np.polynomial.chebyshev.chebvander(u, DEGREE))
        Ds.append(np.stack([np.polynomial.chebyshev.chebval(u, np.polynomial.chebyshev.chebder(np.eye(DEGREE + 1)[k]))
                            for k in range(DEGREE + 1)], axis=1) * (scale * on)[:, None])
    return Bs, Ds


class _Frames:
    """One muscle's waypoints at the poses `Q` with every carrier of the muscle at its point's
    location (slides at zero), and the same with each row's coordinate moved by H. The bones do not
    move while carriers are fitted, so their kinematics is computed once a fit, not once a point and
    pass (two thirds of the wrist's conversion time): a carrier's waypoint is its bone's point
    shifted by the bone's rotation of the point's displacement (carriers slide, never turn)."""

    def __init__(self, model: Model, m, points: list[dict], Q: np.ndarray, cols: np.ndarray, index: dict):
        saved = [_chebyshev(model, p) for p in points]
        for p, t in zip(points, saved):
            _set_coefs(model, p, np.zeros_like(t))
        self.kin = Kinematics(model, only=[w.body for w in m.waypoints])  # the muscle's bones alone
        Qh = np.array(Q, float)
        Qh[np.arange(len(Q)), cols] += H
        self.frames = [self.kin.forward(Q), self.kin.forward(Qh)]
        for p, t in zip(points, saved):
            _set_coefs(model, p, t)
        body = np.array([self.kin.index[w.body] for w in m.waypoints])
        local = np.array([w.point for w in m.waypoints], float)
        self.X = [np.einsum("pwij,wj->pwi", R[:, body], local) + P[:, body] for R, P in self.frames]
        self.Q, self.cols, self.index = Q, cols, index
        self._bases: dict = {}

    def basis(self, model: Model, p: dict) -> tuple[list, list]:
        key = (p["index"], tuple(c for c, _ in p["terms"]))
        if key not in self._bases:
            self._bases[key] = _basis(model, p, self.Q, self.cols, self.index)
        return self._bases[key]

    def positions(self, model: Model, points: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """The waypoints (P, W, 3) at Q and at Q moved by H, the carriers at their current polynomials."""
        Xq, Xh = (x.copy() for x in self.X)
        (R, _), (Rh, _) = self.frames
        for p in points:
            Bs, Ds = self.basis(model, p)
            T = _chebyshev(model, p).reshape(len(Bs), 3, DEGREE + 1)
            d = sum(B @ t.T for B, t in zip(Bs, T))
            dd = sum(D @ t.T for D, t in zip(Ds, T))
            bi, j = self.kin.index[p["body"]], p["index"]
            Xq[:, j] += np.einsum("pij,pj->pi", R[:, bi], d)
            Xh[:, j] += np.einsum("pij,pj->pi", Rh[:, bi], d + H * dd)
        return Xq, Xh

    def lengths(self, model: Model, points: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """The path's length at each pose and its rate along the row's coordinate."""
        Xq, Xh = self.positions(model, points)
        seg, segh = np.diff(Xq, axis=1), np.diff(Xh, axis=1)
        n = np.linalg.norm(seg, axis=2)
        u = seg / np.maximum(n, 1e-12)[..., None]  # a carrier on its neighbour: no direction there
        return n.sum(axis=1), np.einsum("pwi,pwi->p", u, (segh - seg) / H)

    def path(self, model: Model, points: list[dict]) -> tuple[np.ndarray, np.ndarray]:
        """The moment arm (-dL/dq about the row's coordinate) and length at each pose."""
        L, dL = self.lengths(model, points)
        return -dL, L


def _fit_muscle(model: Model, m, points: list[dict], sample: dict, index: dict) -> tuple[float, float]:
    """Fit one muscle's carriers; returns the moment arms' RMS error with the fixed points and fitted."""
    Q, cols, groups, target_r, target_L = sample["Q"], sample["cols"], sample["groups"], sample["r"], sample["L"]
    # each sweep, and each coordinate's rows at combined poses, weighed by the bar its pair is held
    # to (5 % of its peak, at least 0.1 mm): a small moment arm about one coordinate counts as much as
    # a large one about another; the combined rows as a whole as COMBINED_WEIGHT sweeps
    weight = np.empty(len(Q))
    for g in np.unique(groups):
        rows = groups == g
        weight[rows] = 1.0 / moment_arm_bar(float(np.max(np.abs(target_r[rows]))))
        if g >= N_GROUP:
            weight[rows] *= np.sqrt(COMBINED_WEIGHT * N_SWEEP / rows.sum())
    for g in np.unique(groups[groups < N_GROUP]):
        rows = np.flatnonzero(groups == g)  # a sweep, in ascending order of its coordinate
        x = Q[rows, g]
        J = float(np.sum(length_jumps(x, target_L[rows], target_r[rows])))
        if abs(J) / max(x[-1] - x[0], 1e-300) > moment_arm_bar(float(np.max(np.abs(target_r[rows])))):
            weight[cols == g] *= UNREACHABLE_WEIGHT
    frames = _Frames(model, m, points, Q, cols, index)

    def moment_arms():
        return frames.path(model, points)

    def cost():
        r, L = moment_arms()
        c = float(np.sum((weight * (r - target_r)) ** 2 + (LENGTH_WEIGHT * weight * (L - target_L)) ** 2))
        return c if np.isfinite(c) else np.inf  # carriers on their neighbours: no direction there

    r_fixed, _ = moment_arms()
    rms0 = float(np.sqrt(np.mean((r_fixed - target_r) ** 2)))
    zero = [np.zeros(3 * (DEGREE + 1) * len(p["terms"])) for p in points]
    best = (cost(), zero)
    # starts: the fixed points, and OpenSim's path (each point where OpenSim puts it: on the straight
    # segment between its active neighbours while inactive) in two forms; the lowest cost wins (a
    # quartic cannot switch a point off, so which compromise fits best differs from muscle to muscle)
    for start in (zero, *(straight_start(model, frames.kin, m, points, Q, index, onto) for onto in (False, True))):
        for p, theta in zip(points, start):
            _set_coefs(model, p, theta)
        for k in [k for _ in range(PASSES) for k in range(len(points))]:
            _fit_point(model, frames, m, points, points[k], Q, cols, weight, target_r, target_L, index)
        c = cost()
        if c < best[0]:
            best = (c, [_chebyshev(model, p) for p in points])
    for p, theta in zip(points, best[1]):
        _set_coefs(model, p, theta)
    r, _ = moment_arms()
    return rms0, float(np.sqrt(np.mean((r - target_r) ** 2)))


def _fit_point(model: Model, frames, m, points: list[dict], p: dict, Q, cols, weight, target_r, target_L,
               index) -> None:
    """One point's slides, the others as fitted so far: the path's length and moment arm as closed
    forms of the point's displacement (the segments to its neighbours), so the fit costs no kinematics.
    The displacement is the sum of its carriers' (one polynomial in each carrier's coordinate)."""
    theta0 = _chebyshev(model, p)
    _set_coefs(model, p, np.zeros_like(theta0))
    j = p["index"]
    L0, dL0 = frames.lengths(model, points)
    Xq, Xh = frames.positions(model, points)
    (R, P), (Rh, Ph) = frames.frames
    bi = frames.kin.index[p["body"]]
    nb, dnb = [], []
    for k in (j - 1, j + 1):
        if 0 <= k < len(m.waypoints):  # in the body's frame, and its rate along the row's coordinate
            x = np.einsum("pji,pj->pi", R[:, bi], Xq[:, k] - P[:, bi])
            xh = np.einsum("pji,pj->pi", Rh[:, bi], Xh[:, k] - Ph[:, bi])
            nb.append(x)
            dnb.append((xh - x) / H)
    c0 = np.asarray(p["location"], float)
    # the displacement and its rate are linear in the Chebyshev coefficients
    Bs, Ds = frames.basis(model, p)
    nt = len(Bs)

    def displacement(theta):
        T = theta.reshape(nt, 3, DEGREE + 1)
        return (sum(B @ t.T for B, t in zip(Bs, T)), sum(D @ t.T for D, t in zip(Ds, T)))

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
        Lc, dLc = local(*displacement(theta))
        L = L0 - Lc0 + Lc
        r = -(dL0 - dLc0 + dLc)
        return np.concatenate([weight * (r - target_r), LENGTH_WEIGHT * weight * (L - target_L)])

    def jacobian(theta):
        """d residuals / d theta in closed form: per neighbour, the segment's unit vector u and
        length n give dn/d(delta) = -u and d(u . w)/d(delta) = -(w - u (u . w)) / n, w its rate."""
        delta, dd = displacement(theta)
        gL, gr, grd = (np.zeros((len(Q), 3)) for _ in range(3))
        for x, dx in zip(nb, dnb):
            v = x - (c0 + delta)
            n = np.maximum(np.linalg.norm(v, axis=1), 1e-12)[:, None]
            u, w = v / n, dx - dd
            gL -= u
            gr -= (w - u * np.einsum("pi,pi->p", u, w)[:, None]) / n
            grd -= u
        JL = np.hstack([(gL[:, :, None] * B[:, None, :]).reshape(len(Q), -1) for B in Bs])
        JdL = np.hstack([(gr[:, :, None] * B[:, None, :] + grd[:, :, None] * D[:, None, :]).reshape(len(Q), -1)
                         for B, D in zip(Bs, Ds)])
        return np.vstack([-weight[:, None] * JdL, LENGTH_WEIGHT * weight[:, None] * JL])

    _set_coefs(model, p, gauss_newton(residuals, theta0, jacobian=jacobian))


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
        Bs = []
        for coord, _ in p["terms"]:
            lo, hi = _driver_range(model, coord)
            x = Q[:, index[coord]]
            u = (2 * x - lo - hi) / (hi - lo) if hi > lo else np.zeros_like(x)
            Bs.append(np.polynomial.chebyshev.chebvander(u, DEGREE))
        # least squares over every carrier's basis at once (minimum norm: their constants are one)
        C = np.linalg.lstsq(np.hstack(Bs), target, rcond=None)[0]  # (terms x (DEGREE + 1), 3)
        out.append(C.reshape(len(Bs), DEGREE + 1, 3).transpose(0, 2, 1).reshape(-1))
    return out


def _set_coefs(model: Model, p: dict, theta: np.ndarray) -> None:
    """The point's slide polynomials (each in its carrier's coordinate) from Chebyshev coefficients
    (per carrier, x, y, z, each DEGREE + 1)."""
    theta = theta.reshape(len(p["terms"]), 3, DEGREE + 1)
    for (coord, carrier), T in zip(p["terms"], theta):
        lo, hi = _driver_range(model, coord)
        to_power = _to_power(lo, hi) if hi > lo else np.eye(DEGREE + 1)
        for k, a in enumerate("xyz"):
            model.couplings[f"{carrier}_{a}"].coefs = to_power @ T[k]


def _chebyshev(model: Model, p: dict) -> np.ndarray:
    """The slides' polynomials back as Chebyshev coefficients over their coordinates' ranges (flat)."""
    out = []
    for coord, carrier in p["terms"]:
        lo, hi = _driver_range(model, coord)
        to_cheb = _to_chebyshev(lo, hi) if hi > lo else np.eye(DEGREE + 1)
        for a in "xyz":
            out.append(to_cheb @ np.asarray(model.couplings[f"{carrier}_{a}"].coefs, float))
    return np.concatenate(out)


@functools.lru_cache(maxsize=None)
def _to_power(lo: float, hi: float) -> np.ndarray:
    """The matrix taking Chebyshev coefficients over [lo, hi] to power-series ones (numpy's
    Chebyshev.convert, column by column, once per range: converting per call cost the wrist's fit
    a fifth of its time)."""
    cols = []
    for k in range(DEGREE + 1):
        c = np.polynomial.Chebyshev(np.eye(DEGREE + 1)[k], domain=(lo, hi)).convert(kind=np.polynomial.Polynomial).coef
        cols.append(np.pad(c, (0, DEGREE + 1 - len(c))))
    return np.stack(cols, axis=1)


@functools.lru_cache(maxsize=None)
def _to_chebyshev(lo: float, hi: float) -> np.ndarray:
    """`_to_power`'s inverse, once per range (it was inverted at every evaluation of the path)."""
    return np.linalg.inv(_to_power(lo, hi))


def _driver_range(model: Model, name: str) -> tuple[float, float]:
    d = next(x for x in model.dofs() if x.name == name)
    return d.lower, d.upper
