"""Regressions from issue 19's held-out probe: public OpenSim models that `mbuild convert` got
wrong, each reproduced by a small synthetic model (tests/osim_synth_probe.py)."""

from __future__ import annotations

import math
import warnings

import numpy as np

import pytest
from lxml import etree

import osim_synth_probe as probe


def test_zero_length_path_is_finite(tmp_path):
    """A path of zero length at the end of its coordinate's range: no NaN in the URDF's effort, no
    RuntimeWarning, and the sweep sample where OpenSim's own moment arm is undefined is left out and
    counted, not turned into an infinite RMS."""
    from mbuild.apps.convert import convert

    src = probe.build("zero_length_path", tmp_path)
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        summary = convert(src, out, to=("mjcf", "urdf"))
    efforts = [float(x) for x in etree.parse(str(out / "zero_length_path.urdf")).xpath("//limit/@effort")]
    assert efforts and all(math.isfinite(e) for e in efforts), efforts
    # F_max x the peak moment arm (1 m/m on a slider): the muscle's 200 N
    assert max(efforts) > 0
    counts = summary["validation"]["counts"]
    assert counts["pairs"] == 1 and counts["pairs_within_bar"] == 1, counts
    report = (out / "report" / "validation.md").read_text()
    assert "OpenSim's moment arm undefined (a path of zero length) | 1: muscle x block_ty (1)" in report


def test_unassigned_mesh_is_no_mesh(tmp_path):
    """OpenSim's "Unassigned" mesh file names no file: no warning for it (OpenSim gives none), while
    a mesh file that is really missing is still named."""
    from mbuild.apps.convert import convert

    src = probe.build("unassigned_mesh", tmp_path)
    summary = convert(src, tmp_path / "out", to=("mjcf",), validate=False)
    meshes = [w for w in summary["warnings"] if "mesh file" in w]
    assert not [w for w in meshes if "Unassigned" in w], meshes
    assert [w for w in meshes if "body rod: mesh file not_there.vtp not found" in w], meshes


def test_reversed_joint_is_reversed(tmp_path):
    """A joint whose child already hangs from another joint (the knee, stated shank -> thigh) is
    reversed as OpenSim's multibody graph reverses it: converted, not refused as a closed loop, with
    every body frame where OpenSim has it and the muscle across it within the bar."""
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate

    src = probe.build("reversed_knee", tmp_path)
    out = tmp_path / "out"
    convert(src, out, to=("mjcf",), validate=False)
    r = validate(src, out / "reversed_knee.xml", tmp_path / "report", n_poses=6, n_sweep=11)
    assert not r["frames"]["missing_bodies"] and not r["unmapped_mujoco_joints"]
    assert r["frames"]["max_dp_m"] <= 1e-9 and r["frames"]["max_dR_rad"] <= 1e-9, r["frames"]["bodies"]
    knee = [p for p in r["pairs"] if p["coordinate"] == "knee_flexion"]
    assert knee and all(p["within_bar"] for p in knee), knee


def test_nested_forces_and_constraints_are_read(tmp_path):
    """A CoordinateLimitForce owned by its joint and a PointOnLineConstraint owned by a body are
    converted as the same elements in ForceSet / ConstraintSet are: the limit bounds the MuJoCo
    joint, the constraint is a MuJoCo equality; nothing of them is dropped."""
    from mbuild.apps.convert import convert

    src = probe.build("nested_components", tmp_path)
    out = tmp_path / "out"
    summary = convert(src, out, to=("mjcf",), validate=False)
    doc = etree.parse(str(out / "nested_components.xml"))
    (swing,) = doc.xpath("//joint[@name='swing']")
    lo, hi = (float(x) for x in swing.get("range").split())
    assert (lo, hi) == (math.radians(-30), math.radians(30)) and swing.get("limited") != "false"
    assert doc.xpath("//equality/*[@name='tip_on_line']"), etree.tostring(doc).decode()[:2000]
    dropped = [w for w in summary["warnings"] if "not converted" in w]
    assert not [w for w in dropped if "tip_on_line" in w or "swing_limit" in w], dropped
    # the default swing (0.3 rad) holds the tip 0.5 sin 0.3 m off its line: named, not dropped
    (gap,) = [w for w in summary["warnings"] if "tip_on_line" in w]
    assert f"violates it by {0.5 * math.sin(0.3):.3g} m" in gap, gap


def test_innermost_stiff_limit_force_bounds_the_joint(tmp_path):
    """Of two CoordinateLimitForces on one coordinate the stiff one bounds the MuJoCo joint; the
    damping-only one (limits both at 190 degrees, read last) does not collapse it to a point."""
    import mujoco

    from mbuild.apps.convert import convert

    src = probe.build("two_limit_forces", tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "two_limit_forces.xml"))
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "elbow_flex")
    assert np.allclose(m.jnt_range[j], np.radians([-30.0, 40.0])), m.jnt_range[j]
    assert m.jnt_limited[j]


def test_muscle_time_constants_are_the_models(tmp_path):
    """Each muscle's activation and deactivation time constants are its own in the MJCF's
    timeconst (MuJoCo's order: activation, deactivation) and in the written .osim, not the mouse's."""
    import mujoco
    import opensim

    from mbuild.apps.convert import convert

    src = probe.build("time_constants", tmp_path)
    out = tmp_path / "out"
    convert(src, out, to=("mjcf", "osim"), validate=False)
    mj = mujoco.MjModel.from_xml_path(str(out / "time_constants.xml"))
    want = {"millard": (0.01, 0.04), "thelen": (0.0234567891, 0.0612345678)}
    for name, tau in want.items():
        a = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert tuple(mj.actuator_dynprm[a][:2]) == tau, (name, mj.actuator_dynprm[a][:2])
    back = opensim.Model(str(out / "time_constants.osim"))
    for name, tau in want.items():
        mu = opensim.DeGrooteFregly2016Muscle.safeDownCast(back.getMuscles().get(name))
        assert (mu.get_activation_time_constant(), mu.get_deactivation_time_constant()) == tau


def test_unsigned_quadrant_is_the_positive_side(tmp_path):
    """A wrap cylinder's quadrant "x" (no sign) is OpenSim's "+x", not "either side": OpenSim's path
    lengths with "x" are those with "+x" and differ from "all"'s. The conversion keeps a side site on
    +x and the pair is within the bar (without the side site MuJoCo takes the shorter side and is
    63 mm RMS off on this model)."""
    import numpy as np
    import opensim
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate

    def lengths(quadrant):
        m = opensim.Model(str(probe.unsigned_quadrant(tmp_path / quadrant, quadrant)))
        s = m.initSystem()
        c, mus = m.getCoordinateSet().get("elbow_flex"), m.getMuscles().get("crossing")
        out = []
        for q in np.linspace(-1.5, 1.5, 13):
            c.setValue(s, float(q))
            m.realizePosition(s)
            out.append(mus.getLength(s))
        return np.array(out)

    for q in ("x", "+x", "all"):
        (tmp_path / q).mkdir()
    unsigned, plus, either = lengths("x"), lengths("+x"), lengths("all")
    assert np.array_equal(unsigned, plus)
    assert np.max(np.abs(unsigned - either)) > 0.02  # the quadrant decides the path on this model

    src = probe.build("unsigned_quadrant", tmp_path)
    out = tmp_path / "out"
    convert(src, out, to=("mjcf",), validate=False)
    doc = etree.parse(str(out / "unsigned_quadrant.xml"))
    (side,) = doc.xpath("//tendon/spatial[@name='crossing']/geom/@sidesite")
    (pos,) = doc.xpath(f"//site[@name='{side}']/@pos")
    assert float(pos.split()[0]) > 0.03  # outside the 30 mm cylinder on its +x side
    r = validate(src, out / "unsigned_quadrant.xml", None, n_poses=6, n_sweep=11)
    (pair,) = r["pairs"]
    assert pair["within_bar"], pair


def test_analytic_display_shapes_are_drawn(tmp_path):
    """OpenSim's Brick, Cylinder, Sphere (scaled unevenly: an ellipsoid) and Ellipsoid attached to
    ground, a body and an offset frame are MuJoCo geoms that are drawn (group 1, their colour) and
    touch and weigh nothing, where OpenSim has them at a pose away from the default, and URDF
    visuals (an ellipsoid: a unit sphere mesh scaled); a Cone, which neither has, is named as not
    drawn (warning and recipe), not dropped silently."""
    import mujoco
    import numpy as np
    import opensim
    import yaml

    from mbuild.apps.convert import convert

    src = probe.build("display_shapes", tmp_path)
    out = tmp_path / "out"
    summary = convert(src, out, to=("mjcf", "urdf", "osim", "recipe"), validate=False)
    mj = mujoco.MjModel.from_xml_path(str(out / "display_shapes.xml"))
    d = mujoco.MjData(mj)
    q = 0.9
    d.qpos[mj.joint("pin_coord_0").qposadr[0]] = q
    mujoco.mj_forward(mj, d)
    assert not any(w.number for w in d.warning)

    osm = opensim.Model(str(src))
    s = osm.initSystem()
    osm.getCoordinateSet().get(0).setValue(s, q)
    osm.realizePosition(s)

    def pose(frame):
        X = osm.getComponent(frame).getTransformInGround(s)
        R = np.array([[X.R().get(i, j) for j in range(3)] for i in range(3)])
        return R, np.array([X.p().get(i) for i in range(3)])

    want = {"ground_ground_geom_1_visual": ("/ground", mujoco.mjtGeom.mjGEOM_BOX, [0.2, 0.01, 0.1]),
            "rod_shaft_visual": ("/bodyset/rod", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.02, 0.25]),
            "rod_bob_visual": ("/bodyset/rod", mujoco.mjtGeom.mjGEOM_ELLIPSOID, [0.05, 0.1, 0.05]),
            "tip_egg_visual": ("/bodyset/rod/tip", mujoco.mjtGeom.mjGEOM_ELLIPSOID, [0.03, 0.01, 0.02])}
    for name, (frame, kind, size) in want.items():
        g = mj.geom(name)
        assert g.type == kind and np.allclose(g.size[:len(size)], size), (name, g.type, g.size)
        assert g.contype == 0 and g.conaffinity == 0 and g.group == 1
        R, p = pose(frame)
        assert np.allclose(d.geom_xpos[g.id], p, atol=1e-12), name
        axis = 1 if kind == mujoco.mjtGeom.mjGEOM_CYLINDER else 2  # OpenSim's cylinder is about y
        assert abs(d.geom_xmat[g.id].reshape(3, 3)[:, 2] @ R[:, axis]) == pytest.approx(1.0, abs=1e-12), name
    assert np.allclose(mj.geom("rod_shaft_visual").rgba, [0.8, 0.1, 0.1, 1.0])
    assert mj.body("rod").mass[0] == pytest.approx(1.0, abs=1e-12)
    cone = "/bodyset/rod/tip/attached_geometry/Cone[@name='hat']"
    assert [w for w in summary["warnings"] if cone in w and "not drawn" in w], summary["warnings"]
    found = yaml.safe_load((out / "recipe.yaml").read_text())["found"]
    assert [x for x in found["skipped_geometry"] if x.startswith(cone)], found

    urdf = etree.parse(str(out / "display_shapes.urdf"))
    (box,) = urdf.xpath("//link[@name='ground']/visual[@name='ground_ground_geom_1_visual']/geometry/box/@size")
    assert [float(x) for x in box.split()] == [0.4, 0.02, 0.2]
    (cyl,) = urdf.xpath("//link[@name='rod']/visual[@name='rod_shaft_visual']/geometry/cylinder")
    assert (float(cyl.get("radius")), float(cyl.get("length"))) == (0.02, 0.5)
    (egg,) = urdf.xpath("//link[@name='rod']/visual[@name='tip_egg_visual']")
    assert [float(x) for x in egg.find("geometry/mesh").get("scale").split()] == [0.03, 0.01, 0.02]
    assert (out / egg.find("geometry/mesh").get("filename")).is_file()
    assert not urdf.xpath("//collision[contains(@name, '_visual')]")

    # the .osim written back holds them on frames where the source has them (OpenSim as the oracle)
    back = opensim.Model(str(out / "display_shapes.osim"))
    sb = back.initSystem()
    back.getCoordinateSet().get(0).setValue(sb, q)
    back.realizePosition(sb)
    got = {}
    for fr in back.getFrameList():
        for k in range(fr.getPropertyByName("attached_geometry").size()):
            g = fr.get_attached_geometry(k)
            X = fr.getTransformInGround(sb)
            got[g.getName()] = (g.getConcreteClassName(), np.array([X.p().get(i) for i in range(3)]),
                                np.array([[X.R().get(i, j) for j in range(3)] for i in range(3)]))
    kinds = {"ground_ground_geom_1": "Brick", "rod_shaft": "Cylinder", "rod_bob": "Ellipsoid", "tip_egg": "Ellipsoid"}
    assert {n: v[0] for n, v in got.items()} == kinds
    for name, frame in (("rod_shaft", "/bodyset/rod"), ("tip_egg", "/bodyset/rod/tip")):
        R, p = pose(frame)
        assert np.allclose(got[name][1], p, atol=1e-12) and np.allclose(got[name][2], R, atol=1e-12), name


@pytest.mark.parametrize("kind", ["Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated"])
def test_schutte_time_constants_from_its_rate(tmp_path, kind):
    """Schutte1993Muscle_Deprecated (the Wrist model's) states no time constants: its activation
    rate is (u - a)(activation1 u + activation2) / time_scale (Delp1990Muscle_Deprecated's the same
    while activating, (u - a) activation2 / time_scale while not). The MJCF gets the time constants
    of that rate at full excitation and at none, as OpenSim's own activation derivative gives them."""
    import re

    import mujoco
    import opensim

    from mbuild.apps.convert import convert

    src = probe.build("time_constants", tmp_path)
    text = src.read_text()
    i, j = text.index("<Thelen2003Muscle"), text.index("</Thelen2003Muscle>") + len("</Thelen2003Muscle>")
    path = re.search(r"<GeometryPath.*</GeometryPath>", text[i:j], re.S).group(0)
    src.write_text(text[:i] + f'<{kind} name="thelen">{path}'
                   "<max_isometric_force>200</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>"
                   "<tendon_slack_length>0.15</tendon_slack_length><time_scale>0.1</time_scale>"
                   "<activation1>7.667</activation1><activation2>1.459854</activation2>"
                   f"</{kind}>" + text[j:])
    m = opensim.Model(str(src))
    s = m.initSystem()
    mu = m.getMuscles().get("thelen")
    assert mu.getConcreteClassName() == kind
    k = [m.getActuators().get(n).getName() for n in range(m.getActuators().getSize())].index("thelen")
    tau = []
    for u in (1.0, 0.0):  # (u - a) / (da/dt): the time constant at that excitation
        mu.setStateVariableValue(s, "activation", 0.5)
        m.realizeVelocity(s)
        c = m.getControls(s)
        c.set(k, u)
        m.setControls(s, c)
        m.realizeAcceleration(s)
        tau.append((u - 0.5) / mu.getStateVariableDerivativeValue(s, "activation"))
    out = tmp_path / "out"
    convert(src, out, to=("mjcf",), validate=False)
    mj = mujoco.MjModel.from_xml_path(str(out / "time_constants.xml"))
    assert mj.actuator_dynprm[mj.actuator("thelen").id][:2] == pytest.approx(tau, rel=1e-12)
    assert tau[1] > 5 * tau[0]  # a slow deactivation, not the mouse's 1 ms either way


def test_rail_carrier_starts_where_the_follower_is(tmp_path):
    """A PointOnLineConstraint's carrier starts, in the default state, where the follower point is
    along the line (OpenSim's 3.x bouncing block: its block 1.1 m up a vertical line). Before, the
    carrier sat at the line's point and MuJoCo's connect pulled the two together in the first step
    (the block's carrier at 262 m/s)."""
    import mujoco
    import numpy as np

    import osim_synth_forces
    from mbuild.apps.convert import convert

    src = osim_synth_forces.constrained(tmp_path)  # the railed body 1 m up the line x = 0.9
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "constrained.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rail_carrier_slide")
    assert d.qpos[m.jnt_qposadr[j]] == pytest.approx(1.0, abs=1e-12)
    s1, s2 = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"rail_site{k}") for k in (1, 2))
    assert np.linalg.norm(d.site_xpos[s1] - d.site_xpos[s2]) < 1e-12
    for _ in range(100):  # 0.1 s: the railed body falls along its line, nothing is yanked
        mujoco.mj_step(m, d)
    assert abs(d.qvel[m.jnt_dofadr[j]]) < 2.0, d.qvel[m.jnt_dofadr[j]]


def test_default_templates_are_not_components(tmp_path):
    """A <defaults> block (OpenSim 2.x's templates per type: twoMusclesOnBlock's default
    Thelen2003Muscle has zero fibre length) is not checked as a muscle: the model converts, as
    OpenSim loads it. Before, mbuild refused the file for the template's optimal_fiber_length 0."""
    from mbuild.apps.convert import convert

    src = probe.build("default_templates", tmp_path)
    summary = convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    assert summary["muscles"] == 1


def test_unconverted_force_is_named_in_its_set(tmp_path):
    """A force of a type mbuild does not convert is named by its element path in the ForceSet, also
    when its type name does not end in Force (before: .../Model/PointToPointSpring/objects/...,
    an element no .osim file has; OpenSim's 3.x bouncing block and toy ligament model)."""
    from mbuild.apps.convert import convert

    src = probe.build("point_spring", tmp_path)
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    named = [w for w in warnings if "PointToPointSpring" in w]
    assert named and all("/OpenSimDocument/Model/ForceSet/objects/PointToPointSpring[@name='spring']: "
                         "force type PointToPointSpring is not converted" in w for w in named), named


def test_bodies_and_joints_in_components_are_read(tmp_path):
    """A Body and a Joint in the model's <components> (not its BodySet / JointSet) are bodies and
    joints like any other: converted with every frame where OpenSim has it and the muscle over them
    within the bar, not named "not converted" (before, both were dropped and the muscle's path then
    ended in an internal StopIteration; OpenSim's Moco test model of a muscle-hung body)."""
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate

    src = probe.build("component_bodies", tmp_path)
    out = tmp_path / "out"
    summary = convert(src, out, to=("mjcf",), validate=False, warn=lambda s: None)
    assert not [w for w in summary["warnings"] if "not converted" in w], summary["warnings"]
    r = validate(src, out / "component_bodies.xml", tmp_path / "report", n_poses=6, n_sweep=11)
    assert r["counts"]["bodies"] == 2 and not r["frames"]["missing_bodies"], r["counts"]
    assert r["frames"]["max_dp_m"] <= 1e-9 and r["frames"]["max_dR_rad"] <= 1e-9, r["frames"]["bodies"]
    assert r["counts"]["pairs"] == 2 and r["counts"]["pairs_within_bar"] == 2, r["counts"]


def test_unbounded_range_differences_take_a_small_step(tmp_path):
    """The combined poses' -dL/dq of a coordinate whose range is 2.x's +-999999.9 is taken over a
    small step (at most validate.conversion.STEP_MAX), not 1e-5 of the range (a 20 rad step: OpenSim's
    P2PBallJointMomentArmTest's ball angles were 2 of 3 pairs out of the bar, MuJoCo's moment arms
    being right)."""
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate

    src = probe.build("unbounded_range", tmp_path)
    out = tmp_path / "out"
    convert(src, out, to=("mjcf",), validate=False, warn=lambda s: None)
    r = validate(src, out / "unbounded_range.xml", tmp_path / "report", n_poses=6, n_sweep=11)
    (pair,) = r["combined"]["pairs"]
    assert pair["within_bar"] and pair["max_dr_m"] < 1e-6, pair
