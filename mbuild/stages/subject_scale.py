"""Subject scaling (recipe key `scale:`): a subject's own segment sizes on this skeleton, as
OpenSim's Scale tool does it (factors per segment, from marker distances). Applied before any stage
that reads geometry, so the stages after it (inertia from the scaled hulls, the hindlimb's
registration onto the scaled bones, the muscle-length scaling) see the subject's bones:
- each body's mesh by its factor (so its volume, hence mass at a given density, by the cube);
- each joint's position in its parent by the parent's factor (the joint sits on the parent bone),
  its position in the child by the child's;
- the attachment points of muscles read from files by their body's factor, their l_opt by the mean
  factor of their bones (fibres as long, relative to the path, as before)."""

from __future__ import annotations

import dataclasses

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.model import Model, Muscle

def apply(model: Model, settings: dict, file: str) -> dict:
    groups = settings.get("groups", {}) or {}
    bones = settings.get("bones", {}) or {}
    known = {b.group for b in model.bodies.values()}
    for g in groups:
        if g not in known:
            raise MbuildError(f"unknown body group {g!r} (the model's: {', '.join(sorted(known))})", file=file,
                              key=f"scale.groups.{g}")
    for b in bones:
        if b not in model.bodies:
            raise MbuildError(f"unknown body {b!r}", file=file, key=f"scale.bones.{b}")
    factor = {name: float(bones.get(name, groups.get(b.group, 1.0))) for name, b in model.bodies.items()}
    for name, b in model.bodies.items():
        if b.mesh is not None and factor[name] != 1.0:
            b.mesh = dataclasses.replace(b.mesh, scale=b.mesh.scale * factor[name])
    for j in model.joints.values():
        j.position = np.asarray(j.position, float) * factor[j.parent]
        j.child_position = np.asarray(j.child_position, float) * factor[j.child]
    report = {"groups": dict(groups), "bones": dict(bones), "factor": factor, "source": settings.get("source", "")}
    model.reports.subject_scale = report
    return report


def scale_muscles(model: Model, muscles: list[Muscle]) -> None:
    """Attachment points and l_opt of muscles read from a file (no-op without `scale:`)."""
    rep = model.reports.subject_scale
    if not rep:
        return
    f = rep["factor"]
    for m in muscles:
        for w in m.waypoints:
            w.point = np.asarray(w.point, float) * f[w.body]
        m.l_opt *= float(np.mean([f[w.body] for w in m.waypoints]))
