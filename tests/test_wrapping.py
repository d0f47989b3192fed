"""Native wrapping against OpenSim as the oracle: a two-body model made with OpenSim's own API (a pin
joint, one muscle over a WrapCylinder, one over a WrapSphere), read by mbuild and exported to .osim
(wrap objects) and MJCF (wrapping geoms with side sites)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONVERSIONS
from mbuild.backends import mjcf, osim
from mbuild.inputs import osim_read
from mbuild.stages import pipeline
from mbuild.stages import wrap_poses
from mbuild.stages import wrapfit as wrapping

N = 21  # poses across the elbow's range


def _synthetic(path, variant="exact"):
    """`exact`: the cylinder and the sphere; `approximated`: the sphere as a round WrapEllipsoid, and
    a third muscle threading a WrapTorus."""
    from mbuild.engines.opensim import quiet_opensim

    o = quiet_opensim()
    m = o.Model()
    m.setName("wrap_synth")
    base = o.Body("base", 1.0, o.Vec3(0), o.Inertia(0.01, 0.01, 0.01))
    arm = o.Body("arm", 0.5, o.Vec3(0, -0.15, 0), o.Inertia(0.004, 0.001, 0.004))
    m.addBody(base)
    m.addBody(arm)
    m.addJoint(o.WeldJoint("base_weld", m.getGround(), o.Vec3(0), o.Vec3(0), base, o.Vec3(0), o.Vec3(0)))
    pin = o.PinJoint("elbow", base, o.Vec3(0, 0, 0), o.Vec3(0), arm, o.Vec3(0), o.Vec3(0))
    c = pin.upd_coordinates(0)
    c.setName("elbow_flex")
    c.setRangeMin(-1.5)
    c.setRangeMax(0.6)
    m.addJoint(pin)
    cyl = o.WrapCylinder()
    cyl.setName("cyl")
    cyl.set_radius(0.025)
    cyl.set_length(0.2)
    cyl.set_quadrant("+x")
    base.addWrapObject(cyl)
    if variant == "exact":
        sph = o.WrapSphere()
        sph.set_radius(0.03)
    else:
        sph = o.WrapEllipsoid()
        sph.set_dimensions(o.Vec3(0.03, 0.03, 0.03))
    sph.setName("sph")
    sph.set_quadrant("-x")
    sph.set_translation(o.Vec3(0.0, 0.0, 0.01))
    base.addWrapObject(sph)
    muscles = [("flexor", (0.03, 0.15, 0.0), (0.02, -0.12, 0.0), cyl),
               ("extensor", (-0.04, 0.15, 0.0), (-0.04, -0.12, 0.01), sph)]
    if variant != "exact":
        ring = o.WrapTorus()
        ring.setName("ring")
        ring.set_inner_radius(0.004)
        ring.set_outer_radius(0.008)
        ring.set_translation(o.Vec3(0.0, 0.08, 0.03))
        ring.set_xyz_body_rotation(o.Vec3(1.5707963267948966, 0, 0))
        base.addWrapObject(ring)
        muscles.append(("threader", (0.0, 0.15, 0.03), (0.03, -0.1, 0.03), ring))
    for name, origin, insertion, wrap in muscles:
        mu = o.Thelen2003Muscle(name, 100.0, 0.1, 0.15, 0.0)
        mu.addNewPathPoint("origin", base, o.Vec3(*origin))
        mu.addNewPathPoint("insertion", arm, o.Vec3(*insertion))
        mu.updGeometryPath().addPathWrap(wrap)
        m.addForce(mu)
    m.finalizeConnections()
    m.initSystem()
    m.printToXML(str(path))


def _opensim(path, Q):
    from mbuild.engines.opensim import quiet_opensim

    o = quiet_opensim()
    m = o.Model(str(path))
    s = m.initSystem()
    c = m.getCoordinateSet().get("elbow_flex")
    L, MA = np.empty((len(Q), 2)), np.empty((len(Q), 2))
    for r, q in enumerate(Q):
        c.setValue(s, float(q))
        m.realizePosition(s)
        for k, name in enumerate(("flexor", "extensor")):
            gp = m.getMuscles().get(name).getGeometryPath()
            L[r, k] = gp.getLength(s)
            MA[r, k] = gp.computeMomentArm(s, c)
    return L, MA


def _mujoco(path, Q, h=1e-7):
    """Tendon lengths and moment arms -dl/dq (central differences) in MuJoCo."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    adr = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "elbow_flex")]
    tid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, n) for n in ("flexor", "extensor")]

    def length(q):
        d.qpos[:] = m.qpos0
        d.qpos[adr] = q
        mujoco.mj_fwdPosition(m, d)
        return d.ten_length[tid].copy()

    L = np.array([length(q) for q in Q])
    MA = np.array([-(length(q + h) - length(q - h)) / (2 * h) for q in Q])
    return L, MA


def _export(tmp, variant="exact"):
    """The synthetic model written, read back, planned and exported to MJCF and .osim in `tmp`."""
    _synthetic(tmp / "source.osim", variant)
    model = osim_read.read(tmp / "source.osim", warn=lambda s: None)
    model.simulation = {"mujoco": {"limit_solref": [0.02, 1.0]}}  # the reader sets no limit stiffness
    plan = wrapping.plan(model)
    mjcf.export(model, tmp / "model.xml", wrap_plan=plan)
    osim.export(model, tmp / "model.osim")
    return tmp, model, plan


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    return _export(tmp_path_factory.mktemp("wrap"))


def test_reader_keeps_the_path_wraps(exported):
    _, model, _ = exported
    assert model.muscles["flexor"].wraps == ["cyl"] and model.muscles["extensor"].wraps == ["sph"]
    assert model.muscles["flexor"].path_wraps["cyl"].range == (-1, -1)
    assert {w.kind for w in model.wrap_objects.values()} == {"WrapCylinder", "WrapSphere"}


def test_exported_osim_wraps_as_the_source(exported):
    tmp, _, _ = exported
    Q = np.linspace(-1.5, 0.6, N)
    L0, MA0 = _opensim(tmp / "source.osim", Q)
    L1, MA1 = _opensim(tmp / "model.osim", Q)
    assert np.ptp(MA0[:, 0]) > 0.01 and np.ptp(MA0[:, 1]) > 0.01  # the wraps engage and let go
    assert np.max(np.abs(MA1 - MA0)) <= 1e-9 and np.max(np.abs(L1 - L0)) <= 1e-9


def test_mujoco_moment_arms_within_the_bar(exported):
    tmp, _, plan = exported
    Q = np.linspace(-1.5, 0.6, N)
    L0, MA0 = _opensim(tmp / "source.osim", Q)
    L2, MA2 = _mujoco(tmp / "model.xml", Q)
    for k in range(2):
        bar = max(0.05 * np.max(np.abs(MA0[:, k])), 1e-4)
        rms = np.sqrt(np.mean((MA2[:, k] - MA0[:, k]) ** 2))
        assert rms <= bar, (k, rms, bar)
    # exact shapes with their quadrant as a side site: lengths agree too
    assert np.max(np.abs(L2 - L0)) <= 1e-3
    assert plan.report["summary"]["within"] == plan.report["summary"]["pairs"] == 2


def test_exact_wrap_off_the_bar_gets_a_fitted_radius_of_its_own(tmp_path):
    """The cylinder handed to MuJoCo 30 % thinner than OpenSim's (a stand-in off the bar, as on a
    model where MuJoCo's wrapping and OpenSim's differ): the fit resizes the flexor's own copy back
    within the bar, and the shared cylinder, which the extensor does not use, keeps its radius."""
    from dataclasses import replace

    _synthetic(tmp_path / "source.osim")
    model = osim_read.read(tmp_path / "source.osim", warn=lambda s: None)
    model.simulation = {"mujoco": {"limit_solref": [0.02, 1.0]}}
    w = model.wrap_objects["cyl"]
    model.wrap_objects["cyl"] = replace(w, dimensions=np.array([0.7 * w.dimensions[0], w.dimensions[1]]))
    plan = wrapping.plan(model, reference=tmp_path / "source.osim")
    fit = plan.report["flexor"]["fit"]
    assert fit and fit["kept"] and fit["objective_after"] < fit["objective_before"]
    assert "cyl_flexor" in plan.geoms and "cyl" not in plan.geoms
    assert plan.geoms["cyl_flexor"].radius > 0.7 * 0.025 * 1.05  # grown toward OpenSim's 25 mm
    mjcf.export(model, tmp_path / "model.xml", wrap_plan=plan)
    Q = np.linspace(-1.5, 0.6, N)
    _, MA0 = _opensim(tmp_path / "source.osim", Q)
    _, MA2 = _mujoco(tmp_path / "model.xml", Q)
    bar = max(0.05 * np.max(np.abs(MA0[:, 0])), 1e-4)
    assert np.sqrt(np.mean((MA2[:, 0] - MA0[:, 0]) ** 2)) <= bar


def test_mjcf_has_wrapping_geoms_with_side_sites(exported):
    from lxml import etree

    tmp, _, _ = exported
    root = etree.parse(str(tmp / "model.xml")).getroot()
    geoms = {g.get("name"): g for g in root.iter("geom") if g.get("name") in ("cyl", "sph")}
    assert geoms["cyl"].get("type") == "cylinder" and geoms["sph"].get("type") == "sphere"
    assert all(g.get("contype") == "0" and g.get("conaffinity") == "0" for g in geoms.values())
    flexor = root.find("tendon/spatial[@name='flexor']")
    assert [e.tag for e in flexor] == ["site", "geom", "site"] and flexor[1].get("sidesite")


def test_no_wraps_no_change(exported, tmp_path):
    """A model whose muscles do not wrap: no plan is made and the outputs are the polyline ones."""
    import copy

    model = copy.deepcopy(exported[1])
    for m in model.muscles.values():
        m.wraps, m.path_wraps = [], {}
    model.wrap_objects = {}
    assert not wrapping.plan_for(model).tendons
    pipeline.prepare_writers(model)
    mjcf.export(model, tmp_path / "a.xml")
    mjcf.export(model, tmp_path / "b.xml", wrap_plan=wrapping.Plan())
    osim.export(model, tmp_path / "a.osim")
    assert (tmp_path / "a.xml").read_bytes() == (tmp_path / "b.xml").read_bytes()
    text = (tmp_path / "a.xml").read_text() + (tmp_path / "a.osim").read_text()
    assert "sidesite" not in text and "WrapObjectSet" not in text and "PathWrapSet" not in text


@pytest.fixture(scope="module")
def approximated(tmp_path_factory):
    return _export(tmp_path_factory.mktemp("wrap_approx"), "approximated")


def test_exported_osim_writes_ellipsoids_and_tori_as_the_source(approximated):
    from mbuild.engines.opensim import quiet_opensim

    tmp, _, _ = approximated
    o = quiet_opensim()
    out = []
    for f in ("source.osim", "model.osim"):
        m = o.Model(str(tmp / f))
        s = m.initSystem()
        c = m.getCoordinateSet().get("elbow_flex")
        vals = []
        for q in np.linspace(-1.5, 0.6, N):
            c.setValue(s, float(q))
            m.realizePosition(s)
            for name in ("extensor", "threader"):
                gp = m.getMuscles().get(name).getGeometryPath()
                vals += [gp.getLength(s), gp.computeMomentArm(s, c)]
        out.append(np.array(vals))
    assert np.max(np.abs(out[1] - out[0])) <= 1e-9


def test_ellipsoid_and_torus_approximated_within_the_bar(approximated):
    """A round ellipsoid has an exact stand-in among the candidates (a sphere that keeps its pole);
    a torus becomes a site at its centre, where a path through a small hole runs."""
    from lxml import etree

    tmp, _, plan = approximated
    assert plan.report["extensor"]["choices"][0]["shape"].startswith("ellipsoid as a sphere")
    assert plan.report["threader"]["choices"][0]["shape"].startswith("torus as a site")
    root = etree.parse(str(tmp / "model.xml")).getroot()
    threader = root.find("tendon/spatial[@name='threader']")
    assert [e.tag for e in threader] == ["site", "site", "site"]
    Q = np.linspace(-1.5, 0.6, N)
    from mbuild.engines.opensim import quiet_opensim

    o = quiet_opensim()
    m = o.Model(str(tmp / "source.osim"))
    s = m.initSystem()
    c = m.getCoordinateSet().get("elbow_flex")
    import mujoco

    mm = mujoco.MjModel.from_xml_path(str(tmp / "model.xml"))
    d = mujoco.MjData(mm)
    adr = mm.jnt_qposadr[mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_JOINT, "elbow_flex")]
    for name in ("extensor", "threader"):
        gp = m.getMuscles().get(name).getGeometryPath()
        tid = mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_TENDON, name)
        ref, ours = [], []
        for q in Q:
            c.setValue(s, float(q))
            m.realizePosition(s)
            ref.append(gp.computeMomentArm(s, c))
            lengths = []
            for dq in (1e-7, -1e-7):
                d.qpos[:] = mm.qpos0
                d.qpos[adr] = q + dq
                mujoco.mj_fwdPosition(mm, d)
                lengths.append(d.ten_length[tid])
            ours.append(-(lengths[0] - lengths[1]) / 2e-7)
        ref, ours = np.array(ref), np.array(ours)
        assert np.sqrt(np.mean((ours - ref) ** 2)) <= max(0.05 * np.max(np.abs(ref)), 1e-4), name


def test_mirrored_wrap_object_reflects_the_surface():
    """Points on a mirrored object's surface, on the quadrant's side, are the mirror images of the
    original's; twice mirrored is the original."""
    from scipy.spatial.transform import Rotation

    from mbuild.core.model import WrapObject

    R = Rotation.from_euler("XYZ", [0.3, -0.5, 1.1]).as_matrix()
    w = WrapObject("c", "RThigh", "WrapCylinder", np.array([0.01, -0.02, 0.003]), R, "+x", np.array([0.002, 0.01]))
    m = wrapping.mirrored(w, "c_L", "LThigh")
    assert m.quadrant == "-x" and np.isclose(np.linalg.det(m.rotation), 1.0)
    M = np.diag([-1.0, 1.0, 1.0])
    side = w.position + w.rotation @ np.array([0.002, 0.0, 0.004])  # on the +x side, off-centre along z
    image = m.position + m.rotation @ np.array([-0.002, 0.0, 0.004])  # on the mirrored object's -x side
    assert np.allclose(M @ side, image, atol=1e-15)
    back = wrapping.mirrored(m, "c", "RThigh")
    assert back.quadrant == "x" and np.allclose(back.rotation, R) and np.allclose(back.position, w.position)


def test_validation_compares_wrapped_muscles_opensim_against_mujoco(exported):
    """The build's muscle check leaves wrapped muscles out of the polyline comparison and reports
    them OpenSim beside MuJoCo."""
    from mbuild.validate import muscles

    tmp, model, _ = exported
    res = muscles.compare(model, {"osim": tmp / "model.osim", "mjcf": tmp / "model.xml"})
    assert res["pairs"] == 0  # no polyline muscle left
    assert res["wrapped"]["pairs"] == 2 and res["wrapped"]["within"] == 2


def test_combined_poses_reported_against_opensims_own_slope(exported):
    """The plan also fits and reports each pair at random combined poses (`wrap_poses.combined`), against
    OpenSim's -dL/dq there: recomputed here from the source model and the written MJCF, the plan's
    RMS must come out the same (a wrong sign, pose or row in its reference would not)."""
    tmp, model, plan = exported
    muscles = [m for m in model.muscles.values() if m.wraps]
    Q, tags, rows, *_ = wrap_poses.combined(model, muscles, wrap_poses.N_COMBINED, wrap_poses.COMBINED_SEED)
    col = model.dof_names().index("elbow_flex")
    assert set(tags) == {col}
    q = Q[:, col]
    h = 1e-6
    L_up, _ = _opensim(tmp / "source.osim", q + h)
    L_dn, _ = _opensim(tmp / "source.osim", q - h)
    r_os = -(L_up - L_dn) / (2 * h)
    _, r_mj = _mujoco(tmp / "model.xml", q)
    for k, name in enumerate(("flexor", "extensor")):
        got = plan.report[name]["pairs_combined"]["elbow_flex"]
        rms = float(np.sqrt(np.mean((r_mj[:, k] - r_os[:, k]) ** 2)))
        assert got["rms_m"] == pytest.approx(rms, rel=1e-3, abs=1e-7), (name, got, rms)
        assert got["peak_m"] == pytest.approx(float(np.max(np.abs(r_os[:, k]))), rel=1e-4)
    s = plan.report["summary"]
    assert s["pairs_combined"] == 2 and s["within_combined"] == 2 and s["combined_poses"] == wrap_poses.N_COMBINED


def test_steps_tell_a_long_way_round_from_a_wrap_engaging():
    """`_steps` along a line: a length that steps (MuJoCo's wrap going the long way round over a band of
    poses) is over JUMP_TOL; one whose moment arm changes at once (a wrap engaging, 5 cm/rad at
    once, more than any muscle here) stays under it at the lines' density."""
    s = np.linspace(0.0, 3.0, wrap_poses.N_ALONG)
    smooth = 0.3 + 0.02 * s + 0.01 * s ** 2
    kink = smooth + 0.05 * np.maximum(s - 1.0, 0.0)
    step = smooth + 0.09 * ((s > 1.3) & (s < 1.34))
    got = wrap_poses.steps(np.stack([smooth, kink, step], axis=1), wrap_poses.N_ALONG).max(axis=(0, 1))
    assert got[0] < 1e-5 and got[1] < wrap_poses.JUMP_TOL < got[2]


@CONVERSIONS
def test_arm26_wrapped_lengths_do_not_step(converted, conversion, data_root):
    """arm26's TRIlong went round its humeral-head sphere the long way for 0.04 rad of shoulder
    elevation at any elbow angle: 9 cm longer, a 0.38 m moment arm, missed by every sweep. No wrapped
    tendon of the written MJCF may step along dense shoulder lines at several elbow angles."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(converted(data_root / "opensim-models/Arm26/arm26.osim")))
    d = mujoco.MjData(m)
    sh, el = (m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in ("r_shoulder_elev", "r_elbow_flex"))
    lo, hi = m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "r_shoulder_elev")]
    geoms = (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER))
    wrapped = [t for t in range(m.ntendon)
               if any(int(m.wrap_type[m.tendon_adr[t] + k]) in geoms for k in range(m.tendon_num[t]))]
    assert wrapped
    for elbow in (0.0, 1.0, 1.5, 2.0):
        L = []
        for q in np.linspace(lo, hi, 2000):
            d.qpos[:] = m.qpos0
            d.qpos[sh], d.qpos[el] = q, elbow
            mujoco.mj_fwdPosition(m, d)
            L.append(d.ten_length[wrapped].copy())
        worst = wrap_poses.steps(np.array(L), 2000).max()
        assert worst < wrap_poses.JUMP_TOL, (elbow, worst)
    # and the conversion's report says so, with the plan's choices per wrapped muscle
    import json

    folder, _ = conversion(data_root / "opensim-models/Arm26/arm26.osim")
    wrapping = json.loads((folder / "report" / "conversion.json").read_text())["wrapping"]
    assert wrapping["summary"]["mujoco_steps"] == 0 and wrapping["TRIlong"]["mujoco_step_m"] == 0.0
    assert wrapping["summary"]["pairs_combined"] == wrapping["summary"]["pairs"] > 0
