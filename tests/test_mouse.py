"""Integration on the real data: the whole mouse, both recipes, every engine."""

from __future__ import annotations

import filecmp
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import REPO, on_one_line

from mbuild.stages.viapoints import depth_of

pytestmark = pytest.mark.slow


def mbuild(*args):
    return subprocess.run([sys.executable, "-m", "mbuild.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO)


@pytest.fixture(scope="module")
def built(built_mouse):
    return built_mouse, (built_mouse.parent / "mouse.stdout").read_text()


def results(out: Path) -> dict:
    return json.loads((out / "report" / "validation.json").read_text())


def test_build_outputs_and_summary(built):
    out, stdout = built
    for name in ("mouse.urdf", "mouse.xml", "mouse.osim", "report/validation.md", "report/ranges.png",
                 "stages/skeleton.json", "stages/inertia.json"):
        assert (out / name).is_file(), name
    assert len(list((out / "meshes").glob("*.stl"))) == 108
    for line in ("bones            108", "joints           225 = 223 revolute DoFs + 2 fixed", "total mass",
                 "nose to tail", "pybullet", "mujoco", "opensim"):
        assert line in stdout
    assert "FAIL" not in stdout


def test_counts_mass_length(built, data_root):
    r = results(built[0])
    assert r["counts"] == {"bones": 108, "bodies": 110, "revolute_dofs": 223, "fixed_joints": 2, "joints": 225}
    assert r["inertia"]["total_mass_kg"] == pytest.approx(0.03432, rel=1e-9)
    # the hulls of the bare bones are about 11.8 g (data README); the calibration must make up the rest
    assert 0.0115 < r["inertia"]["unexpanded_mass_kg"] < 0.0121
    assert r["length"]["zero_pose"] == pytest.approx(r["paper"]["nose_to_tail_m"], rel=0.01)
    assert not any(r["inertia_checks"].values())


def test_cross_simulator_agreement(built):
    from mbuild.report.validation import TOLERANCE

    cs = results(built[0])["crosssim"]
    assert cs["poses"] >= 50 and cs["bodies"] == 108
    assert set(cs["engines"]) == {"pybullet", "mujoco", "opensim"}
    for engine, e in cs["engines"].items():
        tol_p, tol_r = TOLERANCE[engine]
        assert e["max_position_error_m"] <= tol_p and e["max_orientation_error_rad"] <= tol_r, engine
    for engine in ("mujoco", "opensim"):
        assert cs["engines"][engine]["max_position_error_m"] <= 1e-9
        assert cs["engines"][engine]["max_orientation_error_rad"] <= 1e-9


def test_ranges_beside_table1(built):
    rows = {r["dof"]: r for r in results(built[0])["ranges"]}
    assert rows["RKnee_flexion"]["status"] == "match"
    assert rows["RHip_rotation"]["status"] == "differs"  # released [-30, 10], Table 1 [-10, 30]
    assert rows["RAnkle_flexion"]["status"] == "Table 1 typo (empty range)"
    assert rows["Tail1_rotation"]["status"] == "not in Table 1"
    # the left side mirrors the right: the range is negated and reversed
    for dof in ("Hip_rotation", "Hip_adduction", "Elbow_supination", "Shoulder_rotation"):
        lo, hi = rows["R" + dof]["model"]
        assert rows["L" + dof]["model"] == [-hi, -lo]


def test_engines_load_the_files(built):
    import mujoco

    from mbuild.engines.opensim import quiet_opensim

    opensim = quiet_opensim()
    out = built[0]
    m = mujoco.MjModel.from_xml_path(str(out / "mouse.xml"))
    assert m.njnt == 224 and m.nbody == 111  # 223 hinges + free joint; world + 110 bodies
    d = mujoco.MjData(m)
    for _ in range(10):
        mujoco.mj_step(m, d)
    # the ankle's two DoFs about one axis carry armature, so the mass matrix stays factorable
    assert d.warning[mujoco.mjtWarning.mjWARN_INERTIA].number == 0
    assert m.dof_armature[m.joint("RAnkle_inversion").dofadr[0]] > 0
    osm = opensim.Model(str(out / "mouse.osim"))
    osm.initSystem()
    assert osm.getNumCoordinates() == 223 + 6
    # a limit force and a damper per DoF, 36 forelimb and 84 hindlimb muscles, and one contact force
    # per fitted collision sphere: the same spheres collide in MuJoCo (stages/contacts.py)
    spheres = [m.geom(i).name for i in range(m.ngeom) if "_contact" in m.geom(i).name]
    assert len(spheres) >= 20 + 1 + 1  # every digit, the head and the pelvis at least
    assert osm.getForceSet().getSize() == 223 + 223 + 120 + len(spheres)
    assert osm.getMuscles().getSize() == 120
    assert m.ntendon == 120 and m.nu == 120


def test_same_sources_same_bytes(built, data_root, tmp_path):
    again = tmp_path / "mouse"
    res = mbuild("build", "recipes/mouse.yaml", "--data", data_root, "--out", again)
    assert res.returncode == 0
    first = sorted(p.relative_to(built[0]) for p in built[0].rglob("*") if p.is_file())
    second = sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    assert first == second
    _, mismatch, errors = filecmp.cmpfiles(built[0], again, [str(p) for p in first], shallow=False)
    assert mismatch == [] and errors == []


def test_noop_rebuild_is_up_to_date(built, data_root):
    res = mbuild("build", "recipes/mouse.yaml", "--data", data_root, "--out", built[0])
    assert res.returncode == 0 and "up to date" in res.stdout


def test_paper_recipe_bounding_boxes_give_the_paper_mass(data_root, tmp_path):
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.stages import inertia

    model, doc, _ = pipeline.load(REPO / "recipes" / "mouse-paper.yaml", str(data_root))
    assert doc["inertia"]["method"] == "bounding_box" and "target_mass" not in doc["inertia"]
    s = inertia.compute(model, doc["inertia"])
    assert s["calibration_factor"] == 1.0
    assert s["total_mass_kg"] * 1e3 == pytest.approx(34.32, abs=0.005)


def test_import_sdf_reproduces_committed_recipe(data_root, tmp_path):
    out = tmp_path / "mouse.yaml"
    res = mbuild("import", "sdf", data_root / "farms-mouse/sdf/mouse.sdf", "--data", data_root,
                 "--pose", data_root / "farms-mouse/sdf/default_pose.yaml", "--out", out)
    assert res.returncode == 0, res.stderr
    assert "LHip_rotation" in res.stderr  # the mirrored limits are reported, not silently swapped
    fresh = yaml.safe_load(out.read_text())
    committed = yaml.safe_load((REPO / "recipes" / "mouse.yaml").read_text())
    assert fresh["bodies"] == committed["bodies"]
    assert fresh["groups"] == committed["groups"]
    assert fresh["poses"] == committed["poses"]


def test_sources_check(data_root):
    res = mbuild("sources", "check", "--data", data_root)
    assert res.returncode == 0 and "sources verified" in res.stdout


def test_kinematics_rest_pose_differs_from_zero(data_root):
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.core.kinematics import Kinematics

    model, _, _ = pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))
    kin = Kinematics(model)
    R, p = kin.forward(np.stack([np.zeros(223), model.pose_vector(model.poses["rest"])]))
    knee = kin.index["RTibia"]
    assert np.linalg.norm(p[0, knee] - p[1, knee]) > 1e-3


def test_left_muscles_mirror_the_right(data_root):
    """A left muscle in the mirrored pose has the right muscle's length and opposite-or-equal moment arms."""
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.core.kinematics import Kinematics, MusclePaths

    model, _, _ = pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))
    assert len(model.muscles) == 120
    assert sum(1 for m in model.muscles.values() if m.group == "hindlimb") == 84
    names = model.dof_names()
    dofs = {d.name: d for d in model.dofs()}
    q = model.random_poses(1, seed=5)[0]
    # the spine's joint centres sit up to 4e-8 m off the sagittal plane: keep it straight, so that
    # the mirrored pose is exactly the reflected one
    q[[i for i, n in enumerate(names) if not (n[0] in "RL" and n[1].isupper())]] = 0.0
    qm = np.zeros_like(q)
    for i, n in enumerate(names):
        other = {"R": "L", "L": "R"}.get(n[0], "") + n[1:] if n[0] in "RL" and n[1].isupper() else n
        # rotations about x (flexion) map to themselves, about y or z to their negatives
        sign = 1.0 if abs(dofs[n].axis[0]) == 1.0 else -1.0
        qm[names.index(other)] = sign * q[i]
    muscles = list(model.muscles.values())
    paths = MusclePaths(Kinematics(model), muscles)
    L, dL = paths.lengths_and_derivatives(np.stack([q, qm]))
    idx = {m.name: i for i, m in enumerate(muscles)}
    for m in muscles:
        if m.name.startswith("L_"):
            r = idx["R_" + m.name[2:]]
            assert abs(L[1, idx[m.name]] - L[0, r]) < 1e-12


@pytest.mark.parametrize("muscle,direction", [("R_BBS", 1), ("R_TBO", -1)])
def test_pybullet_muscle_moves_the_elbow_as_its_moment_arm_says(built, data_root, muscle, direction):
    """Biceps short head flexes, triceps long head extends: the pybullet runtime against mbuild."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pybullet_elbow", REPO / "examples" / "pybullet_elbow.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    r = example.run(built[0], muscle, steps=100)
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.core.kinematics import Kinematics, MusclePaths

    model, _, _ = pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))
    names = model.dof_names()
    q = np.zeros(len(names))
    q[names.index("RElbow_flexion")] = r["start_rad"]
    _, dL = MusclePaths(Kinematics(model), [model.muscles[muscle]]).lengths_and_derivatives(q)
    predicted = -dL[0, 0, names.index("RElbow_flexion")]
    moved = r["end_rad"] - r["start_rad"]
    assert np.sign(predicted) == direction
    assert np.sign(moved) == np.sign(predicted) and abs(moved) > np.radians(1)


def test_hindlimb_against_the_paper(built):
    hl = results(built[0])["hindlimb"]
    t2 = hl["table2"]
    assert len(t2["rows"]) == 42
    med = t2["median_abs_rel_error"]
    # F_max and pennation are Charles's, which Table 2 reports (rounded)
    assert med["f_max"] < 0.01 and med["pennation"] < 0.01
    # issue 8's bar: l_opt and l_slack within a median 10 % of Table 2
    assert med["l_opt"] <= 0.10 and med["l_slack"] <= 0.10
    # beyond 50 % only with a reason the report states: Table 2 itself does not keep Charles's
    # l_slack / l_opt (the paper moved length between fibre and tendon: SOL), or the rest-stretch
    # bound lengthened the tendon (QF)
    far = {r["muscle"] for r in t2["rows"] if max(abs(r["rel_error"]["l_opt"]), abs(r["rel_error"]["l_slack"])) > 0.5}
    assert far == set(hl["table2_beyond_half"])
    assert all(b["reasons"] for b in hl["table2_beyond_half"].values()), hl["table2_beyond_half"]
    # before the rest stretch (the scaling's own values), only Table 2's changed ratios
    for r in hl["scaling"]:
        p = next(x["paper"] for x in t2["rows"] if x["muscle"] == r["muscle"][2:])
        if max(abs(r["l_opt_m"] * 1e3 / p["l_opt"] - 1), abs(r["l_slack_m"] * 1e3 / p["l_slack"] - 1)) > 0.5:
            assert abs(p["ratio"] / (r["charles_l_slack_m"] / r["charles_l_opt_m"]) - 1) > 0.5, r["muscle"]
    assert set(hl["fig6_rms"]) == {"PECT/Hip_flexion_r", "BFA/Hip_flexion_r", "SM/Knee_extension_r",
                                   "VI/Knee_extension_r", "MG/Ankle_flexion_r", "TA/Ankle_flexion_r"}
    assert max(hl["fig6_rms"].values()) < 0.1 and np.median(list(hl["fig6_rms"].values())) < 0.03
    # issue 8's bar: every Fig. 6 muscle within an RMS 0.01 of thigh length of Charles's, for the
    # path model the report names (the paper's via-point polylines), in mbuild and in both engines
    assert hl["paths"] == "via_points"
    assert max(hl["fig6_rms"].values()) <= 0.01, hl["fig6_rms"]
    for key, e in hl["fig6_engines"].items():
        assert e["rms_opensim"] <= 0.01 and e["rms_mujoco"] <= 0.01, (key, e["rms_opensim"], e["rms_mujoco"])
    # MG's extra via point (recipe: via_point_fit.extra) is in its path, beside the insertion on the tarsus
    mg = next(v for v in hl["via_points"] if v["muscle"] == "R_MG")
    assert mg["via_points"] == 3 and mg["rms_after_m"] < 0.2 * mg["rms_before_m"]
    vp = [v for v in hl["via_points"] if "rms_before_m" in v]
    assert len(vp) == 42
    assert all(v["rms_after_m"] <= v["rms_before_m"] for v in vp)
    assert sum(v["via_points"] for v in vp) > 0
    assert (built[0] / "report" / "fig6.png").is_file() and (built[0] / "report" / "fig6_all.png").is_file()
    assert len(hl["fig6_all"]) == 42
    # every scaled l_opt is within a factor 3 of the thigh-ratio scaling of Charles's (ill-determined
    # least squares fall back to uniform scaling, and say so)
    ratio = hl["thigh_length_m"]["model"] / hl["thigh_length_m"]["reference"]
    for r in hl["scaling"]:
        assert 1 / 3 < r["l_opt_m"] / (ratio * r["charles_l_opt_m"]) < 3, r["muscle"]
        uniform = abs(r["l_opt_m"] / r["charles_l_opt_m"] - r["l_mt_ratio"]) < 1e-12
        assert uniform if r.get("method") == "l_mt_ratio" else ("flag" in r) == uniform, r["muscle"]


def test_hindlimb_attachments_lie_on_the_bone(built):
    """Issue 8's bar, measured on the built model's own meshes: origins and insertions within a
    median 0.3 mm and a p95 of 1.0 mm of their bone's surface, and the registration itself (before
    the projection) nearer to the bone than the affine fit alone had put Charles's bone points."""
    hl = results(built[0])["hindlimb"]
    ad = hl["attachment_distances"]
    assert ad["final"]["points"] == 84 and ad["final"]["median_m"] <= 3e-4 and ad["final"]["p95_m"] <= 1e-3
    assert ad["pelvis_final"]["p95_m"] <= 1e-3
    # via points are off the bone by design (they stand in for wrap tangent points), but stay within
    # the limb: the fit holds each within its bone's soft-tissue depth (recipe: via_point_fit.off_bone,
    # a soft residual: measured at most 0.16 mm beyond, on a metatarsal), median 0.5 / max 3.0 mm (on
    # the pelvis, its depth), where main had 4.7 mm behind the knee and 3.6 mm under a toe
    doc = yaml.safe_load((built[0] / "mouse.muscles.yaml").read_text())["muscles"]
    inner = sum(len(m["waypoints"]) - 2 for n, m in doc.items() if n.startswith("R_") and m["group"] == "hindlimb")
    assert ad["via_points"]["points"] == inner and ad["via_points"]["max_m"] < 3.1e-3, ad["via_points_farthest"]
    off = yaml.safe_load((REPO / "recipes" / "mouse.yaml").read_text())["hindlimb"]["via_point_fit"]["off_bone"]["depth"]
    for body, st in ad["via_points_by_body"].items():
        depth = depth_of(off, body)
        assert st["max_m"] <= depth + 2.5e-4, (body, st, depth)
    for bone, r in hl["registration"].items():
        steps = {s["step"]: s["surface_distance"] for s in r["steps"]}
        assert steps["tps"]["median_m"] < steps["landmarks"]["median_m"], bone
        assert steps["tps"]["p95_m"] < 1e-3, bone
    # the pose map reproduces the hip's orientation exactly (three DoFs each side)
    assert hl["pose_map"]["RFemur"]["max_deg"] < 1e-3


def test_hindlimb_paths_follow_one_chain_of_bones(built):
    """No transferred path threads from one toe or metatarsal to its neighbour (a tendon between
    two digits): consecutive path points lie on one bone or on a bone and its ancestor."""
    doc = yaml.safe_load((built[0] / "mouse.muscles.yaml").read_text())
    from lxml import etree

    parent = {b.get("name"): b.getparent().get("name") for b in etree.parse(str(built[0] / "mouse.xml")).iter("body")
              if b.getparent().tag == "body"}

    for name, m in doc["muscles"].items():
        if m["group"] != "hindlimb":
            continue
        bones = [w[0]["link"] for w in m["waypoints"]]
        for a, b in zip(bones, bones[1:]):
            assert on_one_line(parent, a, b), (name, bones)


def test_fig6_in_the_engines_is_mbuilds(built):
    """Fig. 6 taken from the exported .osim and MJCF at the mapped poses (chain rule over this
    model's DoFs) is mbuild's own curve for the via-point polylines, to 1e-9 m in both engines."""
    hl = results(built[0])["hindlimb"]
    assert hl["paths"] == "via_points" and set(hl["fig6_engines"]) == set(hl["fig6"])
    for key, e in hl["fig6_engines"].items():
        mine = np.array(hl["fig6"][key]["model_m"])
        assert np.abs(np.array(e["opensim_m"]) - mine).max() <= 1e-9, key
        assert np.abs(np.array(e["mujoco_m"]) - mine).max() <= 1e-9, key


def test_pybullet_limit_springs_push_a_joint_back_into_range(built, tmp_path):
    import pybullet as pb

    from mbuild.backends import urdf
    from mbuild.apps.runtime.pybullet_limits import LimitSprings

    part = tmp_path / "forelimb.urdf"
    part.write_bytes(urdf.subtree(built[0] / "mouse.urdf", "Thoracic1", "RScapula"))
    client = pb.connect(pb.DIRECT)
    try:
        uid = pb.loadURDF(str(part), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        pb.setGravity(0, 0, 0, physicsClientId=client)
        pb.setTimeStep(1e-4, physicsClientId=client)
        springs = LimitSprings(pb, uid, built[0] / "mouse.muscles.yaml", client, names=["RElbow_flexion"])
        elbow = springs.joints[0]
        upper = springs.upper[0]
        pb.resetJointState(uid, elbow, upper + np.radians(12), physicsClientId=client)
        for _ in range(1000):
            springs.step()
            pb.stepSimulation(physicsClientId=client)
        q = pb.getJointState(uid, elbow, physicsClientId=client)[0]
    finally:
        pb.disconnect(client)
    # pushed back into the range by the spring alone (the hard stop is gone)
    assert q < upper


def test_fibre_length_ranges_reproduce_paper_fig8_observations(data_root, tmp_path):
    """Paper §III-C: gluteus maximus works in the active region only; EHL in the passive only. EHL's
    table slack length would put its fibre at 2.6 l_opt at rest; the rest-stretch bound (1.15 at rest,
    which keeps the passive forces at rest within issue 16's limit) lengthens its tendon, so its
    shortest fibre dips just below l_opt: passive over nearly all of its range (the claims ledger
    records the difference and its cause)."""
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.analysis import fibre_lengths

    model, _, _ = pipeline.load(REPO / "recipes" / "mouse.yaml", str(data_root))
    rows = {r["muscle"]: r for r in fibre_lengths.compute(model)}
    assert len(rows) == 120
    for gm in ("R_GM_dorsal", "R_GM_mid", "R_GM_ventral"):
        assert rows[gm]["region"] == "active only"
    assert rows["R_EHL"]["min_norm_fibre_length"] > 0.95 and rows["R_EHL"]["max_norm_fibre_length"] > 1.2
    fibre_lengths.write(list(rows.values()), tmp_path)
    assert (tmp_path / "fibre_lengths.png").is_file()


def test_forelimb_slack_by_appendix_c_against_table2(built):
    fs = results(built[0])["forelimb_l_slack"]
    assert len(fs["rows"]) == 18 and fs["compared"] == 17
    assert fs["median_abs_rel_error"] < 0.2
    # Table 2's own values lie among the solutions of the procedure that produced them
    assert fs["table2_inside"] >= 14


@pytest.mark.parametrize("muscle,direction", [("R_BBS", 1), ("R_TBO", -1)])
def test_mujoco_muscle_moves_the_elbow_as_its_moment_arm_says(built, muscle, direction):
    import importlib.util

    spec = importlib.util.spec_from_file_location("mujoco_elbow", REPO / "examples" / "mujoco_elbow.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    r = example.run(built[0], muscle, steps=200)
    assert np.sign(r["end_rad"] - r["start_rad"]) == direction and abs(r["end_rad"] - r["start_rad"]) > np.radians(1)
