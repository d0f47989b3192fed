"""Fixtures: the real data root (found as the CLI finds it) and tiny synthetic models made here."""

from __future__ import annotations

import os

from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from mbuild.inputs.sources import DATA_ENV, DEFAULT_DATA_ROOT, sha256

# MuJoCo picks its OpenGL platform once, when first imported: offscreen rendering in any test of a
# worker needs EGL chosen before the first test imports mujoco
os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def offscreen_gl() -> None:
    """MuJoCo can render offscreen here (Mesa's EGL, `make render-deps`, root); else the test skips,
    saying so, and under CI=true fails."""
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        mujoco.Renderer(m, 8, 8).close()
    except Exception as e:
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but MuJoCo cannot render offscreen ({type(e).__name__}: {e}); make render-deps")
        pytest.skip(f"MuJoCo cannot render offscreen here ({type(e).__name__}); `make render-deps` (root) installs EGL")


@pytest.fixture(scope="session")
def data_root() -> Path:
    root = Path(os.environ.get(DATA_ENV) or DEFAULT_DATA_ROOT)
    if not (root / "farms-mouse").is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"CI=true but the data root {root} is missing")
        pytest.skip(f"real data not found at {root}")
    return root


def on_one_line(parent: dict[str, str], a: str, b: str) -> bool:
    """Whether bones a and b (child -> parent map) are one bone or an ancestor and its descendant."""
    def line(x):
        out = {x}
        while x in parent:
            x = parent[x]
            out.add(x)
        return out

    return a in line(b) or b in line(a)


def tiny_recipe(tmp: Path, **overrides) -> Path:
    """A three-bone arm on synthetic box meshes: base -> upper (3 DoFs, one joint frame rotated) ->
    lower (1 DoF) -> tip (fixed). Writes meshes, a manifest and the recipe; returns the recipe path."""
    data = tmp / "data"
    (data / "meshes").mkdir(parents=True, exist_ok=True)
    sizes = {"Base": (0.02, 0.01, 0.01), "Upper": (0.004, 0.03, 0.005), "Lower": (0.003, 0.025, 0.004),
             "Tip": (0.002, 0.005, 0.002)}
    files = {}
    for i, (name, ext) in enumerate(sizes.items()):
        box = trimesh.creation.box(extents=ext)
        box.apply_translation([0.001 * i, -ext[1] / 2, 0.0])
        key = f"meshes/{name}.stl"
        box.export(data / key)
        files[key] = {"sha256": sha256(data / key), "units": "m"}
    (tmp / "sources").mkdir(exist_ok=True)
    (tmp / "sources" / "manifest.yaml").write_text(yaml.safe_dump({"files": files}))
    doc = {
        "schema": "mbuild-recipe/1",
        "name": "arm",
        "sources": "sources/manifest.yaml",
        "root": {"body": "Base", "floating": True},
        "inertia": {"method": "convex_hull", "density": 1000.0},
        "bodies": [
            {"name": "Base", "group": "pelvis", "mesh": "meshes/Base.stl"},
            {"name": "Upper", "group": "hindlimb", "mesh": "meshes/Upper.stl", "parent": "Base",
             "joint": {"name": "Hip", "centre": [0.01, -0.002, 0.003], "orientation": [10.0, -20.0, 30.0],
                       "dofs": [{"name": "Hip_rotation", "axis": [0, 0, 1], "range": [-30, 10]},
                                {"name": "Hip_adduction", "axis": [0, 1, 0], "range": [-40, 20]},
                                {"name": "Hip_flexion", "axis": [1, 0, 0], "range": [-30, 50]}]}},
            {"name": "Lower", "group": "hindlimb", "mesh": "meshes/Lower.stl", "parent": "Upper",
             "joint": {"name": "Knee_flexion", "centre": [0.0, -0.03, 0.0],
                       "dofs": [{"name": "Knee_flexion", "axis": [0.6, 0.0, 0.8], "range": [-145, -40]}]}},
            {"name": "Tip", "group": "hindlimb", "mesh": "meshes/Tip.stl", "parent": "Lower",
             "joint": {"name": "Tip_fixed", "centre": [0.0, -0.025, 0.001], "dofs": []}},
        ],
    }
    for k, v in overrides.items():
        doc[k] = v
    path = tmp / "arm.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def arm(tmp_path) -> Path:
    return tiny_recipe(tmp_path)


@pytest.fixture
def arm_data(tmp_path) -> str:
    return str(tmp_path / "data")


def random_rotation(seed: int) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=seed).as_matrix()


def _build_once(recipe: str, base: Path, data_root: Path) -> Path:
    """Build `recipe` into `base/<name>` once per test session, shared by the xdist workers (a file
    lock serialises them; the first one builds, the others find the stamp)."""
    import fcntl
    import subprocess
    import sys

    name = Path(recipe).stem
    out = base / name
    with open(base / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = base / f"{name}.stdout"
        if not done.is_file():
            res = subprocess.run([sys.executable, "-m", "mbuild.cli", "build", recipe, "--data", str(data_root),
                                  "--out", str(out)], capture_output=True, text=True, cwd=REPO)
            (base / f"{name}.log").write_text(res.stdout + res.stderr)
            assert res.returncode == 0, res.stdout + res.stderr
            done.write_text(res.stdout)
    return out


@pytest.fixture(scope="session")
def built_mouse(tmp_path_factory, data_root) -> Path:
    """build/mouse of recipes/mouse.yaml, built once for the whole session, into a temporary folder."""
    return _build_once("recipes/mouse.yaml", _shared(tmp_path_factory), data_root)


@pytest.fixture(scope="session")
def built_mouse_pybullet(tmp_path_factory, data_root) -> Path:
    return _build_once("recipes/mouse-pybullet.yaml", _shared(tmp_path_factory), data_root)


@pytest.fixture(scope="session")
def built_mouse_wrapping(tmp_path_factory, data_root) -> Path:
    return _build_once("recipes/mouse-wrapping.yaml", _shared(tmp_path_factory), data_root)


def _shared(tmp_path_factory) -> Path:
    # under xdist every worker has its own base temp inside one shared parent
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def _convert_once(src: Path, base: Path) -> tuple[Path, dict]:
    """`mbuild convert --no-validate` of `src` (every output) into `base/converted-<stem>` once per test
    session, shared by the xdist workers as `_build_once` shares builds. Returns the folder and
    {"cpu_s": the conversion's CPU seconds, "digest": golden.digest of the folder as written} (taken
    at once: the golden check must not see what a test may add to the folder)."""
    import contextlib
    import fcntl
    import io
    import json
    import time

    from golden import digest
    from mbuild.cli import main

    out = base / f"converted-{src.stem}"
    with open(base / f"converted-{src.stem}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        done = base / f"converted-{src.stem}.json"
        if not done.is_file():
            said = io.StringIO()
            t0 = time.process_time()
            with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said), \
                    pytest.raises(SystemExit) as e:
                main(["convert", str(src), "--out", str(out), "--no-validate"])
            seconds = time.process_time() - t0
            assert e.value.code == 0, said.getvalue()
            done.write_text(json.dumps({"cpu_s": seconds, "digest": digest(out)}))
    return out, json.loads(done.read_text())


def opensim_models(root: Path) -> list[Path]:
    """Every model in the data root's opensim-models/ (one folder each), sorted."""
    return sorted((root / "opensim-models").glob("*/*.osim"))


# the tests that use the session's conversions, in one xdist group (`--dist loadgroup`): one worker
# converts each model once, and no worker waits on the other's lock
CONVERSIONS = pytest.mark.xdist_group("opensim-conversions")


def pytest_collection_modifyitems(config, items):
    """Under `--dist loadgroup` a test without a group is a unit of its own: the tests of a module
    that share a module- or class-scoped fixture are grouped by module, so one worker sets it up
    once (a wheel and venv, a report page), not each."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None or item.get_closest_marker("xdist_group") is not None:
            continue
        if any(defs[-1].scope in ("module", "class") for defs in info.name2fixturedefs.values()):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


@pytest.fixture(scope="session")
def conversion(tmp_path_factory, data_root):
    """`conversion(src)`: (folder, {"cpu_s", "digest"}) of `mbuild convert --no-validate` of `src` (a
    model under the data root), once for the whole session, shared by every test that asks for the
    same model (test_convert's checks, the golden digest, the default state, the validation)."""
    base = _shared(tmp_path_factory)
    return lambda src: _convert_once(Path(src), base)


@pytest.fixture(scope="session")
def converted(conversion):
    """`converted(src)`: the MJCF of `src`'s session conversion (`conversion`)."""
    def mjcf(src):
        folder, _ = conversion(src)
        return folder / f"{Path(src).stem}.xml"

    return mjcf
