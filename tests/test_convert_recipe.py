"""The conversion recipe as an input: `mbuild build DIR/recipe.yaml --out OUT` converts the source
model again with the recipe's choices, byte for byte what `mbuild convert` writes for the same
choices; an edited choice is honoured (MuJoCo as the oracle of what the MJCF holds); a bad recipe or
a missing or changed source is exit code 2 naming the file and key, with nothing written."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import osim_synth
from test_convert import _cli, osim_file


def _files(folder: Path) -> dict[str, bytes]:
    """Every output but the report (its timings differ from run to run)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.relative_to(folder).parts[0] != "report"}


def _same_as_convert(capsys, src: Path, tmp_path: Path) -> None:
    first, again = tmp_path / "first", tmp_path / "again"
    code, _, err = _cli(capsys, "convert", src, "--out", first, "--no-validate")
    assert code == 0, err
    code, _, err = _cli(capsys, "build", first / "recipe.yaml", "--out", again, "--no-validate")
    assert code == 0, err
    want, got = _files(first), _files(again)
    assert f"{src.stem}.xml" in want and f"{src.stem}.osim" in want and "recipe.yaml" in want
    assert sorted(got) == sorted(want)
    assert [k for k in want if got[k] != want[k]] == []
    # into the folder that holds the recipe itself: the same again
    code, _, err = _cli(capsys, "build", first / "recipe.yaml", "--out", first, "--no-validate")
    assert code == 0, err
    assert _files(first) == want


@pytest.mark.parametrize("name", ["coupler", "moving", "conditional", "wrap_cylinder"])
def test_build_of_a_converted_synthetic_model_is_byte_identical(name, tmp_path, capsys):
    _same_as_convert(capsys, osim_synth.build(name, tmp_path), tmp_path)


@pytest.mark.parametrize("folder", ["Arm26", "Leg6Dof9Musc"])
def test_build_of_a_converted_shared_model_is_byte_identical(folder, data_root, tmp_path, capsys,
                                                             monkeypatch):
    monkeypatch.setenv("MBUILD_DATA", str(data_root))
    _same_as_convert(capsys, osim_file(data_root, folder), tmp_path)
    rec = yaml.safe_load((tmp_path / "first" / "recipe.yaml").read_text())
    # under the data root: named by its path there, so the recipe can go anywhere
    assert rec["source"]["root"] == "data"
    assert rec["source"]["osim"] == f"opensim-models/{folder}/{osim_file(data_root, folder).name}"


def _edit(recipe: Path, *pairs) -> None:
    """Replace text in the recipe as a person would in an editor (comments stay)."""
    text = recipe.read_text()
    for old, new in pairs:
        old, new = f"\n{old}", f"\n{new}"  # a whole line (not the same words in a comment)
        assert old in text, old
        text = text.replace(old, new, 1)
    recipe.write_text(text)


def _mj(path: Path):
    import mujoco

    return mujoco, mujoco.MjModel.from_xml_path(str(path))


def test_edited_choices_are_honoured(tmp_path, capsys):
    """A moving path point (SimmSpline x, y): its slides' polynomials at degree 2, their armature,
    every coordinate limited, gravity and the name, each as edited."""
    src = osim_synth.build("moving", tmp_path)
    out = tmp_path / "out"
    assert _cli(capsys, "convert", src, "--out", out, "--no-validate")[0] == 0
    mujoco, before = _mj(out / "moving.xml")
    recipe = out / "recipe.yaml"
    _edit(recipe, ("  coupling_degree: 4", "  coupling_degree: 2"),
          ("  carrier_armature_per_n: 1.0e-05", "  carrier_armature_per_n: 3.0e-05"),
          ("  limits: clamped", "  limits: range"),
          ("gravity: [0.0, -9.80665, 0.0]", "gravity: [0.0, 0.0, -9.81]"), ("name: moving", "name: renamed"))
    code, _, err = _cli(capsys, "build", recipe, "--out", tmp_path / "edited", "--no-validate")
    assert code == 0, err
    _, mj = _mj(tmp_path / "edited" / "moving.xml")
    assert mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_BODY, 0) == "world"
    assert np.allclose(mj.opt.gravity, [0, 0, -9.81], atol=0)
    eqs = [k for k in range(mj.neq) if mj.eq_type[k] == mujoco.mjtEq.mjEQ_JOINT]
    assert eqs and all(np.all(mj.eq_data[k, 3:5] == 0) for k in eqs)  # degree 2: no q^3, q^4 terms
    assert any(np.any(before.eq_data[k, 3:5] != 0) for k in eqs)  # ... where degree 4 had them
    elbow = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "elbow_flex")
    assert not before.jnt_limited[elbow] and mj.jnt_limited[elbow]
    assert np.allclose(mj.jnt_range[elbow], [0.0, 2.2])
    slides = [mj.jnt_dofadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, f"extensor_mv_{a}")] for a in "xy"]
    assert np.allclose(mj.dof_armature[slides], 3 * before.dof_armature[slides], rtol=1e-12)
    rec = yaml.safe_load((tmp_path / "edited" / "recipe.yaml").read_text())
    assert rec["name"] == "renamed" and rec["choices"]["coupling_degree"] == 2
    assert rec["choices"]["limits"] == "range"
    # the fit errors reported are the degree-2 fits', worse than degree 4's
    worst = max(c["fit_max"] for c in rec["found"]["couplings"])
    assert worst > max(c["fit_max"] for c in yaml.safe_load(recipe.read_text())["found"]["couplings"])
    assert all(len(c["polycoef"]) <= 3 for c in rec["found"]["couplings"])


def test_min_mass_and_conditional_points_as_edited(tmp_path, capsys):
    """A massless upper arm (welded to ground, as Arm26's base) gets the edited min_mass; a
    ConditionalPathPoint kept fixed (no carrier); the DoF inertia floor raised."""
    from lxml import etree

    src = osim_synth.build("conditional", tmp_path)
    doc = etree.parse(str(src))
    doc.getroot().find(".//BodySet/objects/Body[@name='upper']/mass").text = "0"
    doc.write(str(src))
    out = tmp_path / "out"
    assert _cli(capsys, "convert", src, "--out", out, "--no-validate")[0] == 0
    mujoco, before = _mj(out / "conditional.xml")
    _edit(out / "recipe.yaml", ("  min_mass: 0.0001", "  min_mass: 0.003"),
          ("  conditional_path_points: fit", "  conditional_path_points: fixed"),
          ("  min_dof_inertia: 0.0001", "  min_dof_inertia: 5.0"))
    code, _, err = _cli(capsys, "build", out / "recipe.yaml", "--out", tmp_path / "edited", "--no-validate")
    assert code == 0, err
    _, mj = _mj(tmp_path / "edited" / "conditional.xml")
    upper = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "upper")
    assert before.body_mass[mujoco.mj_name2id(before, mujoco.mjtObj.mjOBJ_BODY, "upper")] == 1e-4
    assert mj.body_mass[upper] == 0.003
    assert mujoco.mj_name2id(before, mujoco.mjtObj.mjOBJ_BODY, "extensor_c") >= 0
    assert mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "extensor_c") < 0
    assert mj.nbody == before.nbody - 1
    elbow = mj.jnt_dofadr[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, "elbow_flex")]
    # the elbow's own inertia (about 0.02 kg m^2) raised to 5 by armature
    assert before.dof_armature[elbow] == 0 and 4.9 < mj.dof_armature[elbow] < 5.0


def test_build_validates_unless_told_not_to(tmp_path, capsys):
    src = osim_synth.build("pathpoint", tmp_path)
    assert _cli(capsys, "import", "osim", src, "--out", tmp_path / "r" / "recipe.yaml")[0] == 0
    code, out, err = _cli(capsys, "build", tmp_path / "r" / "recipe.yaml", "--out", tmp_path / "out")
    assert code == 0, err
    assert "moment arms within the bar: " in out and (tmp_path / "out" / "report" / "validation.md").is_file()


def test_recipe_moves_with_its_folder(tmp_path, capsys):
    """A model outside the data root is named relative to the recipe: the two move together."""
    a = tmp_path / "a"
    a.mkdir()
    src = osim_synth.build("pathpoint", a)
    assert _cli(capsys, "convert", src, "--out", a / "out", "--no-validate")[0] == 0
    rec = yaml.safe_load((a / "out" / "recipe.yaml").read_text())
    assert rec["source"] == {**rec["source"], "osim": "../pathpoint.osim", "root": "recipe"}
    shutil.move(a, tmp_path / "b")
    code, _, err = _cli(capsys, "build", tmp_path / "b" / "out" / "recipe.yaml", "--out", tmp_path / "c",
                        "--no-validate")
    assert code == 0, err
    rec = yaml.safe_load((tmp_path / "c" / "recipe.yaml").read_text())
    assert rec["source"]["osim"] == "../b/pathpoint.osim"


def test_data_root_option(tmp_path, capsys, monkeypatch):
    """A model under the data root is named by its path there: --data picks the root at build time."""
    root = tmp_path / "data"
    (root / "models").mkdir(parents=True)
    osim_synth.build("pathpoint", root / "models")
    monkeypatch.setenv("MBUILD_DATA", str(root))
    assert _cli(capsys, "convert", root / "models" / "pathpoint.osim", "--out", tmp_path / "out",
                "--no-validate")[0] == 0
    rec = yaml.safe_load((tmp_path / "out" / "recipe.yaml").read_text())
    assert rec["source"]["osim"] == "models/pathpoint.osim" and rec["source"]["root"] == "data"
    shutil.move(root, tmp_path / "elsewhere")
    monkeypatch.delenv("MBUILD_DATA")
    code, _, err = _cli(capsys, "build", tmp_path / "out" / "recipe.yaml", "--out", tmp_path / "o2", "--no-validate",
                        "--data", tmp_path / "elsewhere")
    assert code == 0, err


BAD = [
    # (edit, key named, words of the message)
    (("  min_mass: 0.0001", "  min_mas: 0.0001"), "choices", "'min_mas' was unexpected); expected one of: min_mass, min_inertia"),
    (("  coupling_degree: 4", "  coupling_degree: 7"), "choices.coupling_degree", "7 is greater than the maximum of 4"),
    (("  coupling_degree: 4", "  coupling_degree: 2.5"), "choices.coupling_degree", "is not of type 'integer'"),
    (("  limits: clamped", "  limits: soft"), "choices.limits", "'soft' is not one of ['clamped', 'range', 'none']"),
    (("  min_inertia: 1.0e-09", "  min_inertia: -1.0e-09"), "choices.min_inertia", "less than or equal to the minimum of 0"),
    (("  min_mass: 0.0001", "  min_mass: .nan"), "choices.min_mass", "not a finite number"),
    (("gravity: [0.0, -9.80665, 0.0]", "gravity: [0.0, -9.80665]"), "gravity", "is too short"),
    (("schema: mbuild-osim-conversion/1\n", "schema: mbuild-osim-conversion/1\nbodies: []\n"), "(top level)",
     "'bodies' was unexpected"),
    (("  root: recipe", "  root: disk"), "source.root", "'disk' is not one of ['data', 'recipe']"),
    (("  osim: ../pathpoint.osim", "  osim: ../missing.osim"), "source.osim", "source model not found"),
]


@pytest.mark.parametrize("edit,key,words", BAD, ids=[b[1] + ":" + b[0][1].split(":")[0].strip() for b in BAD])
def test_bad_recipe_is_named(edit, key, words, tmp_path, capsys):
    src = osim_synth.build("pathpoint", tmp_path)
    assert _cli(capsys, "convert", src, "--out", tmp_path / "out", "--no-validate")[0] == 0
    recipe = tmp_path / "out" / "recipe.yaml"
    _edit(recipe, edit)
    code, _, err = _cli(capsys, "build", recipe, "--out", tmp_path / "again")
    assert code == 2, err
    assert f"{recipe}: {key}: " in err and words in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "again").exists()


def test_changed_source_is_refused(tmp_path, capsys):
    src = osim_synth.build("pathpoint", tmp_path)
    assert _cli(capsys, "convert", src, "--out", tmp_path / "out", "--no-validate")[0] == 0
    src.write_text(src.read_text().replace("<mass>1</mass>", "<mass>2</mass>", 1))
    code, _, err = _cli(capsys, "build", tmp_path / "out" / "recipe.yaml", "--out", tmp_path / "again")
    assert code == 2 and "has changed since the recipe was written" in err and "recipe.yaml: source.sha256: " in err, err
    assert not (tmp_path / "again").exists()


def test_mouse_options_are_refused_and_mouse_recipes_untouched(tmp_path, capsys):
    from conftest import REPO
    from mbuild.inputs.conversion import is_conversion

    src = osim_synth.build("pathpoint", tmp_path)
    assert _cli(capsys, "convert", src, "--out", tmp_path / "out", "--no-validate")[0] == 0
    code, _, err = _cli(capsys, "build", tmp_path / "out" / "recipe.yaml", "--fixed-root", "--poses", "3")
    assert code == 2 and "--fixed-root, --poses: not an option of a conversion recipe" in err, err
    assert not is_conversion(REPO / "recipes" / "mouse.yaml") and is_conversion(tmp_path / "out" / "recipe.yaml")
    code, _, err = _cli(capsys, "build", REPO / "recipes" / "mouse.yaml", "--no-validate", "--out", tmp_path / "m")
    assert code == 2 and "--no-validate is for conversion recipes" in err, err
