"""Where a model stands: the height at which its root puts the lowest bone point a given clearance
above a floor at z = 0 (z up, as the engines' gravity), from the bones' convex hulls."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mbuild.core import meshes
from mbuild.core.kinematics import Kinematics
from mbuild.core.model import Model


@lru_cache(maxsize=256)
def _hull(path: str, scale: float) -> np.ndarray:
    return np.asarray(meshes.convex_hull(path, scale).vertices)


def lowest_point(model: Model, q: np.ndarray) -> float:
    """z of the lowest hull vertex at pose q with the root frame at the origin, unrotated."""
    kin = Kinematics(model)
    R, p = kin.forward(np.asarray(q, float)[None])[:2]
    low = np.inf
    for name, i in kin.index.items():
        body = model.bodies[name]
        if body.mesh is None:
            continue
        v = _hull(str(body.mesh.path), body.mesh.scale)
        low = min(low, float((v @ R[0, i].T + p[0, i])[:, 2].min()))
    return low if np.isfinite(low) else 0.0


def root_height(model: Model, q: np.ndarray, clearance: float) -> float:
    """Root z that puts the lowest bone point `clearance` above the floor."""
    return clearance - lowest_point(model, q)


def lowest_sphere_point(model: Model, spheres, pose: dict[str, float] | None = None) -> float:
    """Lowest z (root frame, m) of any contact sphere's surface in `pose` (default: the rest pose),
    with the root at the origin and unrotated."""
    kin = Kinematics(model)
    q = model.pose_vector(model.poses.get("rest", {}) if pose is None else pose)
    R, p = kin.forward(q)
    z = [float((R[0, kin.index[b]] @ c + p[0, kin.index[b]])[2]) - r for b, c, r in spheres]
    return min(z)
