"""Hostile input: every bad recipe, manifest, mesh or option is one clean MbuildError (exit code 2)
naming the file and the key, found before any expensive stage, with nothing written; and a seeded
fuzz of `mbuild check` that never raises anything else."""

from __future__ import annotations

import math
import os
import random
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from conftest import REPO, tiny_recipe
from mbuild.inputs.recipe import check_only as check
from mbuild.core.errors import MbuildError
from mbuild.inputs.sources import sha256


def run_cli(capsys, *args):
    """`mbuild ARGS` in-process (fast); an unexpected exception propagates and fails the test."""
    from mbuild.cli import main

    with pytest.raises(SystemExit) as e:
        main([str(a) for a in args])
    cap = capsys.readouterr()
    return e.value.code, cap.out, cap.err


def edit(recipe: Path, fn) -> Path:
    doc = yaml.safe_load(recipe.read_text())
    fn(doc)
    recipe.write_text(yaml.safe_dump(doc, sort_keys=False))
    return recipe


def append(recipe: Path, text: str) -> Path:
    recipe.write_text(recipe.read_text() + text)
    return recipe


def repin(tmp: Path, key: str) -> None:
    """Re-pin one data file in the tiny manifest after changing it."""
    manifest = tmp / "sources" / "manifest.yaml"
    doc = yaml.safe_load(manifest.read_text())
    doc["files"].setdefault(key, {"units": "m"})["sha256"] = sha256(tmp / "data" / key)
    manifest.write_text(yaml.safe_dump(doc))


def edit_manifest(tmp: Path, fn) -> None:
    manifest = tmp / "sources" / "manifest.yaml"
    doc = yaml.safe_load(manifest.read_text())
    fn(doc)
    manifest.write_text(yaml.safe_dump(doc))


def dof(d, b=1, k=0):
    return d["bodies"][b]["joint"]["dofs"][k]


NESTED = "description: " + "[" * 10000 + "]" * 10000 + "\n"
LAUGHS = "description:\n  x0: &x0 [lol]\n" + "".join(
    f"  x{i}: &x{i} [{', '.join([f'*x{i - 1}'] * 9)}]\n" for i in range(1, 10))
MANY_ALIASES = "description:\n  a: &a lol\n  b: [" + ", ".join(["*a"] * 150) + "]\n"


def _dup_mesh_name(tmp: Path, recipe: Path) -> None:
    (tmp / "data" / "other").mkdir()
    shutil.copyfile(tmp / "data" / "meshes" / "Lower.stl", tmp / "data" / "other" / "Lower.stl")
    repin(tmp, "other/Lower.stl")
    edit(recipe, lambda d: d["bodies"][3].update(mesh="other/Lower.stl"))


def _garbage_stl(tmp: Path, recipe: Path) -> None:
    (tmp / "data" / "meshes" / "Lower.stl").write_bytes(b"\x13\x37garbage" * 5)
    repin(tmp, "meshes/Lower.stl")


def _truncated_stl(tmp: Path, recipe: Path) -> None:
    p = tmp / "data" / "meshes" / "Lower.stl"
    p.write_bytes(p.read_bytes()[:-30])
    repin(tmp, "meshes/Lower.stl")


def _ascii_garbage_stl(tmp: Path, recipe: Path) -> None:
    (tmp / "data" / "meshes" / "Lower.stl").write_bytes(b"solid x\n facet normal 0 0 \xff\xfe\n")
    repin(tmp, "meshes/Lower.stl")


def _symlink_out(tmp: Path, recipe: Path) -> None:
    outside = tmp / "outside.stl"
    shutil.copyfile(tmp / "data" / "meshes" / "Tip.stl", outside)
    (tmp / "data" / "meshes" / "Evil.stl").symlink_to(outside)
    repin(tmp, "meshes/Evil.stl")
    edit(recipe, lambda d: d["bodies"][3].update(mesh="meshes/Evil.stl"))


def _mesh_is_dir(tmp: Path, recipe: Path) -> None:
    p = tmp / "data" / "meshes" / "Lower.stl"
    p.unlink()
    p.mkdir()


def _extends(target):
    def setup(tmp: Path, recipe: Path) -> None:
        t = target(tmp) if callable(target) else target
        recipe.write_text(yaml.safe_dump({"extends": t, "name": "variant"}))
    return setup


def _base_not_recipe(tmp: Path) -> str:
    (tmp / "base.yaml").write_text("a: 1\n")
    return "base.yaml"


def _passwd(tmp: Path) -> str:
    (tmp / "passwd").write_text("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n")
    return str(tmp / "passwd")


# name -> (setup(tmp, recipe), [needles in stderr]); `arm.yaml` (the recipe) is always a needle
# unless the case names another file first in its needles with a leading "!"
CASES = {
    # reading
    "not utf-8": (lambda t, r: r.write_bytes(r.read_bytes() + b"description: caf\xe9\n"), ["not UTF-8", "line"]),
    "recipe empty": (lambda t, r: r.write_text(""), ["the file is empty"]),
    "recipe only a comment": (lambda t, r: r.write_text("# nothing\n"), ["the file is empty"]),
    "recipe a list": (lambda t, r: r.write_text("- a\n- b\n"), ["not a recipe", "got a list"]),
    "recipe a scalar": (lambda t, r: r.write_text("42\n"), ["not a recipe", "got a int"]),
    # YAML
    "duplicate top-level key": (lambda t, r: append(r, "name: other\n"),
                                ["duplicate key 'name' at line", "column 1", "first at line"]),
    "duplicate nested key": (lambda t, r: r.write_text(r.read_text().replace(
        "  density: 1000.0\n", "  density: 1000.0\n  density: 5.0\n")), ["duplicate key 'density'", "line", "column 3"]),
    "python tag": (lambda t, r: append(r, "description: !!python/object/apply:os.system ['echo pwned']\n"),
                   ["not valid YAML", "python/object/apply"]),
    "10000 nested brackets": (lambda t, r: append(r, NESTED), ["not valid YAML", "nested deeper than"]),
    "billion laughs": (lambda t, r: append(r, LAUGHS), ["alias expansion"]),
    "too many aliases": (lambda t, r: append(r, MANY_ALIASES), ["more than 100 aliases"]),
    "recursive alias": (lambda t, r: append(r, "description: &a [*a]\n"), ["alias expansion"]),
    "unhashable key": (lambda t, r: append(r, "? [a, b]\n: c\n"), ["not valid YAML"]),
    "huge string value": (lambda t, r: edit(r, lambda d: d.update(root="x" * 100000)), ["root", "is not of type 'object'"]),
    # numbers
    "density nan": (lambda t, r: edit(r, lambda d: d["inertia"].update(density=math.nan)),
                    ["nan is not a finite number", "inertia.density"]),
    "density inf": (lambda t, r: edit(r, lambda d: d["inertia"].update(density=math.inf)), ["inf", "inertia.density"]),
    "density absurd": (lambda t, r: edit(r, lambda d: d["inertia"].update(density=1e9)),
                       ["out of range", "inertia.density"]),
    "density 1e308": (lambda t, r: edit(r, lambda d: d["inertia"].update(density=1e308)),
                      ["absurdly large", "inertia.density"]),
    "density huge int": (lambda t, r: r.write_text(r.read_text().replace("density: 1000.0", "density: 1" + "0" * 400)),
                         ["absurdly large", "inertia.density"]),
    "target_mass nan": (lambda t, r: edit(r, lambda d: d["inertia"].update(target_mass=math.nan)),
                        ["not a finite number", "inertia.target_mass"]),
    "stiffness nan": (lambda t, r: edit(r, lambda d: d.update(limits={"stiffness": math.nan})), ["limits.stiffness"]),
    "damping inf": (lambda t, r: edit(r, lambda d: d.update(limits={"damping": math.inf})), ["limits.damping"]),
    "transition absurd": (lambda t, r: edit(r, lambda d: d.update(limits={"transition": 1e6})),
                          ["out of range", "limits.transition"]),
    "thigh_length nan": (lambda t, r: edit(r, lambda d: d.update(hindlimb={
        "reference": "ref.osim", "thigh_length": {"reference": math.nan, "model": 0.02}})),
        ["not a finite number", "hindlimb.thigh_length.reference"]),
    "range beyond 360": (lambda t, r: edit(r, lambda d: dof(d).update(range=[-1000, 10])),
                         ["+-360", "bodies[1].joint (body Upper).dofs[0].range"]),
    "range nan": (lambda t, r: edit(r, lambda d: dof(d).update(range=[math.nan, 10])),
                  ["not a finite number", "bodies[1].joint.dofs[0].range[0] (body Upper)"]),
    "axis nan": (lambda t, r: edit(r, lambda d: dof(d).update(axis=[math.nan, 0, 1])), ["not a finite", "axis[0]"]),
    "axis 1e308": (lambda t, r: edit(r, lambda d: dof(d).update(axis=[1e308, 1e308, 0])), ["absurdly large", "axis[0]"]),
    "axis zero": (lambda t, r: edit(r, lambda d: dof(d).update(axis=[0, 0, 0])), ["non-zero", "dofs[0].axis"]),
    "axis tiny": (lambda t, r: edit(r, lambda d: dof(d).update(axis=[1e-300, 0, 0])), ["non-zero", "dofs[0].axis"]),
    "centre inf": (lambda t, r: edit(r, lambda d: d["bodies"][2]["joint"].update(centre=[0, math.inf, 0])),
                   ["not a finite", "centre[1]"]),
    "centre absurd": (lambda t, r: edit(r, lambda d: d["bodies"][2]["joint"].update(centre=[0, 1e6, 0])),
                      ["out of range", "centre[1]"]),
    "orientation nan": (lambda t, r: edit(r, lambda d: d["bodies"][1]["joint"].update(orientation=[math.nan, 0, 0])),
                        ["not a finite", "orientation[0]"]),
    "pose nan": (lambda t, r: edit(r, lambda d: d.update(poses={"rest": {"Hip_flexion": math.nan}})),
                 ["not a finite", "poses.rest.Hip_flexion"]),
    "pose absurd": (lambda t, r: edit(r, lambda d: d.update(poses={"rest": {"Hip_flexion": 1e5}})),
                    ["out of range", "poses.rest.Hip_flexion"]),
    "timestep nan": (lambda t, r: edit(r, lambda d: d.update(simulation={"mujoco": {"timestep": math.nan}})),
                     ["not a finite", "simulation.mujoco.timestep"]),
    "timestep absurd": (lambda t, r: edit(r, lambda d: d.update(simulation={"mujoco": {"timestep": 100.0}})),
                        ["out of range", "simulation.mujoco.timestep"]),
    "solref negative": (lambda t, r: edit(r, lambda d: d.update(simulation={"mujoco": {"limit_solref": [-0.01, 1]}})),
                        ["positive", "simulation.mujoco.limit_solref[0]"]),
    "activation nan": (lambda t, r: edit(r, lambda d: d.update(simulation={"activation": math.nan})),
                       ["not a finite", "simulation.activation"]),
    "contact stiffness inf": (lambda t, r: edit(r, lambda d: d.update(
        simulation={"opensim": {"contact": {"stiffness": math.inf}}})), ["simulation.opensim.contact.stiffness"]),
    # extends
    "extends a list": (_extends(["a.yaml", "b.yaml"]), ["extends", "expected the path of a recipe file"]),
    "extends a directory": (_extends("data"), ["extends", "is a directory"]),
    "extends missing": (_extends("nowhere.yaml"), ["extends", "not found", "nowhere.yaml"]),
    "extends passwd-like": (_extends(_passwd), ["passwd", "not a recipe", "extended by"]),
    "extends non-recipe": (_extends(_base_not_recipe), ["extends", "base.yaml", "is not a recipe"]),
    # paths and the data root
    "mesh ../": (lambda t, r: edit(r, lambda d: d["bodies"][0].update(mesh="../arm.yaml")),
                 ["leaves the data root", "bodies[0].mesh (body Base)"]),
    "mesh absolute": (lambda t, r: edit(r, lambda d: d["bodies"][0].update(mesh="/etc/passwd")),
                      ["absolute path", "bodies[0].mesh (body Base)"]),
    "manifest ../": (lambda t, r: edit_manifest(t, lambda m: m["files"].update({"../arm.yaml": {"sha256": "0" * 64}})),
                     ["!manifest.yaml", "leaves the data root", "files.../arm.yaml"]),
    "manifest absolute": (lambda t, r: edit_manifest(t, lambda m: m["files"].update({"/etc/passwd": {"sha256": "0"}})),
                          ["!manifest.yaml", "absolute path", "files./etc/passwd"]),
    "manifest duplicate key": (lambda t, r: (t / "sources" / "manifest.yaml").write_text(
        (t / "sources" / "manifest.yaml").read_text() + "files: {}\n"), ["!manifest.yaml", "duplicate key 'files'"]),
    "manifest not utf-8": (lambda t, r: (t / "sources" / "manifest.yaml").write_bytes(b"files: {\xff: 1}\n"),
                           ["!manifest.yaml", "not UTF-8"]),
    "mesh in another unit": (lambda t, r: edit_manifest(t, lambda m: m["files"]["meshes/Tip.stl"].update(units="mm")),
                             ["!Tip.stl", "units", "between 1e-05 and 5 m"]),
    "manifest a directory": (lambda t, r: edit(r, lambda d: d.update(sources="data")), ["is a directory"]),
    "manifest missing": (lambda t, r: edit(r, lambda d: d.update(sources="nowhere.yaml")),
                         ["sources manifest not found", "sources"]),
    "symlink out of the data root": (_symlink_out, ["!manifest.yaml", "resolves outside the data root"]),
    "same mesh file name": (_dup_mesh_name, ["mesh file name 'Lower.stl'", "body 'Tip'", "body 'Lower'",
                                             "bodies[3].mesh (body Tip)"]),
    # meshes
    "mesh is a directory": (_mesh_is_dir, ["!Lower.stl", "directory"]),
    "garbage stl": (_garbage_stl, ["!Lower.stl", "not a readable STL"]),
    "truncated stl": (_truncated_stl, ["!Lower.stl", "not a readable STL", "truncated"]),
    "ascii garbage stl": (_ascii_garbage_stl, ["!Lower.stl", "not a readable STL"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(tmp_path, capsys, case):
    setup, needles = CASES[case]
    recipe = tiny_recipe(tmp_path)
    setup(tmp_path, recipe)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    code, stdout, stderr = run_cli(capsys, "build", recipe, "--data", tmp_path / "data", "--out", out)
    assert code == 2, stdout + stderr
    assert time.perf_counter() - t0 < 10
    assert stderr.startswith("error: "), stderr
    assert "Traceback" not in stderr
    assert len(stderr) < 3000, "error messages are bounded"
    files = [n[1:] for n in needles if n.startswith("!")] or ["arm.yaml"]
    for n in files + [n for n in needles if not n.startswith("!")]:
        assert n in stderr, stderr
    assert not out.exists()
    assert not list(tmp_path.glob(".out.staging-*"))
    # `mbuild check` finds the same problem, in one pass, without building
    code2, _, stderr2 = run_cli(capsys, "check", recipe, "--data", tmp_path / "data")
    assert code2 == 2 and stderr2 == stderr


def test_checksum_mismatch_shows_both_digests(tmp_path, capsys):
    recipe = tiny_recipe(tmp_path)
    p = tmp_path / "data" / "meshes" / "Lower.stl"
    expected = sha256(p)
    p.write_bytes(p.read_bytes()[:-50])
    code, _, err = run_cli(capsys, "check", recipe, "--data", tmp_path / "data")
    assert code == 2
    assert expected in err and sha256(p) in err and "Lower.stl" in err


def test_unreadable_recipe(tmp_path, capsys, monkeypatch):
    recipe = tiny_recipe(tmp_path)
    if os.geteuid() != 0:
        recipe.chmod(0)
    else:  # root reads everything: simulate the permission error
        real = Path.read_bytes

        def read_bytes(self):
            if self.name == "arm.yaml":
                raise PermissionError(13, "Permission denied", str(self))
            return real(self)

        monkeypatch.setattr(Path, "read_bytes", read_bytes)
    code, _, err = run_cli(capsys, "check", recipe, "--data", tmp_path / "data")
    assert code == 2 and "arm.yaml" in err and "permission denied" in err


def test_recipe_is_a_directory(tmp_path, capsys):
    tiny_recipe(tmp_path)
    (tmp_path / "dir.yaml").mkdir()
    code, _, err = run_cli(capsys, "check", tmp_path / "dir.yaml", "--data", tmp_path / "data")
    assert code == 2 and "dir.yaml" in err and "is a directory" in err


def test_missing_recipe(tmp_path, capsys):
    tiny_recipe(tmp_path)
    code, _, err = run_cli(capsys, "check", tmp_path / "nope.yaml", "--data", tmp_path / "data")
    assert code == 2 and "nope.yaml" in err and "recipe not found" in err


def test_axis_is_normalised_safely(tmp_path):
    from mbuild.inputs import recipe as recipe_mod
    from mbuild.stages import pipeline

    recipe = edit(tiny_recipe(tmp_path), lambda d: dof(d).update(axis=[1e11, 1e11, 0]))
    model, _, _ = pipeline.load(recipe, str(tmp_path / "data"))
    axis = model.joints["Upper"].dofs[0].axis
    assert abs(axis[0] - 2 ** -0.5) < 1e-15 and abs(axis[1] - 2 ** -0.5) < 1e-15


def test_check_ok(tmp_path, capsys):
    recipe = tiny_recipe(tmp_path)
    code, out, err = run_cli(capsys, "check", recipe, "--data", tmp_path / "data")
    assert code == 0, err
    assert out.strip() == f"ok: {recipe} (4 bodies, 4 DoFs, 4 sources verified)"


def test_check_subprocess(tmp_path):
    """The real CLI, end to end: exit codes and no traceback."""
    recipe = tiny_recipe(tmp_path)
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "check", recipe, "--data", tmp_path / "data"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("ok: "), res.stderr
    append(recipe, NESTED)
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "check", recipe, "--data", tmp_path / "data"],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr and "nested deeper" in res.stderr


@pytest.mark.parametrize("args", [
    ["build", "{r}", "--poses", "0"], ["build", "{r}", "--poses", "-3"], ["validate", "{r}", "--poses", "0"],
    ["analyse", "moment-arms", "{r}", "--poses", "0"], ["analyse", "sensitivity", "{r}", "--samples", "0"],
])
def test_count_options(tmp_path, capsys, args):
    recipe = tiny_recipe(tmp_path)
    code, out, err = run_cli(capsys, *[a.format(r=recipe) for a in args], "--data", tmp_path / "data")
    assert code == 2
    assert "Traceback" not in err
    opt = args[-2]
    assert f"Invalid value for '{opt}'" in err and "range" in err, err
    assert not (tmp_path / "build").exists()


# ------------------------------------------------------------------------------ hindlimb reference
def test_renamed_landmark_body(tmp_path, capsys, data_root):
    text = (REPO / "recipes" / "mouse.yaml").read_text()
    text = re.sub(r"\b(name|parent): RFemur\b", r"\1: RThigh", text)
    text = text.replace("sources: ../sources/manifest.yaml", f"sources: {REPO / 'sources' / 'manifest.yaml'}")
    recipe = tmp_path / "renamed.yaml"
    recipe.write_text(text)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "build", recipe, "--data", data_root, "--out", out)
    assert code == 2, err
    assert "'RFemur'" in err and "charles_to_mouse.yaml" in err and "bones.pelvis.mouse.hip" in err
    assert "renamed.yaml" in err and not out.exists()


def test_osim_empty_and_malformed(tmp_path):
    from mbuild.inputs import osim_read

    for text, needle in [("", "cannot read .osim"), ("<OpenSimDocument/>", "no <Model>"),
                         ("<OpenSimDocument><Model name='m'/></OpenSimDocument>", "malformed .osim")]:
        p = tmp_path / "ref.osim"
        p.write_text(text)
        with pytest.raises(MbuildError, match=re.escape(needle)) as e:
            osim_read.read(p)
        assert e.value.file == str(p)
    p = tmp_path / "dir.osim"
    p.mkdir()
    with pytest.raises(MbuildError, match="directory"):
        osim_read.read(p)


def test_osim_nan(tmp_path, data_root):
    from mbuild.inputs import osim_read

    text = (data_root / "charles-hindlimb" / "charles_hindlimb.osim").read_text()
    bad = re.sub(r"<mass>[^<]*</mass>", "<mass>nan</mass>", text, count=1)
    assert bad != text
    p = tmp_path / "ref.osim"
    p.write_text(bad)
    with pytest.raises(MbuildError, match="non-finite") as e:
        osim_read.read(p)
    assert e.value.key and e.value.key.endswith(".mass")
    bad = re.sub(r"<optimal_fiber_length>[^<]*<", "<optimal_fiber_length>inf<", text, count=1)
    p.write_text(bad)
    with pytest.raises(MbuildError, match="optimal_fiber_length"):
        osim_read.read(p)


# -------------------------------------------------------------------------------------------- fuzz
HOSTILE = [
    "!!python/object/apply:os.system ['true']", "&a [*a]", "[" * 500, "{a: 1, a: 2}", ".nan", "-.inf", "1e999",
    "!!binary aGVsbG8=", "2001-12-14t21:59:43.10-05:00", "? [a]\n: b", "<<: *nope", "\t", "\x00", "'unterminated",
    "*undefined", "!!set {a, b}", "!!omap [a: 1]", "1" * 500, "0x" + "f" * 200, "~", "[]", "{}", "../" * 20,
    "/etc/passwd", "é" * 50, "\ufeff", "%YAML 1.1\n---", "--- a\n--- b",
]
VALUES = [None, True, 0, -1, 1, 10 ** 400, -10 ** 400, 1e308, -1e308, 5e-324, math.nan, math.inf, -math.inf, "",
          "x", "../../../etc/passwd", "/etc/passwd", [], [1], [math.nan, 0, 0], [0, 0, 0], [1e308, 1e308, 1e308],
          {}, {"a": None}, "Base", "é" * 300, [[[[]]]]]


def _paths(obj, path=()):
    yield path
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, path + (i,))


def _set(doc, path, value):
    obj = doc
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = value


def mutate(rng: random.Random, text: str, doc: dict) -> tuple[str, str]:
    """One seeded mutation of the recipe: (kind, new text)."""
    kind = rng.choice(["flip", "flip", "truncate", "swap", "swap", "swap", "hostile", "delete", "duplicate"])
    raw = bytearray(text.encode())
    if kind == "flip":
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(raw))
            raw[i] = rng.choice([raw[i] ^ (1 << rng.randrange(8)), rng.randrange(256)])
        return kind, bytes(raw)
    if kind == "truncate":
        return kind, bytes(raw[: rng.randrange(len(raw))])
    if kind in ("swap", "delete", "duplicate"):
        import copy

        d = copy.deepcopy(doc)
        paths = [p for p in _paths(d) if p]
        for _ in range(rng.randint(1, 3)):
            p = rng.choice(paths)
            try:
                if kind == "swap":
                    _set(d, p, copy.deepcopy(rng.choice(VALUES)))
                elif kind == "delete":
                    parent = d
                    for q in p[:-1]:
                        parent = parent[q]
                    del parent[p[-1]]
                else:
                    parent = d
                    for q in p[:-1]:
                        parent = parent[q]
                    if isinstance(parent, list):
                        parent.append(copy.deepcopy(parent[p[-1]]))
            except (KeyError, IndexError, TypeError):
                pass
            paths = [p for p in _paths(d) if p]
            if not paths:
                break
        try:
            return kind, yaml.safe_dump(d, sort_keys=False, allow_unicode=True).encode()
        except (yaml.YAMLError, RecursionError):
            return kind, text.encode()
    lines = text.splitlines(keepends=True)
    i = rng.randrange(len(lines) + 1)
    snippet = rng.choice(HOSTILE)
    if rng.random() < 0.5:  # as a value of an existing key
        j = min(i, len(lines) - 1)
        if ":" in lines[j]:
            head = lines[j].split(":", 1)[0]
            lines[j] = f"{head}: {snippet}\n"
            return kind, "".join(lines).encode("utf-8", "surrogatepass")
    lines.insert(i, snippet + "\n")
    return kind, "".join(lines).encode("utf-8", "surrogatepass")


def fuzz(tmp: Path, seed: int, n: int, time_bound: float = 5.0) -> dict:
    """n seeded mutations of the tiny recipe through `check`; returns counts by outcome. Anything but
    success or MbuildError, or a case slower than time_bound, fails."""
    recipe = tiny_recipe(tmp)
    text = recipe.read_text()
    doc = yaml.safe_load(text)
    rng = random.Random(seed)
    counts = {"ok": 0, "MbuildError": 0}
    for i in range(n):
        kind, data = mutate(rng, text, doc)
        case = tmp / f"case{seed}_{i}.yaml"
        case.write_bytes(data)
        t0 = time.perf_counter()
        try:
            check(case, str(tmp / "data"))
            counts["ok"] += 1
        except MbuildError as e:
            counts["MbuildError"] += 1
            assert len(e.format()) < 5000, (kind, data[:500])
        except Exception as e:  # noqa: BLE001 - the point of the test
            raise AssertionError(f"seed {seed} case {i} ({kind}): {type(e).__name__}: {e}\n{data[:2000]!r}") from e
        dt = time.perf_counter() - t0
        assert dt < time_bound, f"seed {seed} case {i} ({kind}) took {dt:.1f} s"
        case.unlink()
    return counts


FUZZ_CASES = int(os.environ.get("MBUILD_FUZZ_CASES", "300"))
FUZZ_SHARDS = 6


@pytest.mark.parametrize("shard", range(FUZZ_SHARDS))
def test_fuzz_check(tmp_path, shard):
    n = FUZZ_CASES // FUZZ_SHARDS + (shard < FUZZ_CASES % FUZZ_SHARDS)
    counts = fuzz(tmp_path, seed=1000 + shard, n=n)
    assert sum(counts.values()) == n
    assert counts["MbuildError"] > 0


def test_fuzz_meshes_and_manifest(tmp_path):
    """Byte flips and truncations of a mesh (re-pinned, so that they reach the mesh reader) and type
    swaps in the manifest."""
    recipe = tiny_recipe(tmp_path)
    mesh = tmp_path / "data" / "meshes" / "Lower.stl"
    good = mesh.read_bytes()
    manifest = tmp_path / "sources" / "manifest.yaml"
    mdoc = yaml.safe_load(manifest.read_text())
    rng = random.Random(7)
    for i in range(40):
        raw = bytearray(good)
        if i % 2:
            raw = raw[: rng.randrange(len(raw))]
        else:
            for _ in range(rng.randint(1, 20)):
                j = rng.randrange(len(raw))
                raw[j] = rng.randrange(256)
        name = f"meshes/Lower_{i}.stl"  # a fresh path each time: meshes are cached by path
        (tmp_path / "data" / name).write_bytes(bytes(raw))
        m = {"files": {**mdoc["files"], name: {"sha256": sha256(tmp_path / "data" / name), "units": "m"}}}
        if i % 5 == 4:
            paths = [p for p in _paths(m) if p]
            _set(m, rng.choice(paths), rng.choice(VALUES))
        manifest.write_text(yaml.safe_dump(m))
        edit(recipe, lambda d: d["bodies"][2].update(mesh=name))
        try:
            check(recipe, str(tmp_path / "data"))
        except MbuildError:
            pass


if __name__ == "__main__":  # python tests/test_bad_inputs.py [N]: a longer fuzz run
    import tempfile

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    total = {"ok": 0, "MbuildError": 0}
    t0 = time.perf_counter()
    for seed in range(n // 100 + (n % 100 > 0)):
        with tempfile.TemporaryDirectory() as d:
            c = fuzz(Path(d), seed=seed, n=min(100, n - 100 * seed))
        for k in total:
            total[k] += c[k]
    print(f"{sum(total.values())} cases in {time.perf_counter() - t0:.1f} s: {total['ok']} ok, "
          f"{total['MbuildError']} MbuildError, 0 crashes")


def test_sources_lock_on_a_bad_recipe_is_clean(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: a\nname: b\n")
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "sources", "lock", str(bad), "--manifest",
                          str(tmp_path / "m.yaml")], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and "duplicate key 'name'" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "m.yaml").exists()
