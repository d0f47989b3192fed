"""Input checks shared by `mbuild check` and `pipeline.load()`: every bad input a clean MbuildError that
names the file and the key, found before any expensive stage runs.

Reading: bytes -> UTF-8 -> safe YAML with duplicate-key detection, a nesting bound and an alias budget
(no billion laughs). Values: every number finite and of a sane magnitude, and the physical ones in
range (density, masses, limit springs, DoF ranges, axes, joint frames, poses, simulation settings).
Sources: paths stay inside the data root, output mesh file names are unique, meshes are readable."""

from __future__ import annotations

import math
import struct
from pathlib import Path, PurePosixPath

import yaml

from mbuild.core.errors import MbuildError
from mbuild.core import meshes

MAX_BYTES = 64 << 20  # a recipe or manifest larger than this is not one
MAX_DEPTH = 64  # nesting of YAML collections
MAX_ALIASES = 100  # YAML aliases per document (anchors are legitimate; exploding them is not)
ABSURD = 1e12  # no number in a recipe is this large
MAX_SHOWN = 200  # characters of a value shown in an error message


def shorten(value, limit: int = MAX_SHOWN) -> str:
    s = value if isinstance(value, str) else repr(value)
    return s if len(s) <= limit else s[:limit] + f"... ({len(s)} characters)"


# ------------------------------------------------------------------------------------------ reading
def read_bytes(path: Path, what: str = "file", referrer: str | None = None, ref_key: str | None = None) -> bytes:
    """The bytes of `path`, or a clean error (missing, a directory, unreadable, too large)."""
    path = Path(path)
    where = dict(file=referrer, key=ref_key) if referrer else dict(file=path)
    suffix = f": {path}" if referrer else ""
    try:
        if path.is_dir():
            raise MbuildError(f"{what} is a directory, not a file{suffix}", **where)
        if not path.exists():
            raise MbuildError(f"{what} not found{suffix}", **where)
        if not path.is_file():
            raise MbuildError(f"{what} is not a regular file{suffix}", **where)
        if path.stat().st_size > MAX_BYTES:
            raise MbuildError(f"{what} is larger than {MAX_BYTES >> 20} MB{suffix}", **where)
        return path.read_bytes()
    except PermissionError:
        raise MbuildError(f"{what} is not readable (permission denied){suffix}", **where) from None
    except OSError as e:
        raise MbuildError(f"{what} cannot be read: {e.strerror or e}{suffix}", **where) from None


def read_text(path: Path, what: str = "file", referrer: str | None = None, ref_key: str | None = None) -> str:
    raw = read_bytes(path, what, referrer, ref_key)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise MbuildError(f"not UTF-8 text: byte 0x{raw[e.start]:02x} at offset {e.start} (line {line})",
                          file=path) from None


class _Loader(yaml.SafeLoader):
    """Safe YAML, refusing duplicate keys, deep nesting and more than MAX_ALIASES aliases."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise yaml.YAMLError(f"more than {MAX_ALIASES} aliases (*name) at line {mark.line + 1}, "
                                     f"column {mark.column + 1}: refused (alias expansion)")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise yaml.YAMLError(f"nested deeper than {MAX_DEPTH} levels at line {mark.line + 1}, "
                                     f"column {mark.column + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                try:
                    key = self.construct_object(key_node, deep=True)
                    hash(key)
                except (TypeError, yaml.YAMLError):
                    continue  # the base class reports an unhashable key
                if key in seen:
                    m, first = key_node.start_mark, seen[key]
                    raise yaml.constructor.ConstructorError(
                        None, None,
                        f"duplicate key {shorten(key, 80)!r} at line {m.line + 1}, column {m.column + 1} "
                        f"(first at line {first.line + 1}, column {first.column + 1})", None)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep)


MAX_NODES = 200_000  # values in a document with every alias expanded


def _expanded_size(obj, memo: dict, limit: int) -> int:
    """How many values `obj` holds with every alias expanded (shared objects counted each time)."""
    if not isinstance(obj, (dict, list)):
        return 1
    if id(obj) in memo:
        return memo[id(obj)]
    memo[id(obj)] = limit + 1  # a (recursive) alias to itself is infinite
    items = list(obj.keys()) + list(obj.values()) if isinstance(obj, dict) else obj
    n = 1
    for x in items:
        n += _expanded_size(x, memo, limit)
        if n > limit:
            break
    memo[id(obj)] = n
    return n


def parse_yaml(text: str, path: Path):
    """Parse one YAML document safely; errors name the file, with line and column."""
    try:
        loader = _Loader(text)
        try:
            doc = loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        msg = " ".join(str(e).split())
        raise MbuildError(f"not valid YAML: {shorten(msg, 400)}", file=path) from None
    except RecursionError:
        raise MbuildError("not valid YAML: nested too deeply", file=path) from None
    except (ValueError, TypeError, OverflowError) as e:  # e.g. a timestamp or number the constructor rejects
        raise MbuildError(f"not valid YAML: {shorten(str(e), 200)}", file=path) from None
    if _expanded_size(doc, {}, MAX_NODES) > MAX_NODES:
        raise MbuildError(f"more than {MAX_NODES} values once its aliases are expanded: refused "
                          "(alias expansion, 'billion laughs')", file=path)
    return doc


def read_yaml(path: Path, what: str = "file", referrer: str | None = None, ref_key: str | None = None):
    return parse_yaml(read_text(path, what, referrer, ref_key), Path(path))


# ------------------------------------------------------------------------------------------ numbers
def _key(path) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _numbers(obj, path=()):
    if isinstance(obj, bool):
        return
    if isinstance(obj, (int, float)):
        yield path, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numbers(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _numbers(v, path + (i,))


def _body_key(doc: dict, path: tuple) -> str:
    key = _key(path)
    if len(path) >= 2 and path[0] == "bodies":
        try:
            key += f" (body {doc['bodies'][path[1]]['name']})"
        except (KeyError, TypeError, IndexError):
            pass
    return key


def check_numbers(doc: dict, file) -> None:
    """Every number finite and below ABSURD in magnitude; then the physical ranges (after the schema,
    which checks types and signs but lets NaN through every `minimum`)."""
    f = str(file)
    for path, v in _numbers(doc):
        if isinstance(v, float) and not math.isfinite(v):
            raise MbuildError(f"{v} is not a finite number", file=f, key=_body_key(doc, path))
        if abs(v) > ABSURD:
            raise MbuildError(f"{shorten(v, 40)} is absurdly large (|x| > {ABSURD:g})", file=f,
                              key=_body_key(doc, path))

    def bound(path: tuple, lo: float, hi: float, what: str, lo_open: bool = False) -> None:
        obj = doc
        for p in path:
            if isinstance(obj, dict) and p in obj:
                obj = obj[p]
            else:
                return
        if isinstance(obj, bool) or not isinstance(obj, (int, float)):
            return
        if obj < lo or (lo_open and obj == lo) or obj > hi:
            lo_s = f"> {lo:g}" if lo_open else f">= {lo:g}"
            raise MbuildError(f"{obj:g} is out of range: expected {lo_s} and <= {hi:g} ({what})", file=f,
                              key=_key(path))

    bound(("inertia", "density"), 0, 1e5, "kg/m^3; bone is about 1000-2000", lo_open=True)
    bound(("inertia", "target_mass"), 0, 1e3, "kg", lo_open=True)
    for g in (doc.get("inertia") or {}).get("expansion") or {}:
        bound(("inertia", "expansion", g), 0, 100, "linear factor", lo_open=True)
    bound(("limits", "stiffness"), 0, 1e6, "N m/rad")
    bound(("limits", "damping"), 0, 1e6, "N m s/rad")
    bound(("limits", "transition"), 0, 180, "degrees", lo_open=True)
    bound(("hindlimb", "thigh_length", "reference"), 0, 10, "m", lo_open=True)
    bound(("hindlimb", "thigh_length", "model"), 0, 10, "m", lo_open=True)
    bound(("muscle_lengths", "max_at_rest"), 1, 10, "l_m / l_opt", lo_open=True)
    sim = doc.get("simulation") or {}
    mj = sim.get("mujoco") or {} if isinstance(sim, dict) else {}
    for k in ("timestep",):
        bound(("simulation", "mujoco", k), 0, 1, "s", lo_open=True)
        bound(("simulation", "pybullet", k), 0, 1, "s", lo_open=True)
    if isinstance(mj, dict) and isinstance(mj.get("limit_solref"), list):
        for i, v in enumerate(mj["limit_solref"]):
            if isinstance(v, (int, float)) and v <= 0:
                raise MbuildError(f"{v:g}: expected a positive time constant and damping ratio", file=f,
                                  key=f"simulation.mujoco.limit_solref[{i}]")
    if isinstance(mj, dict) and isinstance((mj.get("floor") or {}).get("friction"), list):
        for i, v in enumerate(mj["floor"]["friction"]):
            if isinstance(v, (int, float)) and v < 0:
                raise MbuildError(f"{v:g}: friction must not be negative", file=f,
                                  key=f"simulation.mujoco.floor.friction[{i}]")
    for i, b in enumerate(doc.get("bodies") or []):
        if not isinstance(b, dict) or not isinstance(b.get("joint"), dict):
            continue
        jd, jkey = b["joint"], f"bodies[{i}].joint (body {b.get('name')})"
        for k, limit, unit in (("centre", 10.0, "m"), ("orientation", 360.0, "degrees")):
            for c, v in enumerate(jd.get(k) or []):
                if isinstance(v, (int, float)) and abs(v) > limit:
                    raise MbuildError(f"{v:g} is out of range: expected within +-{limit:g} {unit}", file=f,
                                      key=f"{jkey}.{k}[{c}]")
        for n, d in enumerate(jd.get("dofs") or []):
            if not isinstance(d, dict):
                continue
            for c, v in enumerate(d.get("range") or []):
                if isinstance(v, (int, float)) and abs(v) > 360:
                    raise MbuildError(f"{v:g} is out of range: a DoF range lies within +-360 degrees", file=f,
                                      key=f"{jkey}.dofs[{n}].range")
    for pname, pose in (doc.get("poses") or {}).items():
        for dof, v in (pose or {}).items() if isinstance(pose, dict) else ():
            if isinstance(v, (int, float)) and abs(v) > 360:
                raise MbuildError(f"{v:g} is out of range: expected within +-360 degrees", file=f,
                                  key=f"poses.{pname}.{dof}")


# -------------------------------------------------------------------------------------------- paths
def data_path(key, root: Path, file, ref_key: str, what: str = "source") -> Path:
    """`root / key`, refusing absolute paths, `..` and anything (symlinks included) that leaves root."""
    if not isinstance(key, str) or not key.strip():
        raise MbuildError(f"expected a path under the data root, got {shorten(key, 80)}", file=file, key=ref_key)
    p = PurePosixPath(key.replace("\\", "/"))
    if p.is_absolute() or key.startswith("~") or (len(key) > 1 and key[1] == ":"):
        raise MbuildError(f"{what} {shorten(key, 200)!r} is an absolute path: every source is a path under "
                          f"the data root {root}", file=file, key=ref_key)
    if ".." in p.parts:
        raise MbuildError(f"{what} {shorten(key, 200)!r} leaves the data root {root} ('..'): every source "
                          "must stay inside it", file=file, key=ref_key)
    full = Path(root) / key
    try:
        inside = full.resolve().is_relative_to(Path(root).resolve())
    except (OSError, RuntimeError, ValueError):
        inside = False
    if not inside:
        raise MbuildError(f"{what} {shorten(key, 200)!r} resolves outside the data root {root}", file=file,
                          key=ref_key)
    return full


# ------------------------------------------------------------------------------------------- meshes
def check_stl(path: Path) -> None:
    """Refuse a file that is neither a complete binary STL nor an ASCII one (trimesh's own errors on
    such files are misleading, e.g. a missing optional module)."""
    raw = read_bytes(path, "mesh")
    if len(raw) >= 84:
        (n,) = struct.unpack("<I", raw[80:84])
        if len(raw) == 84 + 50 * n:
            if n == 0:
                raise MbuildError("not a readable STL: binary STL with no triangles", file=path)
            return
    head = raw[:1024].lstrip()
    if head[:5].lower() == b"solid":
        try:
            text = raw.decode("ascii")
        except UnicodeDecodeError:
            text = None
        if text is not None and "facet" in text and "endsolid" in text[-4096:]:
            return
        raise MbuildError("not a readable STL: ASCII STL that is not plain text, truncated or has no facets",
                          file=path)
    if len(raw) >= 84:
        (n,) = struct.unpack("<I", raw[80:84])
        raise MbuildError(f"not a readable STL: {len(raw)} bytes, but a binary STL of {n} triangles has "
                          f"{84 + 50 * n} (truncated or not an STL) and it is not ASCII STL", file=path)
    raise MbuildError(f"not a readable STL: {len(raw)} bytes is shorter than any STL", file=path)


# a bone smaller than this or larger than that (m) is a mesh in another unit than its manifest says
MESH_EXTENT_M = (1e-5, 5.0)


def check_mesh(path: Path, scale: float, key: str | None = None) -> None:
    if Path(path).suffix.lower() == ".stl":
        check_stl(path)
    size = float(max(meshes.load(path, scale).extents))
    if not MESH_EXTENT_M[0] <= size <= MESH_EXTENT_M[1]:
        raise MbuildError(f"the mesh is {size:.3g} m across at the manifest's scale ({scale:g} m per unit): "
                          f"expected a bone between {MESH_EXTENT_M[0]:g} and {MESH_EXTENT_M[1]:g} m; are its "
                          "`units` in the sources manifest right?", file=path, key=key)


# ---------------------------------------------------------------------------------------- landmarks
def landmark_bodies(cfg) -> list[tuple[str, str]]:
    """(key, body name) of every body of this model that the landmarks file names."""
    out = []

    def names(v, key):
        if isinstance(v, str):
            out.append((key, v))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                names(x, f"{key}[{i}]")

    if not isinstance(cfg, dict):
        return out
    for bone, spec in (cfg.get("bones") or {}).items():
        mouse = spec.get("mouse") if isinstance(spec, dict) else None
        for k in ("bodies", "hip", "other_hip", "distal"):
            if isinstance(mouse, dict) and k in mouse:
                names(mouse[k], f"bones.{bone}.mouse.{k}")
    for cbody, v in (cfg.get("targets") or {}).items():
        names(v, f"targets.{cbody}")
    for i, row in enumerate(cfg.get("pose_chain") or []):
        if isinstance(row, list) and row:
            names(row[0], f"pose_chain[{i}][0]")
    return out


def check_landmarks(model, recipe_file, landmarks_file: Path) -> None:
    cfg = read_yaml(landmarks_file, "landmarks file")
    if not isinstance(cfg, dict) or not isinstance(cfg.get("bones"), dict):
        raise MbuildError("expected a mapping with 'bones'", file=landmarks_file, key="bones")
    for key, body in landmark_bodies(cfg):
        if body not in model.bodies:
            raise MbuildError(
                f"body {body!r}, which the hindlimb registration needs, is not among the recipe's bodies "
                f"(recipe {recipe_file}; renamed or removed?)", file=landmarks_file, key=key)
