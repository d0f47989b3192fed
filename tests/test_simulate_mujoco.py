"""The MJCF simulates: the whole mouse dropped from its rest keyframe onto the floor in MuJoCo, with the
muscles at rest and under random excitation; the physics choices of the recipe land in the file."""

from __future__ import annotations

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest
import yaml

from conftest import REPO, tiny_recipe
from mbuild.apps.simulate import Excitation, run
from mbuild.apps.simulate import mujoco as sm

LIMIT_SLACK_DEG = 5.0  # the "within range + 5 deg after the first 50 ms"


def mbuild(*args):
    return subprocess.run([sys.executable, "-m", "mbuild.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO)


@pytest.mark.slow
def test_rest_keyframe_is_inside_every_range_and_touches_nothing(built_mouse):
    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    d = mujoco.MjData(m)
    for key in ("rest", "zero"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, key) >= 0, key
    mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)
    mujoco.mj_forward(m, d)
    ex, j = sm.limit_excess(m, d)
    assert ex == 0.0, mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
    assert d.ncon == 0
    assert 0.0 < sm.lowest_geom_point(m, d) < 0.002
    # the muscles start at the recipe's resting activation, not at MuJoCo's 0 or OpenSim's 0.5
    recipe = yaml.safe_load((REPO / "recipes" / "mouse.yaml").read_text())
    assert np.allclose(d.act, recipe["simulation"]["activation"])


@pytest.mark.slow
def test_passive_muscle_forces_are_within_reason_at_rest(built_mouse):
    from mbuild.engines.mujoco import _mujoco_passive, fitted_fpmax

    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)
    d.act[:] = 0.0
    mujoco.mj_forward(m, d)
    # MuJoCo's own normalised fibre length: (l_mt - LT) / L0, with L0, LT from lengthrange and range
    lr, rng = m.actuator_lengthrange, m.actuator_gainprm[:, :2]
    L0 = (lr[:, 1] - lr[:, 0]) / (rng[:, 1] - rng[:, 0])
    L = (d.actuator_length - (lr[:, 0] - rng[:, 0] * L0)) / L0
    recipe = yaml.safe_load((REPO / "recipes" / "mouse.yaml").read_text())
    bound = recipe["muscle_lengths"]["max_at_rest"]
    fpmax = fitted_fpmax(recipe["simulation"]["mujoco"]["fpmax_fit_range"])
    # the recipe's bound (on the fibre; MuJoCo's length is its projection along the tendon, shorter)
    assert L.max() <= bound + 1e-6, L.max()
    f_max = m.actuator_gainprm[:, 2]
    passive = -d.actuator_force / f_max
    # MuJoCo's passive curve with the fitted fpmax, which is what the exporter meant to write
    assert np.allclose(passive, _mujoco_passive(L, fpmax), atol=1e-9)
    # no muscle carries more than a few % of its F_max passively at rest (before: EHL 6.4 F_max)
    assert passive.max() < 0.1
    # the paper's curve, as mbuild's report gives it: no fibre beyond the bound, few samples outside
    # MuJoCo's band over the ranges of motion
    r = json.loads((built_mouse / "report" / "validation.json").read_text())["fibre_lengths"]
    assert max(x["rest"] for x in r["muscles"].values()) <= bound + 1e-9
    assert r["outside_share"] < 0.1


def test_fitted_fpmax_follows_the_paper_passive_curve():
    from mbuild.core import muscle as hill
    from mbuild.engines.mujoco import MUJOCO_LMAX, _mujoco_passive, fitted_fpmax

    L = np.linspace(1.0, MUJOCO_LMAX, 50)
    fitted = np.abs(_mujoco_passive(L, fitted_fpmax()) - hill.passive_force_length(L)).max()
    default = np.abs(_mujoco_passive(L, 1.3) - hill.passive_force_length(L)).max()
    assert fitted < 0.5 * default


@pytest.mark.slow
def test_drop_at_rest_is_stable(built_mouse):
    r = run(built_mouse, "mujoco", 2.0, log=lambda s: None)
    assert r.finite and not r.warnings, r.lines()
    assert r.seconds == pytest.approx(2.0)
    assert r.max_limit_excess_deg < LIMIT_SLACK_DEG, r.lines()
    assert r.contacts > 0  # it lands
    assert r.mean_link_speed_m_s < 0.05, r.lines()  # and comes to rest


@pytest.mark.slow
def test_drop_under_random_excitation_is_stable(built_mouse):
    r = run(built_mouse, "mujoco", 0.5, excite="random:0.3:0.05", seed=1, log=lambda s: None)
    assert r.finite and not r.warnings, r.lines()
    assert r.seconds == pytest.approx(0.5)
    assert r.max_limit_excess_deg < LIMIT_SLACK_DEG, r.lines()


@pytest.mark.slow
def test_simulate_command_reports_and_writes_json(built_mouse, tmp_path):
    # from the floor (--drop 0), long enough to touch it: a run that never touches it fails (`no contact`)
    res = mbuild("simulate", built_mouse, "--engine", "mujoco", "--seconds", "0.1", "--drop", "0",
                 "--json", tmp_path / "r.json")
    assert res.returncode == 0, res.stdout + res.stderr
    for word in ("realtime factor", "warnings", "limit excess", "kinetic energy", "verdict          STABLE"):
        assert word in res.stdout
    assert json.loads((tmp_path / "r.json").read_text())["stable"] is True


def test_recipe_physics_lands_in_the_mjcf(tmp_path, arm_data):
    sim = {"activation": 0.02, "mujoco": {"timestep": 0.002, "integrator": "implicitfast", "armature": 1e-9,
                                          "min_inertia": 1e-6, "damping": 2e-4, "limit_solref": [0.004, 1.0],
                                          "bone_contacts": "none", "rest_clearance": 0.003}}
    path = tiny_recipe(tmp_path, simulation=sim, poses={"rest": {"Knee_flexion": -90.0}})
    res = mbuild("build", path, "--data", arm_data, "--out", tmp_path / "out", "--poses", "3")
    assert res.returncode == 0, res.stdout + res.stderr
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "arm.xml"))
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.allclose(m.dof_damping[6:], 2e-4)
    # every DoF of this light arm is below 1e-6 kg m^2: armature tops each up to the minimum
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)
    mujoco.mj_forward(m, d)
    assert np.all(m.dof_armature[6:] > 1e-9)
    assert d.qpos[m.joint("Knee_flexion").qposadr[0]] == pytest.approx(np.radians(-90.0))
    assert sm.lowest_geom_point(m, d) == pytest.approx(0.003, abs=1e-9)
    assert np.allclose(d.act, 0.0) or m.na == 0
    # bones collide with the floor only
    floor = m.geom("floor").id
    bones = [g for g in range(m.ngeom) if g != floor]
    assert all(m.geom_conaffinity[g] == 0 and m.geom_contype[g] == 1 for g in bones)
    assert m.geom_conaffinity[floor] == 1


def test_limit_time_constant_below_two_steps_is_refused(tmp_path, arm_data):
    path = tiny_recipe(tmp_path, simulation={"mujoco": {"timestep": 0.001, "limit_solref": [0.0013, 1.0]}})
    res = mbuild("build", path, "--data", arm_data, "--out", tmp_path / "out", "--poses", "3")
    assert res.returncode == 2
    assert "simulation.mujoco.limit_solref" in res.stderr and "two timesteps" in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out" / "arm.xml").exists()


def test_tiny_arm_drops_and_settles(tmp_path, arm_data):
    sim = {"mujoco": {"timestep": 0.001, "min_inertia": 1e-7, "damping": 1e-4}}
    path = tiny_recipe(tmp_path, simulation=sim)
    assert mbuild("build", path, "--data", arm_data, "--out", tmp_path / "arm", "--poses", "3").returncode == 0
    r = run(tmp_path / "arm", "mujoco", 1.0, log=lambda s: None)
    assert r.finite and not r.warnings and r.contacts > 0
    assert r.mean_link_speed_m_s < 0.01


def test_excitation_specs():
    names = ["A", "B", "C"]
    assert np.allclose(Excitation(None, names, rest=0.01).at(0.3), 0.01)
    e = Excitation("random:0.3:0.05", names, seed=2)
    a, b, c = e.at(0.0), e.at(0.049), e.at(0.05)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.min() >= 0 and a.max() <= 0.3
    assert np.allclose(Excitation("B=0.7", names, rest=0.01).at(1.0), [0.01, 0.7, 0.01])


@pytest.mark.parametrize("spec, words", [("random:2:0.05", "0 <= HI <= 1"), ("Z=0.5", "unknown muscle 'Z'"),
                                         ("A=x", "NAME=VALUE"), ("A=1.5", "[0, 1]")])
def test_bad_excitation_is_a_clear_error(spec, words):
    from mbuild.core.errors import MbuildError

    with pytest.raises(MbuildError, match=None) as e:
        Excitation(spec, ["A", "B"])
    assert words in str(e.value)


def test_simulate_without_a_build_is_a_clear_error(tmp_path):
    res = mbuild("simulate", tmp_path / "nothing", "--seconds", "0.1")
    assert res.returncode == 2 and "mbuild build" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.slow
def test_simulate_renders_frames_offscreen(built_mouse, tmp_path, offscreen_gl):
    from PIL import Image

    res = mbuild("simulate", built_mouse, "--seconds", "0.15", "--frames", tmp_path / "frames")
    assert res.returncode == 0, res.stdout + res.stderr
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(frames) == 2  # t = 0 and 0.1 s
    img = np.asarray(Image.open(frames[0]))
    assert img.shape == (480, 640, 3) and img.std() > 10  # a picture, not a blank
    assert not np.array_equal(img, np.asarray(Image.open(frames[1])))  # the mouse moved


@pytest.mark.slow
def test_reduced_variant_drops_stably_in_mujoco_too(built_mouse_pybullet):
    # the pybullet variant inherits the MuJoCo choices of recipes/mouse.yaml (`simulation` merges per
    # engine under `extends`), so its MJCF simulates as well
    r = run(built_mouse_pybullet, "mujoco", 1.0, excite="random:0.3:0.05", log=lambda s: None)
    assert r.finite and not r.warnings, r.lines()
    assert r.max_limit_excess_deg < LIMIT_SLACK_DEG, r.lines()
