"""Muscles stage: read muscle files into the IR, mirror them onto the other side, and fill the
parameters the sources lack.

Mirroring: the skeleton is symmetric about the sagittal plane x = 0 (left joint centres are the
right ones with x negated, exactly; the left meshes mirror the right within 3.5 um), and every body
frame is parallel to the model frame at the zero pose, so a right waypoint (x, y, z) on RBone is the
left waypoint (-x, y, z) on LBone.

l_slack: the paper's forelimb file has none. `manal_buchanan` estimates it by the paper's Appendix C
(stages/slack.py); `table2` takes Table 2's value, marked provisional; `rest_pose` (and a muscle
Table 2 lacks) gets the l_slack that puts its fibres at optimal length in the rest pose,
l_slack = l_mt(rest) - l_opt cos(alpha_o), also marked provisional."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics, MusclePaths, length_ranges, sample_poses, span, zero_pose_frames  # noqa: F401 (length_ranges: re-exported)
from mbuild.core.model import Model, Muscle, Waypoint
from mbuild.inputs.sources import TABLES, Manifest
from mbuild.inputs import cache
from mbuild.stages import slack
from mbuild.stages import subject_scale

MIRROR = np.array([-1.0, 1.0, 1.0])
MODELS = {"millard_rt", "degroote", "hill_rigid"}


def table2() -> dict:
    doc = yaml.safe_load((TABLES / "table2.yaml").read_text())
    cols = doc["columns"]
    return {part: {k: dict(zip(cols, v)) for k, v in doc[part].items()} for part in ("hindlimb", "forelimb")}


def _positive(value, file, key):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise MbuildError(f"expected a number, got {value!r}", file=file, key=key) from None
    if not math.isfinite(v) or v <= 0:
        raise MbuildError(f"expected a positive number, got {value!r}", file=file, key=key)
    return v


def read_farms(path: Path, model: Model, prefix: str, side: str) -> list[Muscle]:
    """FARMS muscle YAML: `muscles: {NAME: {f_max, l_opt, pennation (deg), v_max (l_opt/s), model,
    waypoints: [[{link}, {point}], ...]}}`."""
    f = str(path)
    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise MbuildError(f"cannot read muscle file: {e}", file=f) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("muscles"), dict):
        raise MbuildError("expected a 'muscles' mapping", file=f, key="muscles")
    out = []
    for raw_name, m in doc["muscles"].items():
        key = f"muscles.{raw_name}"
        if not isinstance(m, dict):
            raise MbuildError("expected a mapping", file=f, key=key)
        abbrev = raw_name[len(prefix):] if raw_name.startswith(prefix) else raw_name
        kind = m.get("model", "millard_rt")
        if kind not in MODELS:
            raise MbuildError(f"unknown muscle model {kind!r}: expected one of {sorted(MODELS)}", file=f, key=f"{key}.model")
        f_max = _positive(m.get("f_max"), f, f"{key}.f_max")
        l_opt = _positive(m.get("l_opt"), f, f"{key}.l_opt")
        pen = float(m.get("pennation", 0.0))
        if not 0.0 <= pen < 90.0:
            raise MbuildError(f"pennation must be in [0, 90) degrees, got {pen}", file=f, key=f"{key}.pennation")
        v_rel = _positive(m.get("v_max", 10.0), f, f"{key}.v_max")
        wps = m.get("waypoints") or []
        if len(wps) < 2:
            raise MbuildError(f"a path needs at least two waypoints, got {len(wps)}", file=f, key=f"{key}.waypoints")
        points = []
        for i, wp in enumerate(wps):
            wkey = f"{key}.waypoints[{i}]"
            try:
                body = next(d["link"] for d in wp if "link" in d)
                point = np.array(next(d["point"] for d in wp if "point" in d), float)
            except (StopIteration, TypeError, KeyError, ValueError):
                raise MbuildError("expected [{link: BODY}, {point: [x, y, z]}]", file=f, key=wkey) from None
            if body not in model.bodies:
                raise MbuildError(f"waypoint on unknown body {body!r}", file=f, key=wkey)
            if point.shape != (3,) or not np.all(np.isfinite(point)):
                raise MbuildError("point must be three finite numbers (m)", file=f, key=wkey)
            points.append(Waypoint(body, point))
        out.append(Muscle(name=f"{side}_{abbrev}", f_max=f_max, l_opt=l_opt, l_slack=float("nan"),
                          pennation=math.radians(pen), v_max=v_rel * l_opt, waypoints=points))
    return out


def mirror_body(body: str, side: str) -> str:
    """LFemur <-> RFemur; bodies on the midline (Pelvis, Lumbar6) are their own mirror images."""
    return side + body[1:] if body[:1] in "LR" and body[1:2].isupper() else body


def mirror(m: Muscle, side: str, model: Model, frames: dict | None = None) -> Muscle:
    """The muscle reflected in the sagittal plane x = 0 of the model frame at the zero pose. Paired
    bones mirror each other's frames exactly; a midline bone's own frame may sit a few nm off the
    plane (the spine's do), so its points are reflected in the model frame, not in the bone's.
    `frames` (from `zero_pose_frames`) saves recomputing them for every muscle."""
    wps = []
    for w in m.waypoints:
        body = mirror_body(w.body, side)
        if body not in model.bodies:
            raise MbuildError(f"no mirror body {body!r} for waypoint on {w.body!r}", key=f"muscle {m.name}")
        point = w.point * MIRROR
        if body == w.body:
            if frames is None:
                frames = zero_pose_frames(model)
            Rb, pb = frames[body]
            point = Rb.T @ (MIRROR * (Rb @ w.point + pb) - pb)
        wps.append(Waypoint(body, point))
    return replace(m, name=side + m.name[1:], waypoints=wps, provisional=dict(m.provisional))


def load(model: Model, settings: list[dict], manifest: Manifest, recipe_file: str) -> None:
    """Fill model.muscles from the recipe's `muscles` entries."""
    tables = table2()
    kin = Kinematics(model)
    rest = model.pose_vector(model.poses.get("rest", {}))
    for i, entry in enumerate(settings):
        key = f"muscles[{i}]"
        path = manifest.resolve(entry["source"], recipe_file, f"{key}.source")
        side = entry.get("side", "R")
        group = entry.get("group", "forelimb")
        muscles = read_farms(path, model, entry.get("prefix", ""), side)
        subject_scale.scale_muscles(model, muscles)  # a subject recipe's `scale:` (no-op without)
        table = tables.get(group, {})
        if entry.get("l_slack") == "manal_buchanan":
            estimates = _manal_buchanan(model, muscles, entry, manifest)
            model.reports.l_slack = (model.reports.l_slack or []) + list(estimates)
        for m in muscles:
            m.group = group
            abbrev = m.name.split("_", 1)[1]
            if entry.get("l_slack") == "manal_buchanan":
                continue
            if entry.get("l_slack") == "table2" and abbrev in table:
                m.l_slack = table[abbrev]["l_slack_mm"] * 1e-3
                m.provisional["l_slack"] = "paper Table 2 (Appendix C estimation not yet run)"
            else:
                lmt = MusclePaths(kin, [m]).lengths(rest)[0, 0]
                m.l_slack = float(lmt - m.l_opt * math.cos(m.pennation))
                if m.l_slack <= 0:
                    raise MbuildError(f"provisional l_slack of {m.name} would be {m.l_slack:.3g} m", key=key)
                m.provisional["l_slack"] = "fibres at optimal length in the rest pose (not in Table 2)"
        if entry.get("mirror"):
            other = "L" if side == "R" else "R"
            frames = zero_pose_frames(model)
            muscles += [mirror(m, other, model, frames) for m in muscles]
        for m in muscles:
            if m.name in model.muscles:
                raise MbuildError(f"duplicate muscle {m.name!r}", file=recipe_file, key=key)
            model.muscles[m.name] = m


def skeleton_fingerprint(model: Model) -> list:
    return [[j.name, j.parent, j.position.tolist(), j.rotation.tolist(),
             [[d.name, d.axis.tolist(), d.lower, d.upper] for d in j.dofs]] for j in model.ordered_joints()]


def _manal_buchanan(model: Model, muscles: list[Muscle], entry: dict, manifest: Manifest) -> list[dict]:
    """l_slack by the paper's Appendix C for each muscle (cached by content); sets m.l_slack."""
    k = cache.key(entry, manifest.get(entry["source"]).sha256, skeleton_fingerprint(model),
                  code=("stages/slack.py", "stages/muscles.py", "core/muscle.py", "core/kinematics.py"))
    doc = cache.load("l_slack", k)
    if doc is None:
        doc = [slack.estimate(model, m) for m in muscles]
        cache.store("l_slack", k, doc)
    for m, est in zip(muscles, doc):
        m.l_slack = est["l_slack_m"]
        if est["identifiable_interval_m"] is None:
            m.provisional["l_slack"] = "Appendix C found no l_slack that all lengths agree on; compromise"
    return doc
