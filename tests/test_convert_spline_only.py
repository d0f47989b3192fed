"""A coordinate that drives only spline-shaped transform axes converts (it was refused): a spline
that is the identity (MoBL-ARMS's wrist, x = y) is the coordinate's own axis; any other coordinate
gets a hidden joint on a massless carrier that its axes follow by equalities. OpenSim is the oracle:
body frames at random poses and every muscle x coordinate moment arm within the bar."""

from __future__ import annotations

import mujoco
import pytest

import osim_synth_forces as synth
from mbuild.apps.convert import convert
from mbuild.report.conversion import validate


@pytest.mark.parametrize("name", ["spline_only", "spline_identity"])
def test_spline_only_coordinate(tmp_path, name):
    src = synth.build(name, tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    mjcf = tmp_path / "out" / f"{src.stem}.xml"
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    carrier = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "flex_coordinate")
    assert (carrier >= 0) == (name == "spline_only")
    r = validate(src, mjcf, tmp_path / "report", n_poses=8, n_sweep=11)
    assert r["frames"]["max_dp_m"] < 1e-4, r["frames"]
    assert not r["unmapped_mujoco_joints"], r["unmapped_mujoco_joints"]
    bad = [(p["muscle"], p["coordinate"], p["reason"]) for p in r["pairs"] if not p["within_bar"]]
    assert r["pairs"] and not bad, bad


def test_spline_only_coordinate_keeps_its_limit_force(tmp_path):
    """The hidden joint of a spline-only coordinate is limited by its CoordinateLimitForce, as an
    identity axis's joint is (it was left unlimited): MuJoCo's range is where OpenSim's limit force
    is zero."""
    import numpy as np
    import opensim

    src = synth.spline_only(tmp_path, limit=True)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / f"{src.stem}.xml"))
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "flex")
    om = opensim.Model(str(src))
    s = om.initSystem()
    c = om.getCoordinateSet().get("flex")
    f = opensim.CoordinateLimitForce.safeDownCast(om.getForceSet().get("flex_limit"))
    qs = np.linspace(-0.5, 2.5, 3001)
    free = []
    for q in qs:
        c.setValue(s, float(q))
        om.realizeVelocity(s)
        free.append(f.calcLimitForce(s) == 0.0)
    zero = qs[np.array(free)]
    assert m.jnt_limited[j]
    assert np.allclose(m.jnt_range[j], [zero.min(), zero.max()], atol=2e-3), (m.jnt_range[j], zero.min(), zero.max())


def test_limit_force_beyond_the_range_bounds_nothing(tmp_path):
    """A limit force whose bounds lie far past the coordinate's range (MoBL-ARMS's wrist: a Coupled
    coordinate's limits read as they are, -60 to 60 rad) pushes nowhere in it: the MuJoCo joint keeps
    the range, unlimited (unclamped), and the fits sweep the range, not the force's bounds."""
    import opensim

    src = synth.spline_only(tmp_path, limit=True)
    om = opensim.Model(str(src))
    f = opensim.CoordinateLimitForce.safeDownCast(om.getForceSet().get("flex_limit"))
    f.set_lower_limit(-60.0)
    f.set_upper_limit(60.0)
    om.setName("spline_only_far_limits")
    far = tmp_path / "far.osim"
    om.printToXML(str(far))
    convert(far, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "far.xml"))
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "flex")
    c = om.getCoordinateSet().get("flex")
    assert not m.jnt_limited[j]
    assert list(m.jnt_range[j]) == [c.getRangeMin(), c.getRangeMax()], m.jnt_range[j]
