"""Forward kinematics for a batch of poses: the one engine that validation, scaling and analysis share."""

from __future__ import annotations

import numpy as np

from mbuild.core.model import Model


def axis_angle_matrices(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (P, 3, 3) about one unit axis by P angles (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


class Kinematics:
    """Frames of every body relative to the root body, for P poses at once.

    A pose is a vector over `model.dof_names()` in radians. The root's own free motion is not part
    of the pose: results are in the root body's frame, which is what every engine can be compared in.
    """

    def __init__(self, model: Model, only: list[str] | None = None, base: str | None = None):
        """With `only`, frames are computed for those bodies and their ancestors alone (the others'
        entries in the results are left undefined): a muscle needs a few limb bones, not the body.
        With `base`, frames are expressed in that body's frame instead of the root's, and nothing
        above it is computed (a muscle's length does not depend on the DoFs above its bones)."""
        self.model = model
        self.bodies = model.order()
        self.index = {b: i for i, b in enumerate(self.bodies)}
        self.dof_names = model.dof_names()
        dof_index = {n: i for i, n in enumerate(self.dof_names)}
        self._steps = []
        needed = None if only is None else {a for b in only for a in model.ancestors(b)}
        self.base = self.index[base] if base is not None else 0
        above = set(model.ancestors(base)) if base is not None else {self.bodies[0]}
        for b in self.bodies[1:]:
            if (needed is not None and b not in needed) or b in above:
                continue
            j = model.joints[b]
            self._steps.append(
                (
                    self.index[b],
                    self.index[j.parent],
                    np.asarray(j.position, float),
                    np.asarray(j.rotation, float),
                    [(dof_index[d.name], np.asarray(d.axis, float), d.kind == "slide") for d in j.dofs],
                    # the child frame seen from the joint frame: inverse of the child offset
                    None if not np.any(j.child_position) and np.array_equal(j.child_rotation, np.eye(3))
                    else (j.child_rotation.T, -j.child_rotation.T @ j.child_position),
                )
            )
        # the couplings that set this subset's DoFs (all of them when every body is computed)
        self.couplings = None if needed is None and base is None else model.couplings_for(
            [self.dof_names[k] for step in self._steps for k, _, _ in step[4]])

    def forward(self, q: np.ndarray, dof_axes: bool = False):
        """Rotations (P, B, 3, 3) and positions (P, B, 3) of each body frame in the root frame; with
        `dof_axes`, also each DoF's unit axis (P, D, 3) and a point on it (P, D, 3) in that frame."""
        q = self.model.apply_couplings(np.atleast_2d(np.asarray(q, float)), only=self.couplings)
        P, B = q.shape[0], len(self.bodies)
        R = np.empty((P, B, 3, 3))
        p = np.empty((P, B, 3))
        R[:, self.base] = np.eye(3)
        p[:, self.base] = 0.0
        if dof_axes:
            axes = np.zeros((P, len(self.dof_names), 3))
            centres = np.zeros((P, len(self.dof_names), 3))
        for child, parent, pos, rot, dofs, inv_child in self._steps:
            Rp = R[:, parent]
            p[:, child] = p[:, parent] + Rp @ pos
            Rc = Rp @ rot
            for k, axis, slide in dofs:
                if dof_axes:
                    axes[:, k] = Rc @ axis
                    centres[:, k] = p[:, child]
                if slide:
                    p[:, child] = p[:, child] + (Rc @ axis) * q[:, k, None]
                else:
                    Rc = Rc @ axis_angle_matrices(axis, q[:, k])
            if inv_child is not None:
                p[:, child] = p[:, child] + Rc @ inv_child[1]
                Rc = Rc @ inv_child[0]
            R[:, child] = Rc
        if dof_axes:
            return R, p, axes, centres
        return R, p

    def transform_points(self, q: np.ndarray, body: str, points: np.ndarray) -> np.ndarray:
        """Points fixed in `body` expressed in the root frame, (P, N, 3)."""
        R, p = self.forward(q)
        i = self.index[body]
        return np.einsum("pij,nj->pni", R[:, i], points) + p[:, i, None, :]

    def ancestry(self) -> np.ndarray:
        """Boolean (B, D): DoF d moves body b."""
        A = np.zeros((len(self.bodies), len(self.dof_names)), bool)
        for child, parent, _, _, dofs, _ in self._steps:
            A[child] = A[parent]
            for k, _, _ in dofs:
                A[child, k] = True
        return A


def zero_pose_frames(model: Model) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(R, p) of every body in the root frame at the zero pose."""
    kin = Kinematics(model)
    R, p = kin.forward(np.zeros(len(kin.dof_names)))
    return {b: (R[0, i], p[0, i]) for b, i in kin.index.items()}


def frame_in(frames: dict, body: str, ref: str) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of `body` in the frame of `ref`, from `zero_pose_frames`."""
    Rb, pb = frames[body]
    Rr, pr = frames[ref]
    return Rr.T @ Rb, Rr.T @ (pb - pr)


class MusclePaths:
    """Muscle-tendon lengths (eq. 1) and their derivatives dl/dq (eq. 2) for polyline paths, batched
    over poses and muscles.

    A waypoint i on body b moves with DoF j (if j is an ancestor of b) at dp_i/dq_j = w_j x (p_i - c_j),
    for the DoF's world axis w_j through c_j. The length's derivative is then
    dl/dq_j = sum_i A_bj [ w_j . (p_i x v_i) - v_i . (w_j x c_j) ], with v_i = u_(i-1) - u_i the
    difference of the unit vectors of the segments that meet at waypoint i; no finite differences."""

    def __init__(self, kinematics: Kinematics, muscles: list):
        model = kinematics.model
        bodies = sorted({w.body for m in muscles for w in m.waypoints})
        chains = [model.ancestors(b) for b in bodies]
        common = set.intersection(*map(set, chains))
        base = next(a for a in chains[0] if a in common)  # the deepest common ancestor
        self.kin = Kinematics(model, only=bodies, base=base)
        self.names = [m.name for m in muscles]
        self.body = np.array([kinematics.index[w.body] for m in muscles for w in m.waypoints])
        self.local = np.array([w.point for m in muscles for w in m.waypoints], float).reshape(-1, 3)
        counts = [len(m.waypoints) for m in muscles]
        self.start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
        self.owner = np.repeat(np.arange(len(muscles)), counts)
        # segments join consecutive waypoints of the same muscle
        last = np.cumsum(counts) - 1
        self.seg_from = np.setdiff1d(np.arange(len(self.body)), last)
        A = self.kin.ancestry()[self.body]  # (W, D)
        # DoFs that move no waypoint, or every waypoint of each muscle alike, leave lengths unchanged
        spanned = np.zeros(A.shape[1], bool)
        for k in range(len(muscles)):
            rows = A[self.owner == k]
            spanned |= rows.any(0) & ~rows.all(0)
        self.cols = np.flatnonzero(spanned)
        self.A = A[:, self.cols]
        self._kinds = [d.kind for d in model.dofs()]
        self.S = np.zeros((len(muscles), len(self.body)))  # muscle x waypoint incidence
        self.S[self.owner, np.arange(len(self.body))] = 1.0

    def points(self, R: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.einsum("pwij,wj->pwi", R[:, self.body], self.local) + p[:, self.body]

    def lengths(self, q: np.ndarray) -> np.ndarray:
        """(P, M) muscle-tendon lengths."""
        R, p = self.kin.forward(q)
        return self._lengths(self.points(R, p))[0]

    def _lengths(self, x: np.ndarray):
        seg = x[:, self.seg_from + 1] - x[:, self.seg_from]
        seg_len = np.linalg.norm(seg, axis=-1)
        L = seg_len @ self.S[:, self.seg_from].T
        return L, seg, seg_len

    def lengths_and_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P, M) lengths and (P, M, D) dl/dq over every DoF (zero for DoFs a muscle does not span)."""
        R, p, w, c = self.kin.forward(q, dof_axes=True)
        return self._derivatives(self.points(R, p), w[:, self.cols], c[:, self.cols], q)

    def variants(self, q: np.ndarray, local: np.ndarray, dof: int) -> np.ndarray:
        """(S, P, M) dl/dq of DoF column `dof` for S variants `local` (S, W, 3) of the waypoints'
        body-frame points (e.g. the Sobol samples of an attachment's position) at the same P poses:
        the frames once for all variants, then dl/dq_j = sum_i A_ij v_i . (w_j x (p_i - c_j)), the
        form of `lengths_and_derivatives` for one DoF: hinges only, no couplings (the mouse)."""
        if self.kin.model.couplings or self._kinds[dof] != "hinge":
            raise ValueError("MusclePaths.variants takes an uncoupled hinge DoF; use lengths_and_derivatives")
        R, p, w, c = self.kin.forward(q, dof_axes=True)
        P, S, W = len(R), len(local), len(self.body)
        # coordinates first, (3, S, P, W): every product below is elementwise over large arrays
        x = np.empty((3, S, P, W))
        for k, b in enumerate(self.body):  # one matrix product per waypoint: (3 x P, 3) @ (3, S)
            xk = (R[:, b].transpose(1, 0, 2).reshape(3 * P, 3) @ local[:, k].T).reshape(3, P, S)
            x[:, :, :, k] = (xk + p[:, b].T[:, :, None]).transpose(0, 2, 1)
        seg = x[..., self.seg_from + 1] - x[..., self.seg_from]
        u = _unit(seg, np.sqrt(seg[0] ** 2 + seg[1] ** 2 + seg[2] ** 2)[None])
        v = np.zeros_like(x)
        v[..., self.seg_from] -= u
        v[..., self.seg_from + 1] += u
        moves = self.kin.ancestry()[self.body, dof]
        wj, cj = (a[:, dof].T[:, None, :, None] for a in (w, c))  # (3, 1, P, 1)
        d = x[..., moves] - cj
        v = v[..., moves]
        per_point = (v[0] * (wj[1] * d[2] - wj[2] * d[1]) + v[1] * (wj[2] * d[0] - wj[0] * d[2])
                     + v[2] * (wj[0] * d[1] - wj[1] * d[0]))  # v . (w x (p - c)), (S, P, W')
        return per_point @ self.S[:, moves].T

    def _derivatives(self, x: np.ndarray, w: np.ndarray, c: np.ndarray, q: np.ndarray):
        L, seg, seg_len = self._lengths(x)
        u = _unit(seg, seg_len[..., None])
        v = np.zeros_like(x)
        v[:, self.seg_from] -= u
        v[:, self.seg_from + 1] += u
        m = np.cross(x, v)  # (P, W, 3)
        n = np.cross(w, c)  # (P, D, 3)
        per_point = (np.einsum("pwk,pdk->pwd", m, w) - np.einsum("pwk,pdk->pwd", v, n)) * self.A
        model = self.kin.model
        slides = [i for i, k in enumerate(self.cols) if self._kinds[k] == "slide"]
        if slides:  # a slide moves its points along w: dp/dq = w
            per_point[:, :, slides] = np.einsum("pwk,pdk->pwd", v, w[:, slides]) * self.A[:, slides]
        dL = np.zeros((x.shape[0], len(self.names), len(self.kin.dof_names)))
        dL[:, :, self.cols] = np.einsum("mw,pwd->pmd", self.S, per_point)
        if model.couplings:
            # a driven DoF's share goes to its driver (chain rule), last couplings first
            index = {n: i for i, n in enumerate(self.kin.dof_names)}
            only = self.kin.couplings
            Q = model.apply_couplings(np.atleast_2d(np.asarray(q, float)), only=only)
            for c in reversed(list(model.couplings.values()) if only is None else [model.couplings[n] for n in only]):
                k = index[c.dof]
                if not dL[:, :, k].any():  # a DoF that moves none of these paths passes nothing on
                    continue
                if c.driver is not None:
                    slope = np.polynomial.polynomial.polyval(Q[:, index[c.driver]],
                                                             np.polynomial.polynomial.polyder(c.coefs))
                    dL[:, :, index[c.driver]] += dL[:, :, k] * slope[:, None]
                dL[:, :, k] = 0.0
        return L, dL


def world_masses(model: Model, kin: Kinematics, R: np.ndarray, p: np.ndarray):
    """Per body of `kin.index` at one pose (R (B, 3, 3), p (B, 3) from kin.forward): mass, centre of
    mass in the world and inertia about it in world axes (zeros for a body with no inertial)."""
    B = len(kin.index)
    mass, com, inertia = np.zeros(B), np.zeros((B, 3)), np.zeros((B, 3, 3))
    for b, i in kin.index.items():
        body = model.bodies[b]
        if body.inertial is None:
            continue
        mass[i] = body.inertial.mass
        com[i] = R[i] @ body.inertial.com + p[i]
        inertia[i] = R[i] @ body.inertial.inertia @ R[i].T
    return mass, com, inertia


def axis_inertias(model: Model, q: np.ndarray | None = None) -> dict[str, float]:
    """Each DoF's inertia: everything the DoF moves, about its axis, at pose q (default zero)."""
    kin = Kinematics(model)
    q = np.zeros(len(kin.dof_names)) if q is None else np.asarray(q, float)
    R, p, w, c = kin.forward(q, dof_axes=True)
    mass, com, inertia = world_masses(model, kin, R[0], p[0])
    moved = kin.ancestry()  # (B, D): body i moves with DoF k
    axes, centres = w[0], c[0]  # (D, 3)
    rot = np.einsum("da,bac,dc->db", axes, inertia, axes)  # (D, B)
    arm = np.cross(axes[:, None, :], com[None] - centres[:, None, :])  # (D, B, 3)
    total = ((rot + mass[None] * (arm ** 2).sum(-1)) * moved.T).sum(axis=1)
    return dict(zip(kin.dof_names, total.tolist()))

# Poses over a muscle's DoFs: what analysis, validation and the muscle stages sample the paths at

def span(model: Model, m) -> list[str]:
    """The DoFs muscle `m` spans: those that move some of its waypoints' bodies relative to the others."""
    return model.spanned_dofs([w.body for w in m.waypoints])


def sample_poses(model: Model, dofs: list[str], n_random: int = 512, seed: int = 0) -> np.ndarray:
    """Poses over the spanned DoFs (others at zero): every corner of their ranges (up to 2^8) and
    uniform random poses inside them."""
    import itertools

    names = model.dof_names()
    index = {n: i for i, n in enumerate(names)}
    by_name = {d.name: d for d in model.dofs()}
    cols = [index[d] for d in dofs]
    lo = np.array([by_name[d].lower for d in dofs])
    hi = np.array([by_name[d].upper for d in dofs])
    rows = []
    if len(dofs) <= 8:
        rows += [np.where(np.array(c), hi, lo) for c in itertools.product([0, 1], repeat=len(dofs))]
    rng = np.random.default_rng(seed)
    rows += list(lo + (hi - lo) * rng.random((n_random, len(dofs))))
    Q = np.zeros((len(rows), len(names)))
    Q[:, cols] = np.array(rows)
    return Q


def sweep(model: Model, dof: str, n: int) -> np.ndarray:
    """n poses across `dof`'s range, every other DoF at zero."""
    names = model.dof_names()
    d = next(x for x in model.dofs() if x.name == dof)
    Q = np.zeros((n, len(names)))
    Q[:, names.index(dof)] = np.linspace(d.lower, d.upper, n)
    return Q


# the moment-arm bar, one definition for the wrap fit, the conditional-point fit and the conversion's
# validation: RMS error <= max(5 % of the reference's peak |moment arm|, 0.1 mm); below 0.1 mm, 5 % of
# a small animal's moment arm is below what can be measured
BAR_FRACTION = 0.05
BAR_FLOOR = 1e-4  # m


def _unit(seg: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Each segment's direction; zero for a segment of zero length (two waypoints that meet at some
    pose, e.g. a muscle whose insertion reaches its origin at the end of its range): its length has
    no gradient there, where dividing would give NaN moment arms (and a NaN URDF effort)."""
    return np.divide(seg, length, out=np.zeros_like(seg), where=length > 0)


def moment_arm_bar(peak: float) -> float:
    """The bar (m) for a muscle x coordinate pair whose reference peak |moment arm| is `peak` (m)."""
    return max(BAR_FRACTION * peak, BAR_FLOOR)


JUMP = 2e-5  # m: an interval's length change its moment arms leave unexplained, taken for a jump


def length_jumps(x: np.ndarray, L: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Per interval of ascending samples `x` of one coordinate, the path's length change that its
    moment arms r = -dL/dq (trapezoids) leave unexplained: a jump (a conditional path point switching
    off the straight path) where above JUMP, else zero. Their sum J over a coordinate's range [lo, hi]
    bounds any continuous path's RMS moment-arm error there from below by |J| / (hi - lo)."""
    L, r = np.asarray(L, float), np.asarray(r, float)
    dx = np.diff(np.asarray(x, float)).reshape(-1, *[1] * (L.ndim - 1))  # samples along axis 0
    gap = np.diff(L, axis=0) + 0.5 * (r[1:] + r[:-1]) * dx
    return np.where(np.abs(gap) > JUMP, gap, 0.0)


def length_ranges(model: Model) -> dict[str, tuple[float, float]]:
    """Each Hill muscle's min and max l_mt over its spanned DoFs' ranges (MuJoCo's `lengthrange`;
    a path actuator's motor needs none)."""
    kin = Kinematics(model)
    out = {}
    for m in (m for m in model.muscles.values() if m.hill):
        L = MusclePaths(kin, [m]).lengths(sample_poses(model, span(model, m)))[:, 0]
        out[m.name] = (float(L.min()), float(L.max()))
    return out


def peak_moments(model: Model, n: int = 21) -> dict[str, float]:
    """Each DoF's maximal muscle moment (N m): the sum over the muscles that span it of
    F_max x the peak |moment arm| over the DoF's range (n poses, every other DoF at zero). A bound
    on what the muscles can apply about the DoF (all fully active, each at its own best angle, no
    force-length or pennation loss); 0 for a DoF no muscle spans. A driven (coupled) DoF's share goes
    to its driver (MusclePaths' chain rule): the driven one follows it (URDF's mimic) and gets 0.
    Path actuators are left out, as the URDF's sidecar leaves them (backends.sidecar)."""
    kin = Kinematics(model)
    names = kin.dof_names
    out = dict.fromkeys(names, 0.0)
    for m in (m for m in model.muscles.values() if m.hill):  # the pybullet runtime drives no path actuator
        dofs = [d for d in span(model, m) if d in out]
        if not dofs:
            continue
        Q = np.concatenate([sweep(model, d, n) for d in dofs])
        dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)[1][:, 0]  # (P, D)
        for k, d in enumerate(dofs):
            out[d] += m.f_max * float(np.abs(dL[k * n:(k + 1) * n, names.index(d)]).max())
    return out
