"""Body constraints converted from OpenSim, OpenSim the oracle: a WeldConstraint, a PointConstraint,
a ConstantDistanceConstraint and a PointOnLineConstraint (tests/osim_synth_forces.constrained), each
on a free body, simulated 0.4 s from OpenSim's assembled state in both engines: the bodies follow the
same paths (a swinging point pendulum and tether, a body falling along its line) and every constraint holds in MuJoCo; an
unsupported constraint is refused by name."""

from __future__ import annotations

import mujoco
import numpy as np
import opensim
import pytest
import yaml

import osim_synth_forces as synth
from mbuild.apps.convert import convert
from mbuild.core.errors import MbuildError

T, DT = 0.4, 0.05
GAP = 2e-5  # m: the largest constraint gap over the 0.4 s (measured 7.7e-6; 1.3e-5 at MuJoCo's default solimp)
BODIES = ("welded", "pointed", "tethered", "railed")


def _mujoco_state(m, d, om, s):
    for c in om.getCoordinateSet():
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, c.getName())
        d.qpos[m.jnt_qposadr[j]] = c.getValue(s)
    # the rail carrier's slide: where the follower point is along the line
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rail_carrier_slide")
    mujoco.mj_kinematics(m, d)
    s1, s2 = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"rail_site{k}") for k in (1, 2))
    axis = d.xaxis[j]
    d.qpos[m.jnt_qposadr[j]] = float((d.site_xpos[s2] - d.site_xpos[s1]) @ axis)
    mujoco.mj_forward(m, d)


def test_constraints_hold_as_in_opensim(tmp_path):
    src = synth.constrained(tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "constrained.xml"))
    d = mujoco.MjData(m)
    om = opensim.Model(str(src))
    s = om.initSystem()
    _mujoco_state(m, d, om, s)
    mgr = opensim.Manager(om)
    mgr.setIntegratorAccuracy(1e-8)
    mgr.initialize(s)
    ids = {b: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in BODIES}
    site = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n) for n in
            ("weld_site1", "weld_site2", "point_site1", "point_site2", "tether_site1", "tether_site2",
             "rail_site1", "rail_site2")}
    worst = {b: 0.0 for b in BODIES}
    moved = {b: 0.0 for b in BODIES}
    start = {b: d.xpos[ids[b]].copy() for b in BODIES}
    gap = 0.0
    for k in range(1, int(round(T / DT)) + 1):
        s = mgr.integrate(k * DT)
        while d.time < k * DT - 1e-9:
            mujoco.mj_step(m, d)
        om.realizePosition(s)
        for b in BODIES:
            p = om.getBodySet().get(b).getPositionInGround(s)
            p = np.array([p.get(i) for i in range(3)])
            worst[b] = max(worst[b], float(np.linalg.norm(d.xpos[ids[b]] - p)))
            moved[b] = max(moved[b], float(np.linalg.norm(p - start[b])))
        # MuJoCo holds each constraint (its soft constraints, as hard as the couplings)
        for a, b in (("weld_site1", "weld_site2"), ("point_site1", "point_site2"), ("rail_site1", "rail_site2")):
            gap = max(gap, float(np.linalg.norm(d.site_xpos[site[a]] - d.site_xpos[site[b]])))
        gap = max(gap, abs(np.linalg.norm(d.site_xpos[site["tether_site1"]] - d.site_xpos[site["tether_site2"]]) - 0.2))
    print("largest constraint gap (m):", gap)
    assert gap < GAP, gap
    assert not any(w.number for w in d.warning)
    print("max body distance MuJoCo-OpenSim (m):", worst, "OpenSim's motion (m):", moved)
    assert moved["pointed"] > 0.02 and moved["tethered"] > 0.02  # they swing
    # MuJoCo's semi-implicit Euler at 1 ms is off by ~g t dt / 2 (2 mm after the rail body's 0.78 m fall)
    assert all(worst[b] < 5e-4 + 0.005 * moved[b] for b in BODIES), (worst, moved)


def test_unsupported_constraint_is_refused(tmp_path):
    src = synth.constrained(tmp_path)
    bad = tmp_path / "bad.osim"
    om = opensim.Model(str(src))
    c = opensim.CoordinateCouplerConstraint()
    c.setName("two_drivers")
    names = opensim.ArrayStr()
    names.append("welded_free_coord_0")
    names.append("welded_free_coord_1")
    c.setIndependentCoordinateNames(names)
    c.setDependentCoordinateName("railed_free_coord_0")
    c.setFunction(opensim.LinearFunction(1.0, 0.0))
    om.addConstraint(c)
    om.finalizeConnections()
    om.printToXML(str(bad))
    with pytest.raises(MbuildError, match="two_drivers|2 independent"):
        convert(bad, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)


def test_default_state_violations_are_named(tmp_path):
    """The constraints that OpenSim's default coordinate values (MuJoCo's qpos0) break are named with
    their gap, measured in OpenSim at the same unassembled state; those that hold are not."""
    src = synth.build("constrained", tmp_path)
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf", "recipe"), validate=False, warn=warnings.append)
    om = opensim.Model(str(src))
    s = om.initSystem()
    for c in om.getCoordinateSet():
        c.setValue(s, c.getDefaultValue(), False)
    om.realizePosition(s)

    def at(body, p):
        v = om.getBodySet().get(body).findStationLocationInGround(s, opensim.Vec3(*p))
        return np.array([v.get(i) for i in range(3)])

    expected = {"point": float(np.linalg.norm(at("pointed", (0, 0.1, 0)) - np.array([0.3, 1.0, 0.0]))),
                "tether": abs(float(np.linalg.norm(at("tethered", (0, 0, 0)) - np.array([0.6, 1.2, 0.0]))) - 0.2)}
    assert min(expected.values()) > 1e-3  # the synthetic model starts off both
    named = {}
    for w in warnings:
        if "the default state violates it by" in w:
            name = w.split("[@name='")[1].split("'")[0]
            named[name] = float(w.split("violates it by ")[1].split(" m")[0])
    assert set(named) == set(expected), warnings
    for name, gap in expected.items():
        assert named[name] == pytest.approx(gap, rel=2e-3), (name, named[name], gap)
    found = yaml.safe_load((tmp_path / "out" / "recipe.yaml").read_text())["found"]
    assert len(found["violated_by_default_state"]) == 2
