"""Model reduction for engines with size limits (recipe `reduce:`): chosen DoFs are welded at their
rest-pose value, in the IR, before any back end sees the model.

A joint's child frame is `position`, `rotation`, then R(dof_1, q_1) R(dof_2, q_2) ... . Welding folds a
DoF's rotation at its weld value into `rotation`:
- every DoF of a joint welded: the joint becomes fixed, rotation := rotation R(d1, v1) R(d2, v2) ...;
- leading DoFs welded (d1 .. dk, the later ones kept): rotation := rotation R(d1, v1) .. R(dk, vk) and
  the kept DoFs keep their axes, which are expressed in the frame after the preceding rotations.
- a welded DoF *after* a kept one is refused (MbuildError naming the DoF). It could be moved past the
  later DoFs (R(b, v) R(c) = R(R(b, v) c) R(b, v)) and folded into the child offset frame, but the URDF
  back end has no child offset frame (its child link frame is the joint frame), so the result could not
  be exported as the same kinematics.

Welded DoFs leave every pose (`model.poses`); a pose's value of a welded DoF other than the weld value
is dropped with it (the report counts such poses)."""

from __future__ import annotations

from fnmatch import fnmatchcase

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import axis_angle_matrices
from mbuild.core.model import Model


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return axis_angle_matrices(np.asarray(axis, float), np.array([float(angle)]))[0]


def select(model: Model, patterns: list[str], file: str | None = None) -> list[str]:
    """The DoF names matched by `patterns` (names or fnmatch patterns), in model order; a pattern
    matching nothing is an error naming its recipe key."""
    names = model.dof_names()
    chosen: set[str] = set()
    for i, pat in enumerate(patterns):
        hit = [n for n in names if fnmatchcase(n, pat)]
        if not hit:
            raise MbuildError(f"{pat!r} matches no DoF of the model (e.g. {', '.join(names[:3])})",
                              file=file, key=f"reduce.weld[{i}]")
        chosen.update(hit)
    return [n for n in names if n in chosen]


def apply(model: Model, reduce_cfg: dict | None, rest_pose: dict[str, float], file: str | None = None) -> dict:
    """Weld the DoFs `reduce_cfg['weld']` selects at their `rest_pose` value (radians; missing = 0),
    transforming `model` in place. Returns the report (kept and welded DoFs, link counts)."""
    reduce_cfg = reduce_cfg or {}
    welded = select(model, reduce_cfg.get("weld", []), file)
    weld = set(welded)
    values = {n: float(rest_pose.get(n, 0.0)) for n in welded}
    owner = {d.name: j.child for j in model.ordered_joints() for d in j.dofs}
    for j in model.ordered_joints():
        flags = [d.name in weld for d in j.dofs]
        if not any(flags):
            continue
        n_lead = next((k for k, f in enumerate(flags) if not f), len(flags))
        late = [d.name for d, f in zip(j.dofs[n_lead:], flags[n_lead:]) if f]
        if late:
            raise MbuildError(
                f"cannot weld DoF {late[0]!r} of joint {j.name!r}: it follows the kept DoF "
                f"{j.dofs[n_lead].name!r}; only a joint's leading DoFs (or all of them) can be welded, "
                "because the URDF has no child offset frame to fold a later rotation into",
                file=file, key="reduce.weld")
        R = np.asarray(j.rotation, float)
        for d in j.dofs[:n_lead]:
            R = R @ _rot(d.axis, values[d.name])
        j.rotation = R
        j.dofs = j.dofs[n_lead:]
    dropped = 0
    for name, pose in model.poses.items():
        for n in list(pose):
            if n in weld:
                if abs(pose[n] - values[n]) > 1e-12:
                    dropped += 1
                del pose[n]
    kept = model.dof_names()
    groups: dict[str, dict[str, int]] = {}
    for j in model.ordered_joints():
        g = groups.setdefault(model.bodies[j.child].group, {"kept": 0, "welded": 0})
        g["kept"] += len(j.dofs)
    for n in welded:
        groups.setdefault(model.bodies[owner[n]].group, {"kept": 0, "welded": 0})["welded"] += 1
    moving = [j for j in model.ordered_joints() if not j.fixed]
    return {
        "kept_dofs": kept,
        "welded_dofs": {n: values[n] for n in welded},
        "groups": groups,
        "moving_joints": len(moving),
        "fixed_joints": sum(1 for j in model.ordered_joints() if j.fixed),
        # a URDF link per kept DoF (multi-DoF joints through interim links) when fixed joints are merged
        "urdf_links_merged": len(kept),
        "urdf_links_unmerged": len(kept) + sum(1 for j in model.ordered_joints() if j.fixed),
        "poses_values_dropped": dropped,
    }
