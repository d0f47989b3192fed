"""`mbuild validate`'s check of a built folder as a whole, before the simulator comparison:

1. the folder against its build stamp (every file it lists there with its size and sha256) and
   every meshes/*.stl against the source mesh the manifest pins for its body;
2. every model file loads (URDF with lxml, MJCF with MuJoCo, .osim with OpenSim, the sidecar YAML);
   one that cannot is an MbuildError naming the file and what the engine said;
3. physical sense of what the files say: masses > 0 and finite, inertias positive definite and
   obeying the triangle inequality (URDF, MJCF as MuJoCo compiled it, .osim), the sidecar's
   muscles those of the recipe with finite positive f_max, l_opt and l_slack.

Problems of kinds 1 and 3 are returned as FAIL lines (validation fails, exit code 1); a folder
without a readable stamp or a model file that cannot be loaded raises MbuildError (exit code 2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError, engine_message
from mbuild.core.stamp import STAMP, require as read_stamp  # noqa: F401 (read_stamp: the checks' name)
from mbuild.core.model import Model
from mbuild.core.links import link_frames
from mbuild.core.files import file_sha256
from mbuild.engines.opensim import quiet_opensim



def fail(what: str) -> str:
    return f"{'FAIL':<17}{what}"


# --- 1. the folder against its stamp ---------------------------------------------------------------

def stamp_failures(folder: Path, doc: dict) -> list[str]:
    """A FAIL line per file of the stamp that is missing or not as the build wrote it."""
    out = []
    for rel, (size, digest) in sorted(doc["files"].items()):
        p = folder / rel
        if not p.is_file():
            out.append(fail(f"{rel}: missing (the build wrote it)"))
            continue
        try:
            now = p.stat().st_size
            if now != size:
                out.append(fail(f"{rel}: changed since the build (size {size} -> {now} bytes)"))
            elif file_sha256(p) != digest:
                out.append(fail(f"{rel}: changed since the build (sha256 differs)"))
        except OSError as e:
            out.append(fail(f"{rel}: cannot be read ({e.strerror or e})"))
    return out


def mesh_failures(model: Model, manifest, folder: Path) -> list[str]:
    """Every body's meshes/<file> is its pinned source mesh (sha256); no other meshes/*.stl."""
    out, expected = [], {}
    for b in model.bones():
        if b.mesh is None:
            continue
        expected[b.mesh.filename] = (b.name, manifest.get(b.mesh.key).sha256, b.mesh.key)
    for name, (body, digest, key) in sorted(expected.items()):
        p = folder / "meshes" / name
        if not p.is_file():
            out.append(fail(f"meshes/{name}: missing (the mesh of body {body})"))
        elif file_sha256(p) != digest:
            out.append(fail(f"meshes/{name}: not the source mesh of body {body} ({key} in the sources manifest)"))
    mesh_dir = folder / "meshes"
    if mesh_dir.is_dir():
        for p in sorted(mesh_dir.iterdir()):
            if p.suffix.lower() == ".stl" and p.name not in expected:
                out.append(fail(f"meshes/{p.name}: the mesh of no body of the recipe"))
    return out


# --- 2. loading each model file ---------------------------------------------------------------------

def _need(path: Path, recipe: str) -> None:
    if not path.is_file():
        raise MbuildError(f"built file missing: run `mbuild build {recipe}` again", file=path)


def load_urdf(path: Path, recipe: str):
    from lxml import etree

    _need(path, recipe)
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)
    try:
        root = etree.parse(str(path), parser).getroot()
    except (etree.XMLSyntaxError, OSError) as e:
        raise MbuildError(f"cannot be loaded as URDF: {engine_message(e)}", file=path) from None
    if root.tag != "robot":
        raise MbuildError(f"cannot be loaded as URDF: the root element is <{root.tag}>, not <robot>", file=path)
    return root


def load_mjcf(path: Path, recipe: str):
    import mujoco

    _need(path, recipe)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as e:  # noqa: BLE001 - MuJoCo raises ValueError, but any failure is the file's
        raise MbuildError(f"MuJoCo cannot load it: {engine_message(e)}", file=path) from None


def load_osim(path: Path, recipe: str):
    from lxml import etree

    _need(path, recipe)
    opensim = quiet_opensim()
    try:
        m = opensim.Model(str(path))
        m.initSystem()
    except Exception as e:  # noqa: BLE001 - OpenSim raises RuntimeError with the SimTK message
        raise MbuildError(f"OpenSim cannot load it: {engine_message(e)}", file=path) from None
    try:
        return etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=True)).getroot()
    except (etree.XMLSyntaxError, OSError) as e:
        raise MbuildError(f"cannot be read as XML: {engine_message(e)}", file=path) from None


def load_sidecar(path: Path, recipe: str) -> dict:
    import yaml

    _need(path, recipe)
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise MbuildError(f"the muscle sidecar is not valid YAML: {engine_message(e)}", file=path) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("muscles"), dict):
        raise MbuildError("the muscle sidecar has no 'muscles' mapping", file=path, key="muscles")
    return doc


# --- 3. physical sense -------------------------------------------------------------------------------

def _inertial_problem(mass, I: np.ndarray | None = None, principal: np.ndarray | None = None) -> str | None:
    if not isinstance(mass, float) or not math.isfinite(mass) or mass <= 0:
        return f"mass {mass} (must be > 0 and finite)"
    if principal is None:
        if I is None or not np.all(np.isfinite(I)):
            return "inertia not finite"
        principal = np.linalg.eigvalsh(0.5 * (I + I.T))
    if not np.all(np.isfinite(principal)):
        return "inertia not finite"
    a, b, c = np.sort(principal)
    if a <= 0:
        return f"inertia not positive definite (principal moments {a:.3g}, {b:.3g}, {c:.3g})"
    if a + b < c * (1 - 1e-9):
        return f"inertia violates the triangle inequality (principal moments {a:.3g} + {b:.3g} < {c:.3g})"
    return None


def _floats(text, n: int):
    try:
        vals = [float(x) for x in str(text).split()]
    except ValueError:
        return None
    return vals if len(vals) == n else None


def urdf_failures(root, model: Model, name: str) -> list[str]:
    out, links = [], {}
    for link in root.findall("link"):
        links[link.get("name")] = link
        if link.get("name") == "world" and link.find("inertial") is None:
            continue
        where = f"{name}: link {link.get('name')}"
        inertial = link.find("inertial")
        if inertial is None:
            out.append(fail(f"{where}: no <inertial>"))
            continue
        m, i = inertial.find("mass"), inertial.find("inertia")
        mass = _floats(m.get("value") if m is not None else None, 1)
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        vals = [_floats(i.get(k), 1) if i is not None else None for k in keys]
        if mass is None or any(v is None for v in vals):
            out.append(fail(f"{where}: <mass value> or <inertia {'/'.join(keys)}> missing or not a number"))
            continue
        xx, xy, xz, yy, yz, zz = (v[0] for v in vals)
        problem = _inertial_problem(mass[0], np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
        if problem:
            out.append(fail(f"{where}: {problem}"))
    carriers = sorted({link for link, _, _ in link_frames(model).values()})
    for link in carriers:
        if link not in links:
            out.append(fail(f"{name}: no link {link} (a body of the recipe)"))
    return out


def mjcf_failures(m, model: Model, name: str) -> list[str]:
    import mujoco

    out = []
    for b in model.bones():
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b.name)
        if bid < 0:
            out.append(fail(f"{name}: no body {b.name} (a body of the recipe)"))
            continue
        problem = _inertial_problem(float(m.body_mass[bid]), principal=np.asarray(m.body_inertia[bid], float))
        if problem:
            out.append(fail(f"{name}: body {b.name}: {problem} (as MuJoCo compiled it)"))
    return out


def osim_failures(root, model: Model, name: str) -> list[str]:
    out, seen = [], set()
    for body in root.iter("Body"):
        bname = body.get("name")
        seen.add(bname)
        mass = _floats(body.findtext("mass"), 1)
        I = _floats(body.findtext("inertia"), 6)
        if mass is None or I is None:
            out.append(fail(f"{name}: Body {bname}: <mass> or <inertia> (6 numbers) missing or not numbers"))
            continue
        xx, yy, zz, xy, xz, yz = I
        problem = _inertial_problem(mass[0], np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
        if problem:
            out.append(fail(f"{name}: Body {bname}: {problem}"))
    for b in model.bones():
        if b.name not in seen:
            out.append(fail(f"{name}: no Body {b.name} (a body of the recipe)"))
    return out


def sidecar_failures(doc: dict, model: Model, name: str) -> list[str]:
    out = []
    muscles = doc["muscles"]
    have, want = set(map(str, muscles)), set(model.muscles)
    for m in sorted(want - have):
        out.append(fail(f"{name}: muscle {m} of the recipe is missing"))
    for m in sorted(have - want):
        out.append(fail(f"{name}: muscle {m} is not in the recipe"))
    for key, m in muscles.items():
        if not isinstance(m, dict):
            out.append(fail(f"{name}: muscles.{key}: not a mapping"))
            continue
        for p in ("f_max", "l_opt", "l_slack"):
            v = m.get(p)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                out.append(fail(f"{name}: muscles.{key}.{p}: {v!r} (must be finite and > 0)"))
    return out


def check(model: Model, manifest, folder: Path, files: dict[str, Path], recipe: str, doc: dict, log) -> list[str]:
    """Run checks 1-3 on `folder` (the stamp `doc` already read); log and return the FAIL lines."""
    failures = stamp_failures(folder, doc) + mesh_failures(model, manifest, folder)
    for line in failures:
        log(line)

    def more(lines):
        for line in lines:
            log(line)
        failures.extend(lines)

    sidecar = folder / f"{model.name}.muscles.yaml"
    urdf_root = load_urdf(files["urdf"], recipe)
    more(urdf_failures(urdf_root, model, files["urdf"].name))
    more(sidecar_failures(load_sidecar(sidecar, recipe), model, sidecar.name))
    more(mjcf_failures(load_mjcf(files["mjcf"], recipe), model, files["mjcf"].name))
    more(osim_failures(load_osim(files["osim"], recipe), model, files["osim"].name))
    return failures
