"""Bad input: one clear message naming file and key, exit code 2, no traceback, nothing half-written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import tiny_recipe


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mbuild.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def edit(recipe: Path, fn) -> Path:
    doc = yaml.safe_load(recipe.read_text())
    fn(doc)
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    return recipe


def assert_clean_failure(res, *needles, out: Path | None = None):
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    for n in needles:
        assert n in res.stderr, res.stderr
    if out is not None:
        assert not out.exists() or not any(out.iterdir())
        assert not list(out.parent.glob(f".{out.name}.staging-*"))


CASES = {
    "unknown parent": (lambda d: d["bodies"][2].update(parent="Femur"), ["unknown parent 'Femur'", "bodies[2].parent"]),
    "duplicate body": (lambda d: d["bodies"][3].update(name="Lower"), ["duplicate body name 'Lower'", "bodies[3].name"]),
    "undeclared group": (lambda d: d.update(groups=["pelvis", "hindlimb"]) or d["bodies"][3].update(group="wing"),
                         ["group 'wing' of body 'Tip' is not among the recipe's groups", "bodies[3].group"]),
    "duplicate dof": (lambda d: d["bodies"][2]["joint"]["dofs"][0].update(name="Hip_flexion"),
                      ["duplicate DoF name 'Hip_flexion'"]),
    "min > max": (lambda d: d["bodies"][2]["joint"]["dofs"][0].update(range=[10, -10]),
                  ["range min 10 > max -10", "bodies[2].joint (body Lower).dofs[0].range"]),
    "cycle": (lambda d: (d["bodies"][1].update(parent="Lower")), ["parent cycle", "Upper"]),
    "schema: missing key": (lambda d: d["bodies"][1]["joint"].pop("centre"), ["'centre' is a required property", "body Upper"]),
    "schema: wrong type": (lambda d: d["bodies"][1]["joint"].update(centre=[0, 0]), ["bodies[1].joint.centre", "too short"]),
    "schema: unknown method": (lambda d: d["inertia"].update(method="voxels"), ["inertia.method", "voxels"]),
    "mesh not in manifest": (lambda d: d["bodies"][0].update(mesh="meshes/Nope.stl"),
                             ["'meshes/Nope.stl' is not listed in the sources manifest", "bodies[0].mesh"]),
    "unknown root": (lambda d: d["root"].update(body="Torso"), ["root body 'Torso'", "root.body"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_recipe_errors(tmp_path, case):
    fn, needles = CASES[case]
    recipe = edit(tiny_recipe(tmp_path), fn)
    out = tmp_path / "out"
    res = run("build", recipe, "--data", tmp_path / "data", "--out", out)
    assert_clean_failure(res, str(recipe.name), *needles, out=out)


def test_malformed_yaml(tmp_path):
    recipe = tiny_recipe(tmp_path)
    recipe.write_text(recipe.read_text() + "\n  bad: [unclosed\n")
    res = run("build", recipe, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "arm.yaml", "not valid YAML")


def test_missing_mesh_file(tmp_path):
    recipe = tiny_recipe(tmp_path)
    (tmp_path / "data" / "meshes" / "Lower.stl").unlink()
    res = run("build", recipe, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "Lower.stl", "source file missing", out=tmp_path / "out")


def test_corrupt_mesh_file(tmp_path):
    recipe = tiny_recipe(tmp_path)
    with open(tmp_path / "data" / "meshes" / "Lower.stl", "r+b") as f:
        f.seek(100)
        f.write(b"\x00\x01\x02")
    res = run("build", recipe, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "Lower.stl", "altered or corrupt", out=tmp_path / "out")


def test_non_mesh_file(tmp_path):
    from mbuild.inputs.sources import sha256

    recipe = tiny_recipe(tmp_path)
    bad = tmp_path / "data" / "meshes" / "Lower.stl"
    bad.write_text("this is not a mesh\n")
    manifest = tmp_path / "sources" / "manifest.yaml"
    doc = yaml.safe_load(manifest.read_text())
    doc["files"]["meshes/Lower.stl"]["sha256"] = sha256(bad)
    manifest.write_text(yaml.safe_dump(doc))
    res = run("build", recipe, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "Lower.stl", out=tmp_path / "out")
    assert "mesh" in res.stderr


def test_unknown_units(tmp_path):
    recipe = tiny_recipe(tmp_path)
    manifest = tmp_path / "sources" / "manifest.yaml"
    doc = yaml.safe_load(manifest.read_text())
    doc["files"]["meshes/Lower.stl"]["units"] = "furlong"
    manifest.write_text(yaml.safe_dump(doc))
    res = run("build", recipe, "--data", tmp_path / "data", "--out", tmp_path / "out")
    assert_clean_failure(res, "manifest.yaml", "files.meshes/Lower.stl.units", "unknown length unit 'furlong'")


def test_missing_data_root(tmp_path):
    recipe = tiny_recipe(tmp_path)
    res = run("build", recipe, "--data", tmp_path / "nowhere", "--out", tmp_path / "out")
    assert_clean_failure(res, "nowhere", "data root not found", out=tmp_path / "out")


def test_failed_rebuild_keeps_previous_outputs(tmp_path):
    recipe = tiny_recipe(tmp_path)
    out = tmp_path / "out"
    assert run("build", recipe, "--data", tmp_path / "data", "--out", out, "--poses", "3").returncode == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    edit(recipe, lambda d: d["bodies"][2]["joint"]["dofs"][0].update(range=[10, -10]))
    res = run("build", recipe, "--data", tmp_path / "data", "--out", out)
    assert res.returncode == 2
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert before == after


def test_help_tells_a_newcomer_what_to_do():
    res = run("--help")
    assert res.returncode == 0
    assert "mbuild build recipes/mouse.yaml" in res.stdout
    for cmd in ("build", "import", "inertia", "validate", "sources", "schema"):
        assert cmd in res.stdout
