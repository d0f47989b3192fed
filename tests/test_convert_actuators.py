"""Actuators and linear passive forces converted from OpenSim, OpenSim the oracle: with gravity off,
the generalized force MuJoCo applies (qfrc_actuator + qfrc_passive) at random states and controls is
OpenSim's M udot, for a CoordinateActuator, a TorqueActuator, a PointActuator, a
SpringGeneralizedForce, a BushingForce and a linear ExpressionBasedCoordinateForce together; a nonlinear expression
is named as not converted."""

from __future__ import annotations

import mujoco
import numpy as np
import opensim

import osim_synth_forces as synth
from mbuild.apps.convert import convert


def test_actuators_and_springs_apply_opensims_forces(tmp_path):
    src = synth.actuated(tmp_path, cubic=False)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / f"{src.stem}.xml"))
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    assert names == ["elbow_motor", "elbow_torque", "tip_push"]
    om = opensim.Model(str(src))
    om.setGravity(opensim.Vec3(0, 0, 0))
    s = om.initSystem()
    coord = om.getCoordinateSet().get("elbow_flex")
    acts = [opensim.ScalarActuator.safeDownCast(om.getForceSet().get(n)) for n in names]
    matter = om.getMatterSubsystem()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, u = rng.uniform(0.1, 2.0), rng.uniform(-2, 2)
        ctrl = rng.uniform(-1, 0.5, size=3)
        coord.setValue(s, q)
        coord.setSpeedValue(s, u)
        om.realizeVelocity(s)
        for a, c in zip(acts, ctrl):
            a.setOverrideActuation(s, float(c) * a.getOptimalForce())
            a.overrideActuation(s, True)
        om.realizeAcceleration(s)
        M = opensim.Matrix()
        matter.calcM(s, M)
        tau_os = M.get(0, 0) * coord.getAccelerationValue(s)
        d.qpos[0], d.qvel[0] = q, u
        d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)
        tau_mj = d.qfrc_actuator[0] + d.qfrc_passive[0]
        assert abs(tau_mj - tau_os) <= 1e-6 * max(1.0, abs(tau_os)), (q, u, ctrl, tau_mj, tau_os)


def test_nonlinear_expression_is_named(tmp_path):
    src = synth.actuated(tmp_path)
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    assert any("ExpressionBasedCoordinateForce[@name='elbow_cubic']" in w and "not linear" in w
               for w in warnings), warnings


def test_bushing_on_a_slide_is_a_slide_spring(tmp_path):
    """A BushingForce with translational stiffness and damping across a SliderJoint is the slide's
    stiffness, damping and springref: with gravity off, MuJoCo's qfrc_passive is OpenSim's M udot at
    random states (before: named "not converted", and OpenSim's 3.x bushing test ball fell freely)."""
    src = synth.slide_bushing(tmp_path)
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    assert not [w for w in warnings if "not converted" in w], warnings
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / f"{src.stem}.xml"))
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    om = opensim.Model(str(src))
    om.setGravity(opensim.Vec3(0, 0, 0))
    s = om.initSystem()
    coord = om.getCoordinateSet().get("x")
    M = opensim.Matrix()
    rng = np.random.default_rng(2)
    for _ in range(6):
        q, u = rng.uniform(-1, 1), rng.uniform(-2, 2)
        coord.setValue(s, q)
        coord.setSpeedValue(s, u)
        om.realizeAcceleration(s)
        om.getMatterSubsystem().calcM(s, M)
        tau_os = M.get(0, 0) * coord.getAccelerationValue(s)
        d.qpos[0], d.qvel[0] = q, u
        mujoco.mj_forward(m, d)
        assert abs(d.qfrc_passive[0] - tau_os) <= 1e-9 * max(1.0, abs(tau_os)), (q, u, d.qfrc_passive[0], tau_os)


def test_translational_bushing_on_a_hinge_is_named(tmp_path):
    """Translational stiffness across a joint that turns has no MuJoCo joint to carry it: named."""
    src = synth.actuated(tmp_path, cubic=False)
    om = opensim.Model(str(src))
    b = opensim.BushingForce.safeDownCast(om.updForceSet().get("elbow_bushing"))
    b.set_translational_stiffness(opensim.Vec3(100, 100, 100))
    om.finalizeConnections()
    om.printToXML(str(src))
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    assert any("BushingForce[@name='elbow_bushing']" in w and "translational stiffness" in w
               for w in warnings), warnings
