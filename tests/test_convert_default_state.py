"""A converted model's default state is consistent: MuJoCo's qpos0 (the model loaded without a
keyframe) is OpenSim's default state, every joint equality holds there, and stepping 1 s from it
with zero control raises no warning and moves no joint faster than stepping from the `rest`
keyframe. Before, qpos0 = 0 put Gait2354's knee translation 0.40 m off its coupling and its joints
whipped at up to 1e6 rad/s."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import osim_synth
from mbuild.apps.convert import convert
from conftest import CONVERSIONS, opensim_models
from mbuild.inputs.sources import data_root


# the largest drift of a joint equality over the 1 s, on any model: issue 19 asks 1e-9, which MuJoCo's
# soft equalities do not reach while joints whip; measured with the couplings' solimp 0.9999 and
# dampratio 0.5 (mjcf.settings): Rajagopal's patella 9.9e-4 rad (was 0.23 with MuJoCo's default
# solimp), ToyLanding 4.3e-5 (0.021), the wrist 2.9e-5 (4.3e-3), Leg6Dof9Musc 8.0e-6 (1.8e-3), the
# gait models 1.4e-7 / 4.4e-7 (4.4e-4)
EQUALITY_DRIFT = 2e-3


def equality_violation(m, d) -> float:
    """The largest |q1 - q1_0 - P(q2 - q2_0)| over the joint equalities (MuJoCo's own definition)."""
    worst = 0.0
    for e in range(m.neq):
        if m.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        j1, j2 = m.eq_obj1id[e], m.eq_obj2id[e]
        y = d.qpos[m.jnt_qposadr[j1]] - m.qpos0[m.jnt_qposadr[j1]]
        x = d.qpos[m.jnt_qposadr[j2]] - m.qpos0[m.jnt_qposadr[j2]] if j2 >= 0 else 0.0
        worst = max(worst, abs(y - np.polynomial.polynomial.polyval(x, m.eq_data[e, :5])))
    return worst


def step(m, key=None, seconds=1.0):
    d = mujoco.MjData(m)
    if key is None:
        mujoco.mj_resetData(m, d)
    else:
        mujoco.mj_resetDataKeyframe(m, d, key)
    d.ctrl[:] = 0.0
    if m.na:
        d.act[:] = 0.0
    mujoco.mj_forward(m, d)
    start = equality_violation(m, d)
    fastest, worst = 0.0, start
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
        fastest = max(fastest, float(np.abs(d.qvel).max()) if m.nv else 0.0)
        worst = max(worst, equality_violation(m, d))
    return start, fastest, [w.number for w in d.warning], worst


def _check(mjcf):
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    rest = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "rest")
    assert np.allclose(m.qpos0, m.key_qpos[rest], atol=1e-12, rtol=0)  # qpos0 is the default state
    start, fastest, warnings, worst = step(m)
    _, fastest_key, _, worst_key = step(m, rest)
    print(f"{mjcf.name}: start {start:.3g}, worst {worst:.3g} (keyframe {worst_key:.3g}), fastest {fastest:.4g} "
          f"(keyframe {fastest_key:.4g}) rad/s or m/s")
    assert start <= 1e-9, start
    assert not any(warnings), warnings
    assert fastest <= fastest_key * (1 + 1e-9) + 1e-12, (fastest, fastest_key)
    # the equalities' soft drift while stepping (the knee's patella under a whipping fall) no larger
    # than from the keyframe
    assert worst <= worst_key * (1 + 1e-9) + 1e-12, (worst, worst_key)
    assert worst <= EQUALITY_DRIFT, worst
    return m


@pytest.mark.parametrize("name", ["coupler", "locked", "custom_simmspline"])
def test_synthetic_default_state(tmp_path, name):
    src = osim_synth.build(name, tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    _check(tmp_path / "out" / f"{src.stem}.xml")


@CONVERSIONS
def test_gait2354_default_state(converted):
    src = data_root() / "opensim-models" / "Gait2354_Simbody" / "gait2354_simbody.osim"
    if not src.is_file():
        pytest.skip("Gait2354 is not in the data root")
    m = _check(converted(src))  # the session's conversion (conftest)
    # the knee's coupled translation sits at OpenSim's default value, not 0
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "knee_r_translation2")
    assert abs(m.qpos0[m.jnt_qposadr[j]]) > 0.3


def _real(path):
    return pytest.param(path, id=path.stem)


@CONVERSIONS
@pytest.mark.parametrize("src", [_real(p) for p in opensim_models(data_root())])
def test_every_model_default_state(converted, src):
    """Every model in opensim-models/ (the session's conversions): 1 s from qpos0 with zero control,
    no warning, every joint equality within 1e-9 at the start, none violated beyond the keyframe's
    own drift, and no joint faster than from the `rest` keyframe."""
    _check(converted(src))
