"""`mbuild validate` checks a built folder whole: against its stamp, its meshes against the sources,
every model file loads, and what the files say is physical. A hand-edited folder is a FAIL (exit 1,
a line per file); no stamp or an unloadable model file is an error naming the file (exit 2)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import tiny_recipe


def run(*args):
    return subprocess.run([sys.executable, "-m", "mbuild.cli", *map(str, args)], capture_output=True, text=True)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("arm")
    recipe = tiny_recipe(base)
    out = base / "out"
    res = run("build", recipe, "--data", base / "data", "--out", out, "--poses", "3")
    assert res.returncode == 0, res.stdout + res.stderr
    return recipe, base / "data", out


@pytest.fixture
def folder(built, tmp_path):
    """A fresh copy of the built arm folder, and a function validating it."""
    recipe, data, out = built
    copy = tmp_path / "out"
    shutil.copytree(out, copy)

    def validate():
        return run("validate", recipe, "--data", data, "--out", copy, "--poses", "3")

    return copy, validate


def assert_result(res, code, *needles):
    text = res.stdout + res.stderr
    assert res.returncode == code, text
    assert "Traceback" not in text
    for n in needles:
        assert n in text, text


def test_untouched_folder_passes(folder):
    out, validate = folder
    res = validate()
    assert_result(res, 0, "is the build's", "mujoco agrees")
    assert "FAIL" not in res.stdout


def test_swapped_mesh(folder):
    out, validate = folder
    shutil.copyfile(out / "meshes" / "Upper.stl", out / "meshes" / "Lower.stl")
    res = validate()
    assert_result(res, 1, "meshes/Lower.stl: changed since the build",
                  "meshes/Lower.stl: not the source mesh of body Lower")
    assert "agrees with mbuild" not in res.stdout  # the simulator comparison is skipped


def test_negative_urdf_mass(folder):
    out, validate = folder
    urdf = out / "arm.urdf"
    text = urdf.read_text()
    i = text.index('<mass value="') + len('<mass value="')
    urdf.write_text(text[:i] + "-1" + text[text.index('"', i):])
    res = validate()
    assert_result(res, 1, "arm.urdf: changed since the build", "arm.urdf: link Base: mass -1.0 (must be > 0")


def test_bad_urdf_inertia(folder):
    out, validate = folder
    urdf = out / "arm.urdf"
    text = urdf.read_text()
    i = text.index(' izz="') + len(' izz="')
    urdf.write_text(text[:i] + "1.0" + text[text.index('"', i):])  # Base: 3e-8 + 8e-8 < 1
    res = validate()
    assert_result(res, 1, "arm.urdf: link Base: inertia violates the triangle inequality")


def test_deleted_output_file(folder):
    out, validate = folder
    (out / "report" / "validation.md").unlink()
    (out / "stages" / "inertia.json").unlink()
    res = validate()
    assert_result(res, 1, "report/validation.md: missing", "stages/inertia.json: missing")


def test_deleted_sidecar(folder):
    out, validate = folder
    (out / "arm.muscles.yaml").unlink()
    res = validate()
    assert_result(res, 2, "arm.muscles.yaml: missing", "arm.muscles.yaml: built file missing")
    assert "error: " in res.stderr


def test_truncated_osim(folder):
    out, validate = folder
    osim = out / "arm.osim"
    osim.write_bytes(osim.read_bytes()[:5000])
    res = validate()
    assert_result(res, 2, "arm.osim: OpenSim cannot load it")
    err = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and len(err[0]) < 800, res.stderr


def test_garbage_mjcf(folder):
    out, validate = folder
    (out / "arm.xml").write_text("garbage <<\n")
    res = validate()
    assert_result(res, 2, "arm.xml: MuJoCo cannot load it", "XML parse error")


def test_garbage_urdf(folder):
    out, validate = folder
    (out / "arm.urdf").write_text("<robot><link")
    res = validate()
    assert_result(res, 2, "arm.urdf: cannot be loaded as URDF")


@pytest.mark.parametrize("stamp", [None, "{not json", "[]"])
def test_missing_or_bad_stamp(folder, stamp):
    out, validate = folder
    path = out / ".mbuild-stamp"
    if stamp is None:
        path.unlink()
    else:
        path.write_text(stamp)
    res = validate()
    assert_result(res, 2, ".mbuild-stamp", "rebuild it: mbuild build")
