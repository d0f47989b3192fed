"""OpenSim's PathActuator (a tension of control x optimal force along a GeometryPath, no Hill
dynamics; MoBL-ARMS's "ideal muscles") converted, OpenSim the oracle: a MuJoCo spatial tendon along
its path with a motor on it, validated as the muscles are, written back to .osim as a PathActuator.
The model (osim_synth_forces.path_actuated): a pin arm with a path actuator over a via point, one
over a wrap cylinder, one through a ConditionalPathPoint, and a Thelen muscle."""

from __future__ import annotations

import mujoco
import numpy as np
import opensim
import pytest

import osim_synth_forces as synth
from mbuild.apps.convert import convert

IDEAL = {"flexor_ideal": (150.0, (-0.5, 1.0)), "extensor_ideal": (80.0, None),
         "conditional_ideal": (60.0, (0.0, 1.0))}


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("path_actuated")
    src = synth.path_actuated(tmp)
    warnings = []
    summary = convert(src, tmp / "out", to=("mjcf", "osim", "urdf"), validate=True, warn=warnings.append)
    return src, tmp / "out", summary, warnings


def test_paths_are_validated_as_muscles_are(converted):
    _, _, summary, warnings = converted
    assert not [w for w in warnings if "PathActuator" in w and "not converted" in w], warnings
    v = summary["validation"]
    assert v["counts"]["muscles"] == 1 and v["counts"]["path_actuators"] == 3
    assert v["missing_tendons"] == [] and v["outside_bar"] == [], v
    # one pair per path about the elbow, in the sweeps and at random combined poses
    assert v["counts"]["pairs"] == v["counts"]["pairs_within_bar"] == 4, v["counts"]
    assert v["counts"]["pairs_combined"] == v["counts"]["pairs_within_bar_combined"] == 4, v["counts"]
    # the URDF cannot carry them: said, not written as Hill muscles
    assert any("urdf" in w and "3 path actuators" in w for w in warnings), warnings


def test_mjcf_motor_on_the_tendon(converted):
    src, out, _, _ = converted
    m = mujoco.MjModel.from_xml_path(str(out / f"{src.stem}.xml"))
    for name, (force, ctrl) in IDEAL.items():
        a = m.actuator(name)
        assert int(a.trntype[0]) == int(mujoco.mjtTrn.mjTRN_TENDON) and int(a.trnid[0]) == m.tendon(name).id
        # a motor: no activation state, force = control x gear along the tendon's lengthening; OpenSim's
        # positive tension shortens the path, so gear is minus the optimal force
        assert int(a.dyntype[0]) == int(mujoco.mjtDyn.mjDYN_NONE)
        assert a.gear[0] == pytest.approx(-force)
        assert bool(a.ctrllimited[0]) == (ctrl is not None)
        if ctrl is not None:
            assert tuple(a.ctrlrange) == pytest.approx(ctrl)
    assert int(m.actuator("flexor").dyntype[0]) == int(mujoco.mjtDyn.mjDYN_MUSCLE)
    # the keyframes: one act per actuator with activation dynamics (the muscle), one ctrl per actuator
    assert (m.na, m.nu) == (1, 4)
    assert m.key_act.shape == (m.nkey, m.na) and m.key_ctrl.shape == (m.nkey, m.nu)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for name, (_, ctrl) in IDEAL.items():
        assert ctrl is None or ctrl[0] <= d.ctrl[m.actuator(name).id] <= ctrl[1]


def _opensim(src):
    om = opensim.Model(str(src))
    om.setGravity(opensim.Vec3(0, 0, 0))
    om.getMuscles().get("flexor").set_appliesForce(False)  # the path actuators' forces alone
    s = om.initSystem()
    return om, s


def test_length_moment_arm_and_force_match_opensim(converted):
    """MuJoCo's tendon length and moment arm about the elbow are OpenSim's (the via-point path
    exactly, the wrapped one within the validation's bar), and so is the generalized force a control
    applies (OpenSim's M udot with the actuation overridden to control x optimal force)."""
    src, out, _, _ = converted
    m = mujoco.MjModel.from_xml_path(str(out / f"{src.stem}.xml"))
    m.opt.gravity[:] = 0
    m.actuator_gear[m.actuator("flexor").id] = 0  # the muscle's force left out, as in OpenSim
    d = mujoco.MjData(m)
    om, s = _opensim(src)
    coord = om.getCoordinateSet().get("elbow_flex")
    paths = {n: opensim.PathActuator.safeDownCast(om.getForceSet().get(n)) for n in IDEAL}
    jq, jv = m.joint("elbow_flex").qposadr[0], m.joint("elbow_flex").dofadr[0]
    matter = om.getMatterSubsystem()
    rng = np.random.default_rng(3)
    for q in np.linspace(0.1, 2.1, 6):
        coord.setValue(s, q)
        om.realizePosition(s)
        d.qpos[jq] = q
        mujoco.mj_forward(m, d)
        J = np.zeros((m.ntendon, m.nv))  # MuJoCo keeps the tendon Jacobian sparse
        mujoco.mju_sparse2dense(J, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        for n in ("flexor_ideal", "extensor_ideal"):
            t = m.tendon(n).id
            L_os, r_os = paths[n].getLength(s), paths[n].computeMomentArm(s, coord)
            r_mj = -J[t, jv]
            tol = 1e-9 if n == "flexor_ideal" else 0.05 * abs(r_os) + 1e-4
            assert abs(d.ten_length[t] - L_os) <= max(tol, 1e-9), (n, q, d.ten_length[t], L_os)
            assert abs(r_mj - r_os) <= tol, (n, q, r_mj, r_os)
        for driven in (("flexor_ideal",), ("extensor_ideal",)):
            u = rng.uniform(-2, 2)
            ctrl = {n: (rng.uniform(-0.5, 1.0) if n in driven else 0.0) for n in IDEAL}
            coord.setSpeedValue(s, u)
            om.realizeVelocity(s)
            for n, a in paths.items():
                a.setOverrideActuation(s, ctrl[n] * a.getOptimalForce())
                a.overrideActuation(s, True)
            om.realizeAcceleration(s)
            M = opensim.Matrix()
            matter.calcM(s, M)
            tau_os = M.get(0, 0) * coord.getAccelerationValue(s)
            d.qvel[jv] = u
            for n, c in ctrl.items():
                d.ctrl[m.actuator(n).id] = c
            d.ctrl[m.actuator("flexor").id] = 0.0
            mujoco.mj_forward(m, d)
            tau_mj = d.qfrc_actuator[jv] + d.qfrc_passive[jv]
            tol = 1e-6 * max(1.0, abs(tau_os)) if driven == ("flexor_ideal",) else 0.05 * abs(tau_os) + 1e-3
            assert abs(tau_mj - tau_os) <= tol, (driven, q, u, ctrl, tau_mj, tau_os)


def test_osim_output_keeps_the_path_actuators(converted):
    src, out, _, _ = converted
    back = opensim.Model(str(out / f"{src.stem}.osim"))
    s = back.initSystem()
    orig, s0 = _opensim(src)
    assert back.getMuscles().getSize() == 1
    for name, (force, ctrl) in IDEAL.items():
        f = back.getForceSet().get(name)
        assert f.getConcreteClassName() == "PathActuator"
        pa = opensim.PathActuator.safeDownCast(f)
        assert pa.getOptimalForce() == pytest.approx(force)
        if ctrl is not None:
            assert (pa.getMinControl(), pa.getMaxControl()) == pytest.approx(ctrl)
        else:
            assert not np.isfinite(pa.getMinControl()) and not np.isfinite(pa.getMaxControl())
    # the via-point path is the source's (the .osim's body frames are the source's)
    for q in (0.2, 1.0, 1.9):
        back.getCoordinateSet().get("elbow_flex").setValue(s, q)
        orig.getCoordinateSet().get("elbow_flex").setValue(s0, q)
        a = opensim.PathActuator.safeDownCast(back.getForceSet().get("flexor_ideal"))
        b = opensim.PathActuator.safeDownCast(orig.getForceSet().get("flexor_ideal"))
        assert a.getLength(s) == pytest.approx(b.getLength(s0), abs=1e-9)
