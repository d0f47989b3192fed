"""`mbuild convert` on OpenSim's own seven models (../shared/data/opensim-models), OpenSim and MuJoCo
as the oracles: every model converts within the time bar, its MJCF loads and simulates in MuJoCo
without a warning, and its body frames agree with OpenSim's to round-off wherever no fitted coupling
moves the body; the URDF and .osim outputs load in their engines. Bad input is exit code 2 naming the
element, with nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from conftest import CONVERSIONS

MODELS = {
    "Arm26": "arm26.osim",
    "Gait2354_Simbody": "gait2354_simbody.osim",
    "Gait2392_Simbody": "gait2392_thelen2003muscle.osim",
    "Leg6Dof9Musc": "leg6dof9musc.osim",
    "Rajagopal": "Rajagopal2016.osim",
    "Tug_of_War": "Tug_of_War_Millard.osim",
    "WristModel": "wrist.osim",
}
# s per conversion (issue 9), as CPU time of this process: the machine's two cores are shared, so
# the wall time measures the neighbours as much as the conversion (both are in the summary)
TIME_BAR = 60.0


def osim_file(data_root: Path, folder: str) -> Path:
    return data_root / "opensim-models" / folder / MODELS[folder]


def _set_pose(osim, state, model, q):
    """OpenSim at the IR pose q: every coordinate that is a DoF set, dependent ones through OpenSim's
    own coupler functions (not the fitted polynomials)."""
    import opensim

    cs = osim.getCoordinateSet()
    index = {n: i for i, n in enumerate(model.dof_names())}
    for c in cs:
        if c.getName() in index:
            c.setValue(state, float(q[index[c.getName()]]), False)
    for c in osim.getConstraintSet():
        cc = opensim.CoordinateCouplerConstraint.safeDownCast(c)
        ind = cs.get(cc.getIndependentCoordinateNames().get(0))
        value = cc.getFunction().calcValue(opensim.Vector(1, ind.getValue(state)))
        cs.get(cc.getDependentCoordinateName()).setValue(state, value, False)
    osim.realizePosition(state)


def _np(v):
    return np.array([v.get(i) for i in range(3)])


def _R(rot):
    M = rot.asMat33()
    return np.array([[M.get(i, j) for j in range(3)] for i in range(3)])


@CONVERSIONS
@pytest.mark.parametrize("folder", list(MODELS))
def test_converts_loads_and_agrees_with_opensim(conversion, data_root, folder):
    import mujoco
    import opensim

    from mbuild.inputs import osim as osim_reader
    from mbuild.inputs.choices import DEFAULT

    src = osim_file(data_root, folder)
    # the session's `mbuild convert --no-validate` (conftest), whose digest the golden test checks;
    # validation is its own test file's
    dst, done = conversion(src)
    seconds = done["cpu_s"]
    assert seconds <= TIME_BAR, f"{folder} took {seconds:.1f} s of CPU"
    stem = src.stem
    for name in (f"{stem}.xml", f"{stem}.urdf", f"{stem}.osim", "recipe.yaml", "report/conversion.json"):
        assert (dst / name).is_file(), name
    mj = mujoco.MjModel.from_xml_path(str(dst / f"{stem}.xml"))
    md = mujoco.MjData(mj)
    # OpenSim's names carried over: bodies, coordinates (as joints), muscles (as actuators)
    osim = opensim.Model(str(src))
    state = osim.initSystem()
    for b in osim.getBodySet():
        assert mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, b.getName()) >= 0, b.getName()
    for m in osim.getMuscles():
        assert mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, m.getName()) >= 0, m.getName()
    assert np.allclose(mj.opt.gravity, _np(osim.getGravity()), atol=0)
    # limits that act: a finite time constant (MuJoCo's default where the model states no stiffness)
    assert np.all(np.isfinite(mj.jnt_solref)) and np.all(mj.jnt_solref[:, 0] > 0)
    # a short simulation from the default pose: no MuJoCo warning
    mujoco.mj_resetDataKeyframe(mj, md, 0)
    mujoco.mj_forward(mj, md)
    for _ in range(300):
        mujoco.mj_step(mj, md)
    warned = {mujoco.mjtWarning(i).name: md.warning[i].number for i in range(len(md.warning)) if md.warning[i].number}
    assert not warned, warned
    # frames at random poses, against OpenSim (the reader's IR: the conditional points' fit, which
    # moves no bone, is not run a second time)
    model, _ = osim_reader.read(src, warn=lambda s: None)
    fitted = {c.dof for c in model.couplings.values() if c.fit_max > 0}
    moved_by_fit = {j.child for j in model.joints.values() if fitted & {d.name for d in j.dofs}}
    exact = [b.getName() for b in osim.getBodySet()
             if not moved_by_fit & set(model.ancestors(b.getName()))]
    rng = np.random.default_rng(0)
    free = [d for d in model.dofs() if d.name not in model.couplings]
    index = {n: i for i, n in enumerate(model.dof_names())}
    worst = 0.0
    for _ in range(5):
        q = np.zeros(len(index))
        for d in free:
            q[index[d.name]] = rng.uniform(d.lower, d.upper)
        q = model.apply_couplings(q)
        _set_pose(osim, state, model, q)
        for name, k in index.items():
            j = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j >= 0:  # a joint whose DoFs are all held (locked) is written fixed: no joint
                md.qpos[mj.jnt_qposadr[j]] = q[k]
        mujoco.mj_kinematics(mj, md)
        for b in exact:
            X = osim.getBodySet().get(b).getTransformInGround(state)
            i = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, b)
            worst = max(worst, np.abs(md.xpos[i] - _np(X.p())).max(),
                        np.abs(md.xmat[i].reshape(3, 3) - _R(X.R())).max())
    assert exact and worst <= 1e-9, f"{folder}: frames off by {worst:.3g}"
    # the .osim output loads in OpenSim with every body (and the path points' carriers); the URDF in pybullet
    back = opensim.Model(str(dst / f"{stem}.osim"))
    back.initSystem()
    # the same carriers as the MJCF's (its bodies beyond OpenSim's: the path points' carriers)
    ours = {b.getName() for b in osim.getBodySet()}
    carriers = {mj.body(i).name for i in range(1, mj.nbody)} - ours
    assert all(mj.body(c).mass[0] == pytest.approx(DEFAULT.min_mass) for c in carriers), "a carrier is massless"
    assert {b.getName() for b in back.getBodySet()} == ours | carriers
    import pybullet

    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.loadURDF(str(dst / f"{stem}.urdf"), physicsClientId=client)
    finally:
        pybullet.disconnect(client)


def _cli(capsys, *args):
    from mbuild.cli import main

    with pytest.raises(SystemExit) as e:
        main([str(a) for a in args])
    cap = capsys.readouterr()
    return e.value.code, cap.out, cap.err


def test_unsupported_joint_is_named(data_root, tmp_path, capsys):
    doc = etree.parse(str(osim_file(data_root, "Arm26")))
    joint = doc.getroot().find(".//JointSet/objects/CustomJoint[@name='r_elbow']")
    joint.tag = "EllipsoidJoint"
    bad = tmp_path / "Geometry_free.osim"
    doc.write(str(bad))
    code, out, err = _cli(capsys, "convert", bad, "--out", tmp_path / "out")
    assert code == 2, err
    assert "/OpenSimDocument/Model[@name='arm26']/JointSet" in err
    assert "/objects/EllipsoidJoint[@name='r_elbow']: joint type EllipsoidJoint is not supported" in err
    assert "supported: CustomJoint" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_not_xml_and_missing(tmp_path, capsys):
    bad = tmp_path / "model.osim"
    bad.write_bytes(b"\x00\x01 not xml")
    code, _, err = _cli(capsys, "convert", bad, "--out", tmp_path / "out")
    assert code == 2 and "not an XML document" in err and "Traceback" not in err
    code, _, err = _cli(capsys, "convert", tmp_path / "none.osim", "--out", tmp_path / "out")
    assert code == 2 and "file not found" in err
    assert not (tmp_path / "out").exists()


V3 = """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="30000">
  <Model name="pendulum3">
    <gravity>0 -9.80665 0</gravity>
    <BodySet><objects>
      <Body name="ground"><mass>0</mass><mass_center>0 0 0</mass_center>
        <inertia_xx>0</inertia_xx><inertia_yy>0</inertia_yy><inertia_zz>0</inertia_zz>
        <inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz><inertia_yz>0</inertia_yz><Joint/></Body>
      <Body name="link"><mass>1.5</mass><mass_center>0 -0.2 0</mass_center>
        <inertia_xx>0.02</inertia_xx><inertia_yy>0.01</inertia_yy><inertia_zz>0.02</inertia_zz>
        <inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz><inertia_yz>0</inertia_yz>
        <Joint><PinJoint name="pin">
          <parent_body>ground</parent_body>
          <location_in_parent>0.1 0.5 0</location_in_parent><orientation_in_parent>0 0 0.3</orientation_in_parent>
          <location>0 0.05 0.01</location><orientation>0.2 0 0</orientation>
          <CoordinateSet><objects><Coordinate name="swing"><range>-1.5 1.5</range></Coordinate></objects></CoordinateSet>
        </PinJoint></Joint>
      </Body>
    </objects></BodySet>
  </Model>
</OpenSimDocument>
"""


def test_opensim3_file_is_upgraded(tmp_path):
    """A 3.x document (joints inside bodies, location_in_parent): OpenSim upgrades it on load, and the
    converted MJCF, child offset included, moves as OpenSim does."""
    import mujoco
    import opensim

    from mbuild.apps.convert import convert

    src = tmp_path / "pendulum3.osim"
    src.write_text(V3)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    mj = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "pendulum3.xml"))
    md = mujoco.MjData(mj)
    osim = opensim.Model(str(src))
    state = osim.initSystem()
    for q in (-1.2, 0.0, 0.7):
        osim.getCoordinateSet().get("swing").setValue(state, q, False)
        osim.realizePosition(state)
        md.qpos[0] = q
        mujoco.mj_kinematics(mj, md)
        X = osim.getBodySet().get("link").getTransformInGround(state)
        i = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "link")
        assert np.abs(md.xpos[i] - _np(X.p())).max() <= 1e-12
        assert np.abs(md.xmat[i].reshape(3, 3) - _R(X.R())).max() <= 1e-12


def test_import_osim_writes_the_recipe_alone(data_root, tmp_path, capsys):
    import yaml

    out = tmp_path / "leg.yaml"
    code, stdout, err = _cli(capsys, "import", "osim", osim_file(data_root, "Leg6Dof9Musc"), "--out", out)
    assert code == 0, err
    rec = yaml.safe_load(out.read_text())
    assert rec["schema"] == "mbuild-osim-conversion/1"
    # the knee's spline-driven translations and the patella's coupler, each with its fit error
    driven = {c["dof"]: c for c in rec["found"]["couplings"]}
    assert driven["knee_r_translation1"]["driver"] == "knee_angle_r"
    assert 0 < driven["knee_r_translation1"]["fit_max"] < 1e-3
    assert rec["found"]["dependent_coordinates"]["knee_angle_pat_r"].startswith("no joint of its own")
    assert list(tmp_path.iterdir()) == [out]


def _broken(data_root, tmp_path, old, new, count=1):
    """Arm26 with one hand edit (its meshes beside it, as in the distribution)."""
    text = osim_file(data_root, "Arm26").read_text()
    assert old in text, old
    bad = tmp_path / "arm26.osim"
    bad.write_text(text.replace(old, new, count))
    (tmp_path / "Geometry").symlink_to(osim_file(data_root, "Arm26").parent / "Geometry")
    return bad


# hand-broken copies of Arm26: (old, new, the element path named, the message's words)
BROKEN = {
    "nan": ("<location>-0.053650000000000003 -0.013729999999999999 0.14723</location>",
            "<location>nan -0.013729999999999999 0.14723</location>",
            "PathPoint[@name='TRIlong-P1']/location", "'nan -0.013729999999999999 0.14723' is not a finite number"),
    "infinite radius": ("<radius>0.016</radius>", "<radius>inf</radius>", "/radius", "is not a finite number"),
    "reversed range": ("<range>-1.5707963300000001 3.1415926500000002</range>",
                       "<range>3.1415926500000002 -1.5707963300000001</range>",
                       "Coordinate[@name='r_shoulder_elev']/range", "the minimum exceeds the maximum"),
    "unknown type": ("<Thelen2003Muscle name=\"TRIlong\">", "<FooMuscle name=\"TRIlong\">",
                     "ForceSet[@name='forceset']/objects/FooMuscle[@name='TRIlong']",
                     "FooMuscle is not a type OpenSim knows"),
    "truncated": ("</OpenSimDocument>", "", "", "not an XML document"),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_hand_broken_model_is_named(case, data_root, tmp_path, capsys):
    old, new, where, words = BROKEN[case]
    bad = _broken(data_root, tmp_path, old, new)
    if case == "unknown type":  # its closing tag too
        bad.write_text(bad.read_text().replace("</Thelen2003Muscle>", "</FooMuscle>", 1))
    code, out, err = _cli(capsys, "convert", bad, "--out", tmp_path / "out")
    assert code == 2, err
    assert f"error: {bad}: " in err and where in err and words in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".out*"))


def test_opensim3_unsupported_joint_is_named(tmp_path, capsys):
    bad = tmp_path / "pendulum3.osim"
    bad.write_text(V3.replace("<PinJoint name=\"pin\">", "<EllipsoidJoint name=\"pin\">")
                   .replace("</PinJoint>", "</EllipsoidJoint>"))
    code, _, err = _cli(capsys, "convert", bad, "--out", tmp_path / "out")
    assert code == 2 and "Body[@name='link']/Joint/EllipsoidJoint[@name='pin']: joint type EllipsoidJoint is " \
                          "not supported; supported: CustomJoint" in err, err
    assert not (tmp_path / "out").exists()


def test_missing_mesh_is_a_warning_recorded_in_the_recipe(data_root, tmp_path, capsys):
    """OpenSim loads a model whose mesh files are missing (it draws nothing): so does the converter,
    naming each missing file and recording it in the recipe (`found.missing_meshes`)."""
    import yaml

    bad = tmp_path / "arm26.osim"
    bad.write_bytes(osim_file(data_root, "Arm26").read_bytes())
    code, _, err = _cli(capsys, "import", "osim", bad, "--out", tmp_path / "recipe.yaml")
    assert code == 0, err
    assert f"warning: {bad}: body r_humerus: mesh file arm_r_humerus.vtp not found (looked in {tmp_path}" in err
    missing = yaml.safe_load((tmp_path / "recipe.yaml").read_text())["found"]["missing_meshes"]
    assert "r_humerus: arm_r_humerus.vtp" in missing and len(missing) == err.count("warning:")


@pytest.mark.slow
def test_a_rodent_model_converts(data_root, tmp_path):
    """Charles et al.'s mouse hindlimb (not one of OpenSim's distribution models): its foot's inertia
    matrix is not positive definite (products larger than the moments), which MuJoCo refuses; the
    conversion repairs it, says so in the recipe, and the MJCF simulates without a warning with its
    moment arms within the bar against OpenSim (22 wrap objects: ellipsoids, cylinders, spheres)."""
    import mujoco
    import yaml

    from mbuild.apps.convert import convert

    src = data_root / "charles-hindlimb" / "charles_hindlimb.osim"
    convert(src, tmp_path / "out", to=("mjcf", "recipe"), validate=True, warn=lambda s: None)
    found = yaml.safe_load((tmp_path / "out" / "recipe.yaml").read_text())["found"]
    assert found["unphysical_inertia"] == ["Foot_r"]
    mj = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "charles_hindlimb.xml"))
    foot = mj.body_inertia[mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "Foot_r")]
    a, b, c = np.sort(foot)
    assert a > 0 and a + b >= c
    md = mujoco.MjData(mj)
    for _ in range(300):
        mujoco.mj_step(mj, md)
    assert not any(md.warning[i].number for i in range(len(md.warning)))
    counts = json.loads((tmp_path / "out" / "report" / "validation.json").read_text())["counts"]
    assert counts["pairs"] > 80 and counts["pairs_within_bar"] >= 0.95 * counts["pairs"], counts
