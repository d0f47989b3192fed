"""Forward kinematics for a batch of poses: the one engine that validation, scaling and analysis share."""

from __future__ import annotations

import numpy as np

from .model import Model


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

    def __init__(self, model: Model):
        self.model = model
        self.bodies = model.order()
        self.index = {b: i for i, b in enumerate(self.bodies)}
        self.dof_names = model.dof_names()
        dof_index = {n: i for i, n in enumerate(self.dof_names)}
        self._steps = []
        for b in self.bodies[1:]:
            j = model.joints[b]
            self._steps.append(
                (
                    self.index[b],
                    self.index[j.parent],
                    np.asarray(j.position, float),
                    np.asarray(j.rotation, float),
                    [(dof_index[d.name], np.asarray(d.axis, float)) for d in j.dofs],
                )
            )

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (P, B, 3, 3) and positions (P, B, 3) of each body frame in the root frame."""
        q = np.atleast_2d(np.asarray(q, float))
        P, B = q.shape[0], len(self.bodies)
        R = np.empty((P, B, 3, 3))
        p = np.empty((P, B, 3))
        R[:, 0] = np.eye(3)
        p[:, 0] = 0.0
        for child, parent, pos, rot, dofs in self._steps:
            Rp = R[:, parent]
            p[:, child] = p[:, parent] + Rp @ pos
            Rc = Rp @ rot
            for k, axis in dofs:
                Rc = Rc @ axis_angle_matrices(axis, q[:, k])
            R[:, child] = Rc
        return R, p

    def transform_points(self, q: np.ndarray, body: str, points: np.ndarray) -> np.ndarray:
        """Points fixed in `body` expressed in the root frame, (P, N, 3)."""
        R, p = self.forward(q)
        i = self.index[body]
        return np.einsum("pij,nj->pni", R[:, i], points) + p[:, i, None, :]
