"""The science of `mbuild track`: the lab frame from the data, gaps in the keypoints, the root's
rigid placement, damped least-squares inverse kinematics (analytic Jacobians, joint limits, a
temporal smoothness term, per-keypoint weights) and STAC's alternating pose / marker-offset fit.

Units inside: keypoints in metres in the world (after the lab frame), residuals in millimetres (so
the weights below read as "1 mm of marker error costs as much as ... rad of joint motion")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from mbuild.engines.mujoco_markers import MarkerModel


# ------------------------------------------------------------------------------------------ lab frame
def lab_frame(xyz_mm: np.ndarray, floor_idx: list[int], body_idx: list[int], floor_pct: float = 5.0) -> tuple[np.ndarray, dict]:
    """The rig -> world transform T (4 x 4): world metres = T @ [mm, 1], with z up and z = 0 on the floor.

    The floor is a plane under the paws: start from the plane of least variance of all paw points
    over the clip (the paws move over the floor), then refit it three times to the paw points in its
    lowest quarter (the stance paws, not the lifted ones). Up is the side of the plane the trunk is
    on. The floor height is the `floor_pct` percentile of the paw heights (robust to the tracker's
    outliers below the floor). World x is the rig's x projected onto the floor."""
    P = xyz_mm[:, floor_idx].reshape(-1, 3)
    P = P[np.isfinite(P).all(1)]
    c = P.mean(0)
    n = np.linalg.svd(P - c, full_matrices=False)[2][2]
    B = xyz_mm[:, body_idx].reshape(-1, 3)
    B = B[np.isfinite(B).all(1)]
    if (B.mean(0) - c) @ n < 0:
        n = -n
    for _ in range(3):
        h = (P - c) @ n
        low = P[h <= np.percentile(h, 25)]
        c = low.mean(0)
        n2 = np.linalg.svd(low - c, full_matrices=False)[2][2]
        n = n2 if n2 @ n > 0 else -n2
    h = (P - c) @ n
    c = c + np.percentile(h, floor_pct) * n
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(x) < 0.1:
        x = np.array([0.0, 1.0, 0.0]) - n[1] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    R = np.stack([x, y, n])  # rows: world axes in rig coordinates
    T = np.eye(4)
    T[:3, :3] = 1e-3 * R
    T[:3, 3] = -1e-3 * R @ c
    tilt = float(np.degrees(np.arccos(np.clip(abs(n[2]), -1, 1))))
    return T, {"floor_normal_rig": n.tolist(), "floor_point_rig_mm": c.tolist(), "vertical_vs_rig_z_deg": tilt}


def to_world(T: np.ndarray, xyz_mm: np.ndarray) -> np.ndarray:
    return xyz_mm @ T[:3, :3].T + T[:3, 3]


# ----------------------------------------------------------------------------------------------- gaps
def fill_gaps(xyz: np.ndarray, max_gap: int = 10, weight: float = 0.5) -> tuple[np.ndarray, np.ndarray, dict]:
    """NaN gaps of at most `max_gap` frames inside a keypoint's track are linearly interpolated and
    fitted at `weight`; longer gaps (and those at either end) are left out of the fit (weight 0).
    Returns (filled xyz, frames x K weight factors, {keypoint index: [interpolated, left out]})."""
    xyz = xyz.copy()
    F, K = xyz.shape[:2]
    w = np.ones((F, K))
    report = {}
    seen_all = np.isfinite(xyz).all(2)
    for k in np.where(~seen_all.all(0))[0]:
        seen = seen_all[:, k]
        if not seen.any():
            w[:, k] = 0.0
            xyz[:, k] = 0.0
            report[int(k)] = [0, F]
            continue
        idx = np.arange(F)
        miss = ~seen
        # runs of missing frames
        edges = np.diff(np.concatenate([[0], miss.astype(int), [0]]))
        starts, ends = np.where(edges == 1)[0], np.where(edges == -1)[0]
        n_int = n_out = 0
        for a, b in zip(starts, ends):
            if a > 0 and b < F and b - a <= max_gap:
                for j in range(3):
                    xyz[a:b, k, j] = np.interp(idx[a:b], idx[seen], xyz[seen, k, j])
                w[a:b, k] = weight
                n_int += b - a
            else:
                xyz[a:b, k] = 0.0
                w[a:b, k] = 0.0
                n_out += b - a
        report[int(k)] = [n_int, n_out]
    return xyz, w, report


# ------------------------------------------------------------------------------------------- solving
@dataclass
class Settings:
    damping: float = 1.0        # Levenberg-Marquardt damping on each step, mm^2 per rad^2
    smooth: float = 20.0        # temporal smoothness: cost of (q - q_previous frame)^2, mm^2 per rad^2
    rest: float = 0.5           # pull of the joints towards the rest pose (the null space), mm^2 per rad^2
    iters: int = 10             # per frame, warm-started from the previous frame
    iters_cold: int = 60       # a frame fitted from the rest pose (first frame, offset-fit frames)
    tol: float = 1e-4           # stop when the step's largest component is below this (rad or m)
    offset_frames: int = 30    # frames of the offset fit, spread evenly over the clip
    offset_rounds: int = 4     # alternating pose / offset least squares
    offset_reg: float = 0.5     # pull of each offset to its initial value, in frames' worth of data


def kabsch(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising sum |R a + t - b|^2 (rows of A onto rows of B)."""
    ca, cb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return R, cb - R @ ca


class Tracker:
    def __init__(self, mm: MarkerModel, weights: np.ndarray, trunk_idx: list[int], settings: Settings | None = None):
        self.mm = mm
        self.w = np.asarray(weights, float)
        self.trunk = list(trunk_idx)
        self.s = settings or Settings()
        self.q_rest = mm.rest()
        n = len(mm.active)
        self.joint_mask = np.ones(n)
        self.joint_mask[mm.root_cols] = 0.0  # the rest pull is for joints, not for where the animal is
        self.iterations = 0

    def place_root(self, Y: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The rest pose with its root rigidly fitted (Kabsch) to the seen trunk keypoints."""
        q = self.mm.set_root(self.q_rest, np.eye(3), np.zeros(3))
        P = self.mm.forward(q)
        idx = [k for k in self.trunk if w[k] > 0] or [k for k in range(len(w)) if w[k] > 0]
        R, t = kabsch(P[idx], Y[idx])
        return self.mm.set_root(q, R, t)

    def _terms(self, q, Y, sw, q_prev, jac: bool):
        """Cost (mm^2) at q and, with jac, its gradient and the weighted Jacobian (active DoFs)."""
        s, mm = self.s, self.mm
        P = mm.forward(q)
        r = ((Y - P) * 1e3).ravel() * sw
        d_rest = self.joint_mask * mm.difference(q, self.q_rest)
        cost = r @ r + s.rest * d_rest @ d_rest
        d_prev = None
        if q_prev is not None:
            d_prev = mm.difference(q, q_prev)
            cost += s.smooth * d_prev @ d_prev
        if not jac:
            return cost, None, None
        J = mm.jacobian(P) * (1e3 * sw[:, None])
        g = J.T @ r - s.rest * d_rest
        if d_prev is not None:
            g -= s.smooth * d_prev
        return cost, g, J

    def solve(self, q: np.ndarray, Y: np.ndarray, w: np.ndarray, q_prev: np.ndarray | None, iters: int,
              rtol: float = 1e-3) -> np.ndarray:
        """Levenberg-Marquardt from q towards the keypoints Y (K x 3, m) with weights w (K): damped
        Gauss-Newton steps on the analytic Jacobian, each projected into the joint limits and kept only
        if it lowers the cost (else the damping grows). Stops when a step lowers the cost by less than
        `rtol` of it, or moves no DoF by more than `tol`.

        The step solves (J'J + D) dq = g with D diagonal (damping, rest and smoothness terms, and the
        Marquardt term lam * diag(J'J)); by the Woodbury identity that is one solve of the size of the
        markers (3K) instead of the DoFs: dq = D^-1 g - D^-1 J' (I + J D^-1 J')^-1 J D^-1 g."""
        s, mm = self.s, self.mm
        sw = np.repeat(np.sqrt(w), 3)
        n = len(mm.active)
        base = np.full(n, s.damping) + s.rest * self.joint_mask + (s.smooth if q_prev is not None else 0.0)
        cost, g, J = self._terms(q, Y, sw, q_prev, True)
        hd = np.einsum("ij,ij->j", J, J)
        lam = 1e-3
        eye = np.eye(J.shape[0])
        for _ in range(iters):
            Dinv = 1.0 / (base + lam * hd)
            JD = J * Dinv
            u = Dinv * g
            dq = u - JD.T @ np.linalg.solve(eye + JD @ J.T, J @ u)
            q_new = mm.clamp(mm.integrate(q, dq))
            self.iterations += 1
            c_new, _, _ = self._terms(q_new, Y, sw, q_prev, False)
            if c_new < cost:
                q, lam = q_new, max(lam / 3.0, 1e-6)
                if np.max(np.abs(dq)) < s.tol or cost - c_new < rtol * cost:
                    break
                cost, g, J = self._terms(q, Y, sw, q_prev, True)
                hd = np.einsum("ij,ij->j", J, J)
            else:
                lam *= 4.0
                if lam > 1e6:
                    break
        return q

    def residuals(self, Q: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """Frames x K distances (mm) between the model's markers and the keypoints."""
        return np.stack([np.linalg.norm(self.mm.forward(q) - y, axis=1) * 1e3 for q, y in zip(Q, Y)])

    def fit_offsets(self, Y: np.ndarray, W: np.ndarray, log=None) -> tuple[np.ndarray, np.ndarray]:
        """STAC's marker-offset fit: poses of a subset of frames and the offsets (fixed in their bodies)
        by turns, each a least-squares problem given the other. Returns (offsets, frame indices)."""
        with threadpool_limits(1):  # small matrices: BLAS threads only contend
            return self._fit_offsets(Y, W, log)

    def _fit_offsets(self, Y, W, log):
        s, mm = self.s, self.mm
        F = len(Y)
        frames = np.unique(np.linspace(0, F - 1, min(s.offset_frames, F)).round().astype(int))
        o0 = mm.offsets.copy()
        qs = {}
        for rnd in range(s.offset_rounds):
            num = s.offset_reg * o0.copy()
            den = np.full(len(o0), s.offset_reg)
            for f in frames:
                w = self.w * W[f]
                q = qs.get(f)
                if q is None:
                    q = self.solve(self.place_root(Y[f], w), Y[f], w, None, s.iters_cold)
                else:
                    q = self.solve(q, Y[f], w, None, s.iters_cold // 3)
                qs[f] = q
                mm.forward(q)
                x, R = mm.body_frames()
                local = np.einsum("kji,kj->ki", R, Y[f] - x)  # R^T (y - x): the keypoint in its body's frame
                wf = W[f] * (self.w > 0)  # a keypoint left out of the fit keeps its map offset
                num += wf[:, None] * local
                den += wf
            mm.offsets = num / den[:, None]
            if log:
                res = np.concatenate([self.residuals([qs[f]], Y[f:f + 1])[0][W[f] > 0] for f in frames])
                log(f"  offset fit round {rnd + 1}/{s.offset_rounds}: {len(frames)} frames, "
                    f"median residual {np.median(res):.2f} mm (poses before this round's offsets)")
        return mm.offsets.copy(), frames

    def track(self, Y: np.ndarray, W: np.ndarray, q0: np.ndarray | None = None, log=None, every: int = 200) -> np.ndarray:
        """Per-frame IK over the clip, each frame warm-started from the previous one."""
        with threadpool_limits(1):
            return self._track(Y, W, q0, log, every)

    def _track(self, Y, W, q0, log, every):
        s = self.s
        F = len(Y)
        Q = np.empty((F, self.mm.m.nq))
        q = q0
        for f in range(F):
            w = self.w * W[f]
            if q is None:
                q = self.solve(self.place_root(Y[f], w), Y[f], w, None, s.iters_cold)
                q_prev = None
            else:
                q_prev = q
                q = self.solve(q, Y[f], w, q_prev, s.iters)
            Q[f] = q
            if log and ((f + 1) % every == 0 or f + 1 == F):
                log(f"  frame {f + 1}/{F}")
        return Q
