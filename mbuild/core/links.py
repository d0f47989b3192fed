"""Which URDF link carries each body: every body its own link, or (pybullet's `merge_fixed`) the
bodies behind fixed joints merged into their parent's link. The URDF writer, its muscle sidecar, the
pybullet runtime and the cross-simulator check all place things by this one map."""

from __future__ import annotations

import numpy as np

from mbuild.core.model import Model


def merges_fixed(model: Model) -> bool:
    return bool(model.simulation.get("pybullet", {}).get("merge_fixed", False))


def link_frames(model: Model, merge: bool | None = None) -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """body -> (URDF link carrying it, R, p of the body frame in that link's frame). Without merging
    every body is its own link at the identity."""
    merge = merges_fixed(model) if merge is None else merge
    out = {}
    for name in model.order():
        j = model.joints.get(name)
        if j is None or not j.fixed or not merge:
            out[name] = (name, np.eye(3), np.zeros(3))
            continue
        link, Rl, pl = out[j.parent]
        p = pl + Rl @ j.position
        R = Rl @ j.rotation
        if np.any(j.child_position) or not np.array_equal(j.child_rotation, np.eye(3)):
            p = p - R @ j.child_rotation.T @ j.child_position
            R = R @ j.child_rotation.T
        out[name] = (link, R, p)
    return out
