"""SDF skeleton -> recipe. The SDF splits each multi-DoF joint into a chain of revolute joints through
massless `*_interim_*` links that share the child's frame; the recipe keeps one joint per bone with
its ordered DoFs instead."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core.errors import MbuildError

_GROUP_PATTERNS = [
    ("pelvis", r"Pelvis$"),
    ("head", r"Head$"),
    ("tail", r"Tail\d+$"),
    ("spine", r"(Cervical|Thoracic|Lumbar)\d+$"),
    ("hindlimb", r"[LR](Femur|Tibia|Tarsus|Metatarsus\d|BPhalange\d)"),
    ("forelimb", r"[LR](Scapula|Humerus|Ulna|Radius|Carpus|MetaCarpus\d|FPhalange\d)"),
]


def group_of(name: str) -> str | None:
    for group, pattern in _GROUP_PATTERNS:
        if re.match(pattern, name):
            return group
    return None


def _pose(el, file: str, key: str) -> np.ndarray:
    p = el.find("pose")
    if p is None or not (p.text or "").strip():
        return np.zeros(6)
    vals = p.text.split()
    if len(vals) != 6:
        raise MbuildError(f"<pose> needs 6 numbers, got {len(vals)}", file=file, key=key)
    return np.array([float(v) for v in vals])


def _matrix(pose: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", pose[3:]).as_matrix()
    T[:3, 3] = pose[:3]
    return T


def _deg(rad: float) -> float:
    # the SDF stores ranges as radians converted from whole or decimal degrees
    return round(math.degrees(rad), 9) + 0.0


def _num(x: float) -> float:
    return float(x) + 0.0


def read_sdf(path: Path, data_root: Path) -> dict:
    """Parse an SDF model into recipe `bodies` (mesh keys relative to the data root)."""
    path = Path(path).resolve()
    f = str(path)
    try:
        tree = etree.parse(str(path))
    except (OSError, etree.XMLSyntaxError) as e:
        raise MbuildError(f"cannot read SDF: {e}", file=f) from None
    model = tree.find(".//model")
    if model is None:
        raise MbuildError("no <model> element", file=f)
    links, meshes = {}, {}
    for link in model.findall("link"):
        name = link.get("name")
        links[name] = _matrix(_pose(link, f, f"link {name}"))
        uri = link.find("visual/geometry/mesh/uri")
        if uri is None:
            uri = link.find("collision/geometry/mesh/uri")
        if uri is not None:
            mesh_path = (path.parent / uri.text.strip()).resolve()
            try:
                meshes[name] = mesh_path.relative_to(data_root).as_posix()
            except ValueError:
                raise MbuildError(
                    f"mesh {uri.text} lies outside the data root {data_root}", file=f, key=f"link {name}"
                ) from None
    joints, warnings = {}, []
    for j in model.findall("joint"):
        name, jtype = j.get("name"), j.get("type")
        key = f"joint {name}"
        if jtype not in ("revolute", "fixed"):
            raise MbuildError(f"joint type {jtype!r} not supported: expected revolute or fixed", file=f, key=key)
        parent, child = j.findtext("parent"), j.findtext("child")
        for role, link in (("parent", parent), ("child", child)):
            if link not in links:
                raise MbuildError(f"unknown {role} link {link!r}", file=f, key=key)
        if child in joints:
            raise MbuildError(f"link {child!r} is the child of two joints", file=f, key=key)
        if np.any(_pose(j, f, key)):
            raise MbuildError("joint <pose> offsets are not supported: expected 0 0 0 0 0 0", file=f, key=key)
        entry = {"name": name, "type": jtype, "parent": parent}
        if jtype == "revolute":
            axis = [float(v) for v in j.findtext("axis/xyz").split()]
            lo = float(j.findtext("axis/limit/lower", "-inf"))
            hi = float(j.findtext("axis/limit/upper", "inf"))
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise MbuildError("revolute joint needs finite <lower>/<upper> limits", file=f, key=key)
            if lo > hi:
                # the released SDF mirrors left-side limits by negating both bounds without
                # swapping them; as a range that means [hi, lo]
                warnings.append(f"joint {name}: <lower> {_deg(lo)} > <upper> {_deg(hi)} deg, read as [{_deg(hi)}, {_deg(lo)}]")
                lo, hi = hi, lo
            entry.update(axis=axis, range=[_deg(lo), _deg(hi)])
        joints[child] = entry

    def is_interim(link: str) -> bool:
        # geometry-less link entered through a revolute joint: one step of a multi-DoF joint
        return link not in meshes and link in joints and joints[link]["type"] == "revolute"

    kept = [name for name in links if not is_interim(name)]
    bodies = []
    for name in kept:
        group = group_of(name) or group_of(re.sub(r"_interim.*$", "", name))
        if group is None:
            raise MbuildError("cannot tell the body group (hindlimb, forelimb, ...) from its name", file=f, key=f"link {name}")
        body = {"name": name, "group": group}
        if name in meshes:
            body["mesh"] = meshes[name]
        if name in joints:
            chain, cur = [], name
            while True:
                chain.append(joints[cur])
                parent = joints[cur]["parent"]
                if not is_interim(parent):
                    break
                if not np.allclose(links[parent], links[name], atol=1e-12):
                    raise MbuildError(
                        f"interim link {parent!r} does not share the frame of {name!r}", file=f, key=f"link {parent}"
                    )
                cur = parent
            chain.reverse()
            parent = chain[0]["parent"]
            rel = np.linalg.inv(links[parent]) @ links[name]
            joint = {"name": _joint_name(name, chain), "centre": [_num(v) for v in rel[:3, 3]]}
            if not np.allclose(rel[:3, :3], np.eye(3), atol=1e-15):
                joint["orientation"] = [
                    _num(v) for v in Rotation.from_matrix(rel[:3, :3]).as_euler("xyz", degrees=True)
                ]
            joint["dofs"] = [
                {"name": c["name"], "axis": [_num(v) for v in c["axis"]], "range": c["range"]}
                for c in chain if c["type"] == "revolute"
            ]
            body["parent"] = parent
            body["joint"] = joint
        bodies.append(body)
    roots = [b["name"] for b in bodies if "parent" not in b]
    if len(roots) != 1:
        raise MbuildError(f"expected one root link, found {roots}", file=f)
    return {"root": roots[0], "bodies": bodies, "warnings": warnings}


def _joint_name(child: str, chain: list[dict]) -> str:
    if len(chain) == 1:
        return chain[0]["name"]
    prefixes = {c["name"].rsplit("_", 1)[0] for c in chain}
    return prefixes.pop() if len(prefixes) == 1 else f"{child}_joint"


def read_pose(path: Path) -> dict[str, float]:
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as e:
        raise MbuildError(f"cannot read pose file: {e}", file=path) from None
    if not isinstance(doc, dict):
        raise MbuildError("expected a mapping joint name -> angle (degrees)", file=path)
    return {k: round(float(v), 9) + 0.0 for k, v in doc.items() if float(v) != 0.0}


# The SDF's default_pose.yaml still uses the forelimb joint names of an earlier skeleton
OLD_FORELIMB_NAMES = {"Humerus_rotation": "Shoulder_rotation", "Humerus_adduction": "Shoulder_adduction",
                      "Humerus_flexion": "Shoulder_flexion", "Radius_flexion": "Elbow_flexion",
                      "Ulna_rotation": "Elbow_supination", "Carpus_inversion": "Wrist_adduction",
                      "Carpus_flexion": "Wrist_flexion"}


def rest_pose(raw: dict[str, float], ranges: dict[str, tuple[float, float]], margin: float = 1.0):
    """A rest pose the model can start from: `raw` (degrees) with the old forelimb names mapped to this
    skeleton's, and every value brought `margin` degrees inside its DoF's range (a value at or beyond
    a limit would start the simulation on the limit spring). Returns (pose, notes: DoF -> why)."""
    pose, notes = {}, {}
    for k, v in raw.items():
        name = k[0] + OLD_FORELIMB_NAMES[k[1:]] if k[1:] in OLD_FORELIMB_NAMES else k
        if name != k:
            notes[name] = f"default_pose {k}"
        pose[name] = float(v)
    for name, (lo, hi) in ranges.items():
        v = pose.get(name, 0.0)
        if lo + margin <= v <= hi - margin:
            continue
        new = 0.5 * (lo + hi) if hi - lo < 2 * margin else min(max(v, lo + margin), hi - margin)
        source = notes.get(name, "default_pose") if name in pose else "0"
        notes[name] = f"{source} {v:.1f} outside or on [{lo:g}, {hi:g}]: {margin:g} deg inside the range"
        pose[name] = new
    return {k: round(v, 6) + 0.0 for k, v in pose.items() if k in ranges and round(v, 6) != 0.0}, notes
