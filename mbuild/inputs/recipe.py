"""Recipes: the model as data. Loading validates against the JSON Schema, then checks what a schema
cannot (names, parents, cycles, ranges, sources), and builds the IR."""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from mbuild.inputs import check
from mbuild.core.errors import MbuildError
from mbuild.core.model import Body, Dof, Joint, LimitSpring, MeshRef, Model
from mbuild.inputs.sources import LANDMARKS, Manifest, data_root  # LANDMARKS: Charles et al.'s landmarks on
# this model's bones (package data; read by the register stage, checked here)

DEFAULT_LIMITS = {"stiffness": 0.01, "damping": 1e-4, "transition": 5.0}


@lru_cache(maxsize=1)
def schema() -> dict:
    return json.loads(resources.files("mbuild").joinpath("schema/recipe.schema.json").read_text())


def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _as_recipe(doc, path: Path) -> dict:
    if doc is None:
        raise MbuildError("the file is empty: expected a recipe (a mapping of keys such as schema, name, "
                          "bodies)", file=path)
    if not isinstance(doc, dict):
        raise MbuildError(f"not a recipe: expected a mapping of keys, got a {type(doc).__name__}", file=path)
    return doc


def _read_yaml(path: Path, seen: tuple = ()) -> dict:
    doc = _as_recipe(check.read_yaml(path, "recipe"), path)
    if "extends" in doc:
        ext = doc["extends"]
        if not isinstance(ext, str) or not ext.strip():
            raise MbuildError(f"expected the path of a recipe file, got {check.shorten(ext, 80)}", file=path,
                              key="extends")
        try:
            base_path = (path.parent / ext).resolve()
        except (OSError, RuntimeError, ValueError) as e:
            raise MbuildError(f"not a usable path: {e}", file=path, key="extends") from None
        if base_path in seen:
            raise MbuildError("recipes extend each other in a cycle", file=path, key="extends")
        if not base_path.is_file():
            what = "is a directory, not a recipe file" if base_path.is_dir() else "not found"
            raise MbuildError(f"the recipe it extends {what}: {base_path}", file=path, key="extends")
        try:
            base = _read_yaml(base_path, seen + (base_path,))
        except MbuildError as e:
            if e.file != str(base_path):
                raise
            raise MbuildError(f"{e.message} (extended by {path}, key extends)", file=e.file, key=e.key) from None
        if "schema" not in base:
            raise MbuildError(f"{base_path} is not a recipe (no 'schema' key)", file=path, key="extends")
        # a variant recipe replaces whole top-level sections of the recipe it extends, except
        # `simulation`, whose engines it replaces one by one (a pybullet variant keeps the MuJoCo and
        # OpenSim choices of its base); paths it inherits stay relative to the file that wrote them
        if "sources" in base and "sources" not in doc and isinstance(base["sources"], str):
            doc["sources"] = str((base_path.parent / base["sources"]).resolve())
        if isinstance(base.get("simulation"), dict) and isinstance(doc.get("simulation"), dict):
            doc["simulation"] = {**base["simulation"], **doc["simulation"]}
        doc = {**base, **{k: v for k, v in doc.items() if k != "extends"}}
    return doc


def read(path: Path) -> dict:
    """Parse and check a recipe file (following `extends`): safe YAML, the schema, finite and
    physically sensible numbers."""
    path = Path(path)
    try:
        resolved = path.resolve()
    except (OSError, RuntimeError, ValueError) as e:
        raise MbuildError(f"not a usable path: {e}", file=path) from None
    doc = _read_yaml(resolved, (resolved,))
    check_schema(doc, schema(), path)
    check.check_numbers(doc, path)
    return doc


def check_schema(doc: dict, schema_doc: dict, path: Path) -> None:
    """The first of the document's schema errors (the shallowest) as an MbuildError naming the key."""
    validator = jsonschema.Draft202012Validator(schema_doc)
    errors = sorted(validator.iter_errors(doc), key=lambda e: (len(e.path), list(map(str, e.path))))
    if errors:
        e = errors[0]
        # name the body rather than only its index, which is what a person looks for in the file
        key = _key(e.absolute_path)
        if len(e.absolute_path) >= 2 and e.absolute_path[0] == "bodies" and isinstance(doc, dict):
            try:
                key += f" (body {doc['bodies'][e.absolute_path[1]]['name']})"
            except (KeyError, TypeError, IndexError):
                pass
        message = e.message
        if e.validator == "additionalProperties" and isinstance(e.schema.get("properties"), dict):
            message += f"; expected one of: {', '.join(e.schema['properties'])}"
        try:
            shown = repr(e.instance)
        except RecursionError:
            shown = ""
        if len(shown) > check.MAX_SHOWN and shown in message:
            message = message.replace(shown, check.shorten(shown))
        raise MbuildError(f"{check.shorten(message, 600)} (schema: {'/'.join(map(str, e.schema_path))})",
                          file=path, key=key)


def prepare(path: Path, data: str | None = None) -> tuple[Model, dict, Manifest, int]:
    """Every check that needs no expensive stage: the recipe (see `read`), names and graph, the
    sources (inside the data root, listed, checksums), unique mesh file names, readable meshes, and
    the bodies the hindlimb landmarks need. Returns (IR, raw recipe, manifest, sources verified)."""
    path = Path(path)
    doc = read(path)
    try:
        manifest_path = (path.parent / doc["sources"]).resolve()
    except (OSError, RuntimeError, ValueError) as e:
        raise MbuildError(f"not a usable path: {e}", file=path, key="sources") from None
    manifest = Manifest(manifest_path, data_root(data, near=path), referrer=str(path))
    model = build_model(doc, path, manifest)
    f = str(path)
    for i, m in enumerate(doc.get("muscles") or []):
        check.data_path(m["source"], manifest.root, f, f"muscles[{i}].source", "muscle source")
        manifest.resolve(m["source"], f, f"muscles[{i}].source")
    if doc.get("hindlimb"):
        ref = doc["hindlimb"]["reference"]
        check.data_path(ref, manifest.root, f, "hindlimb.reference", "reference model")
        manifest.resolve(ref, f, "hindlimb.reference")
        check.check_landmarks(model, f, LANDMARKS)
    for b in model.bones():
        check.check_mesh(b.mesh.path, b.mesh.scale, key=f"{b.mesh.key} (units, body {b.name})")
    return model, doc, manifest, len(manifest.verified)


def build_model(doc: dict, path: Path, manifest: Manifest) -> Model:
    f = str(path)
    # an animal's body groups are the recipe's to declare (the mouse's: pelvis, spine, head, ...)
    groups = doc.get("groups")
    bodies: dict[str, Body] = {}
    joints: dict[str, Joint] = {}
    joint_names: set[str] = set()
    dof_names: set[str] = set()
    out_names: dict[str, tuple[str, str]] = {}
    for i, b in enumerate(doc["bodies"]):
        key = f"bodies[{i}]"
        name = b["name"]
        if name in bodies:
            raise MbuildError(f"duplicate body name {name!r}", file=f, key=f"{key}.name")
        mesh = None
        if "mesh" in b:
            mkey = f"{key}.mesh (body {name})"
            check.data_path(b["mesh"], manifest.root, f, mkey, "mesh")
            src = manifest.get(b["mesh"], f, mkey)
            mesh = MeshRef(src.key, manifest.resolve(src.key, f, mkey), src.scale)
            # every mesh is copied into meshes/ under its file name: two different files with one
            # name would overwrite each other
            other = out_names.get(mesh.filename.lower())
            if other is not None and other[1] != src.key:
                raise MbuildError(
                    f"mesh file name {mesh.filename!r} of body {name!r} ({src.key}) is also that of body "
                    f"{other[0]!r} ({other[1]}): they would overwrite each other in meshes/", file=f, key=mkey)
            out_names[mesh.filename.lower()] = (name, src.key)
        if groups is not None and b["group"] not in groups:
            raise MbuildError(f"group {b['group']!r} of body {name!r} is not among the recipe's groups "
                              f"({', '.join(groups)})", file=f, key=f"{key}.group")
        bodies[name] = Body(name=name, group=b["group"], mesh=mesh)
        if "joint" not in b:
            continue
        jd = b["joint"]
        jkey = f"{key}.joint (body {name})"
        if jd["name"] in joint_names:
            raise MbuildError(f"duplicate joint name {jd['name']!r}", file=f, key=f"{jkey}.name")
        joint_names.add(jd["name"])
        dofs = []
        for k, d in enumerate(jd["dofs"]):
            dkey = f"{jkey}.dofs[{k}]"
            if d["name"] in dof_names:
                raise MbuildError(f"duplicate DoF name {d['name']!r}", file=f, key=f"{dkey}.name")
            dof_names.add(d["name"])
            axis = np.asarray(d["axis"], float)
            # normalise without overflow or underflow: scale by the largest component first
            big = float(np.max(np.abs(axis))) if np.all(np.isfinite(axis)) else float("nan")
            if not np.isfinite(big):
                raise MbuildError("axis must be a finite vector", file=f, key=f"{dkey}.axis")
            if big < 1e-12 or np.linalg.norm(axis / big) * big < 1e-12:
                raise MbuildError("axis must be a non-zero vector", file=f, key=f"{dkey}.axis")
            unit = axis / big
            unit = unit / np.linalg.norm(unit)
            lo, hi = d["range"]
            if lo > hi:
                raise MbuildError(
                    f"range min {lo} > max {hi}: expected [min, max] in degrees", file=f, key=f"{dkey}.range"
                )
            dofs.append(Dof(d["name"], unit, float(np.radians(lo)), float(np.radians(hi))))
        rot = Rotation.from_euler("xyz", jd.get("orientation", [0, 0, 0]), degrees=True).as_matrix()
        if not jd.get("orientation"):
            rot = np.eye(3)
        joints[name] = Joint(jd["name"], b["parent"], name, np.asarray(jd["centre"], float), rot, dofs)

    root = doc["root"]["body"]
    if root not in bodies:
        raise MbuildError(f"root body {root!r} is not among the bodies", file=f, key="root.body")
    if root in joints:
        raise MbuildError(f"root body {root!r} must not have a parent", file=f, key="root.body")
    for i, b in enumerate(doc["bodies"]):
        name = b["name"]
        if name == root:
            continue
        if name not in joints:
            raise MbuildError(
                f"body {name!r} has no parent: every body but the root needs parent and joint",
                file=f, key=f"bodies[{i}]",
            )
        if joints[name].parent not in bodies:
            raise MbuildError(
                f"unknown parent {joints[name].parent!r} of body {name!r}", file=f, key=f"bodies[{i}].parent"
            )
    # a body that cannot reach the root by following parents sits on a cycle; each body is walked
    # once (the bodies known to reach the root stop a walk), so this is linear in the bodies
    reaches = {root}
    for name in bodies:
        path, on_path, cur = [], set(), name
        while cur not in reaches:
            if cur in on_path:
                cycle = " -> ".join(path[path.index(cur):] + [cur])
                raise MbuildError(f"parent cycle: {cycle}", file=f, key="bodies")
            on_path.add(cur)
            path.append(cur)
            cur = joints[cur].parent
        reaches.update(path)

    lim = {**DEFAULT_LIMITS, **doc.get("limits", {})}
    model = Model(
        name=doc["name"],
        root=root,
        floating=doc["root"].get("floating", True),
        bodies=bodies,
        joints=joints,
        limits=LimitSpring(lim["stiffness"], lim["damping"], float(np.radians(lim["transition"]))),
        simulation=doc.get("simulation", {}),
    )
    for pname, pose in doc.get("poses", {}).items():
        unknown = sorted(set(pose) - dof_names)
        if unknown:
            raise MbuildError(f"unknown DoF {unknown[0]!r} in pose", file=f, key=f"poses.{pname}")
        model.poses[pname] = {k: float(np.radians(v)) for k, v in pose.items()}
    return model


class _Dumper(yaml.SafeDumper):
    pass


def _represent_list(dumper, data):
    # vectors and ranges on one line, the way a person writes them
    flow = all(isinstance(x, (int, float)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)


def dump(doc: dict, header: str = "") -> str:
    return header + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=120)


def check_only(recipe_path, data: str | None = None) -> dict:
    """Everything `mbuild build` checks before its first expensive stage; returns counts."""
    model, doc, manifest, verified = prepare(Path(recipe_path), data)
    n_dofs = sum(len(j.dofs) for j in model.joints.values())
    return {"bodies": len(model.bodies), "dofs": n_dofs, "sources": verified}
