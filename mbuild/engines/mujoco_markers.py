"""Markers on a built MJCF model, through MuJoCo: their world positions and analytic Jacobians
(mj_jac on the kinematic tree, no finite differences), the joint limits, pose arithmetic on the free
root's quaternion (mj_integratePos / mj_differentiatePos), and inverse dynamics (mj_inverse) with
the muscles' states along a motion. What `mbuild track` and `mbuild analyse motion` need from the engine."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from mbuild.core.errors import MbuildError


def load(xml: Path | str) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_path(str(xml))
    except Exception as e:  # noqa: BLE001 - MuJoCo's own message names what is wrong
        raise MbuildError(f"MuJoCo cannot load the model: {e}", file=xml) from None


def body_names(xml: Path | str) -> list[str]:
    m = load(xml)
    return [m.body(i).name for i in range(m.nbody)]


class MarkerModel:
    """K markers, marker k fixed at `offsets[k]` (m) in the frame of body `bodies[k]`."""

    def __init__(self, xml: Path | str, bodies: list[str], offsets: np.ndarray):
        self.m = m = load(xml)
        self.path = str(xml)
        self.d = mujoco.MjData(m)
        self.body_names = [m.body(i).name for i in range(m.nbody)]
        missing = [b for b in bodies if b not in self.body_names]
        if missing:
            raise MbuildError(f"bodies not in the model: {', '.join(sorted(set(missing)))}", file=xml)
        self.bid = np.array([self.body_names.index(b) for b in bodies])
        self.offsets = np.array(offsets, float).reshape(-1, 3)
        self.K = len(bodies)
        free = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
        self.free_jnt = free[0] if free else None
        self.free_dof = int(m.jnt_dofadr[free[0]]) if free else None
        # the DoFs that move at least one marker: the joints on the bodies' paths to the world
        act = set()
        for b in set(self.bid.tolist()):
            while b > 0:
                act.update(range(m.body_dofadr[b], m.body_dofadr[b] + m.body_dofnum[b]))
                b = m.body_parentid[b]
        self.active = np.array(sorted(act), dtype=int)
        # hinge / slide joint limits, as (qpos index, lo, hi)
        lim = [(m.jnt_qposadr[j], *m.jnt_range[j]) for j in range(m.njnt)
               if m.jnt_limited[j] and int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
        self.lim_idx = np.array([x[0] for x in lim], dtype=int)
        self.lim_lo = np.array([x[1] for x in lim])
        self.lim_hi = np.array([x[2] for x in lim])
        self._jacp = np.zeros((3, m.nv))
        self._dq = np.zeros(m.nv)
        self._v = np.zeros(m.nv)
        # the DoFs of the root (translation then rotation) inside the active list
        self.root_cols = (np.searchsorted(self.active, np.arange(self.free_dof, self.free_dof + 6))
                          if self.free_dof is not None else np.array([], int))

    # ---- poses
    def rest(self) -> np.ndarray:
        """The model's rest keyframe if it has one, else qpos0; clamped into the joint limits."""
        m = self.m
        q = m.qpos0.copy()
        for k in range(m.nkey):
            if m.key(k).name == "rest":
                q = m.key_qpos[k].copy()
        return self.clamp(q)

    def clamp(self, q: np.ndarray) -> np.ndarray:
        q = np.array(q, float)
        q[self.lim_idx] = np.clip(q[self.lim_idx], self.lim_lo, self.lim_hi)
        return q

    def beyond_limits(self, q: np.ndarray) -> float:
        """The largest excursion beyond a joint limit (rad or m), 0 if none."""
        v = q[..., self.lim_idx]
        return float(max(0.0, np.max(self.lim_lo - v), np.max(v - self.lim_hi)))

    def integrate(self, q: np.ndarray, dq_active: np.ndarray) -> np.ndarray:
        self._dq[:] = 0.0
        self._dq[self.active] = dq_active
        out = q.copy()
        mujoco.mj_integratePos(self.m, out, self._dq, 1.0)
        return out

    def difference(self, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """q - q_ref in the tangent space (nv), restricted to the active DoFs."""
        mujoco.mj_differentiatePos(self.m, self._v, 1.0, q_ref, q)
        return self._v[self.active].copy()

    # ---- markers
    def forward(self, q: np.ndarray) -> np.ndarray:
        """World positions of the markers (K x 3, m) at pose q (kinematics and com positions updated)."""
        d = self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(self.m, d)
        mujoco.mj_comPos(self.m, d)
        R = d.xmat[self.bid].reshape(-1, 3, 3)
        return d.xpos[self.bid] + np.einsum("kij,kj->ki", R, self.offsets)

    def body_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions K x 3, rotations K x 3 x 3) of the markers' bodies at the last forward()."""
        return self.d.xpos[self.bid].copy(), self.d.xmat[self.bid].reshape(-1, 3, 3).copy()

    def jacobian(self, points: np.ndarray) -> np.ndarray:
        """d(marker position)/d(active DoFs), (3K x n_active), analytic (mj_jac) at the last forward()."""
        J = np.empty((3 * self.K, len(self.active)))
        for k in range(self.K):
            mujoco.mj_jac(self.m, self.d, self._jacp, None, points[k], int(self.bid[k]))
            J[3 * k:3 * k + 3] = self._jacp[:, self.active]
        return J

    def set_root(self, q: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """q with the free root at rotation R and position t (world)."""
        q = q.copy()
        if self.free_dof is None:
            return q
        a = int(self.m.jnt_qposadr[self.free_jnt])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
        q[a:a + 3] = t
        q[a + 3:a + 7] = quat
        return q

    def joint_names(self) -> list[str]:
        return [self.m.joint(j).name for j in range(self.m.njnt)]
