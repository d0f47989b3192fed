"""Charles et al.'s wrap objects carried onto this model's bones with the registration, for the
native-wrapping path model (`hindlimb.paths: wrapping`; the back ends export them, io/wrapping.py).

An object's centre is mapped like any point (affine and warp); its frame and size by the map's
local linear part at the centre (central differences over the object's own size, so that the warp's
bending at a smaller scale does not turn it): the frame is that Jacobian's rotation applied to the
object's axes, and each dimension scales by how much the Jacobian stretches the axis it lies along."""

from __future__ import annotations

import numpy as np

from mbuild.core.kinematics import frame_in, zero_pose_frames
from mbuild.core.model import Model, Muscle, PathWrap, WrapObject
from mbuild.stages.muscles import mirror_body
from mbuild.stages.transfer import rotation_part
from mbuild.stages.wrapfit import mirrored as reflect


def _jacobian(f, c: np.ndarray, h: float) -> np.ndarray:
    J = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        J[:, i] = (f(c + e) - f(c - e)) / (2 * h)
    return J


def carry(mouse: Model, charles: Model, regs: dict, cfg: dict, names: list[str], side: str = "R") -> dict[str, WrapObject]:
    """The named Charles wrap objects on this model's bones, named `<side>_<name>`."""
    mf, cf = zero_pose_frames(mouse), zero_pose_frames(charles)
    out = {}
    for name in names:
        w = charles.wrap_objects[name]
        reg = regs[cfg["carried_by"][w.body]]
        R0, p0 = frame_in(cf, w.body, reg.charles_body)
        c = R0 @ np.asarray(w.position, float) + p0
        axes = R0 @ np.asarray(w.rotation, float)  # the object's axes in the registered bone's frame
        size = float(np.max(w.dimensions))
        J = _jacobian(reg.apply, c, max(size, 5e-4))
        stretch = np.linalg.norm(J @ axes, axis=0)
        d = np.asarray(w.dimensions, float)
        if w.kind == "WrapCylinder":
            dims = np.array([d[0] * np.sqrt(stretch[0] * stretch[1]), d[1] * stretch[2]])
        elif w.kind == "WrapEllipsoid":
            dims = d * stretch
        else:  # sphere, torus: one scale
            dims = d * float(np.cbrt(np.prod(stretch)))
        host = cfg["targets"][w.body][0]
        Rb, pb = frame_in(mf, host, reg.frame_body)
        out[f"{side}_{name}"] = WrapObject(f"{side}_{name}", host, w.kind, Rb.T @ (reg.apply(c) - pb),
                                           Rb.T @ rotation_part(J) @ axes, w.quadrant, dims)
    return out


def wrapped(m: Muscle, side: str = "R") -> Muscle:
    """The muscle's wraps renamed onto this model's (side-prefixed) objects."""
    m.wraps = [f"{side}_{w}" for w in m.wraps]
    m.path_wraps = {f"{side}_{w}": PathWrap(p.method, tuple(p.range)) for w, p in m.path_wraps.items()}
    return m


def mirrored(mouse: Model, objects: dict[str, WrapObject], side: str = "L") -> dict[str, WrapObject]:
    frames = zero_pose_frames(mouse)
    return {side + n[1:]: reflect(w, side + n[1:], mirror_body(w.body, side), frames) for n, w in objects.items()}


def to_json(w: WrapObject) -> dict:
    return {"name": w.name, "body": w.body, "kind": w.kind, "position": np.asarray(w.position).tolist(),
            "rotation": np.asarray(w.rotation).tolist(), "quadrant": w.quadrant,
            "dimensions": np.asarray(w.dimensions).tolist()}


def from_json(d: dict) -> WrapObject:
    return WrapObject(d["name"], d["body"], d["kind"], np.array(d["position"]), np.array(d["rotation"]),
                      d["quadrant"], np.array(d["dimensions"]))
