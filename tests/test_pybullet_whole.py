"""The whole mouse in stock pybullet 3.2.7 (recipes/mouse-pybullet.yaml: DoFs welded at rest, fixed
bodies merged into their parent links, < 128 links), and the welding stage on the tiny model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import subprocess
import sys

from mbuild.inputs import recipe

from mbuild.stages import pipeline
from mbuild.core.kinematics import Kinematics

from conftest import tiny_recipe

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built(built_mouse_pybullet):
    return built_mouse_pybullet


@pytest.mark.slow
def test_whole_urdf_loads_and_every_link_state_answers(built):
    import pybullet as pb

    urdf = built / "mouse-pybullet.urdf"
    c = pb.connect(pb.DIRECT)
    try:
        uid = pb.loadURDF(str(urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        n = pb.getNumJoints(uid, physicsClientId=c)
        assert n < 128
        assert np.all(np.isfinite(pb.getBasePositionAndOrientation(uid, physicsClientId=c)[0]))
        for i in range(n):
            s = pb.getLinkState(uid, i, computeForwardKinematics=1, physicsClientId=c)
            assert all(np.all(np.isfinite(x)) for x in s)
            assert np.isfinite(pb.getJointState(uid, i, physicsClientId=c)[0])
    finally:
        pb.disconnect(c)


@pytest.mark.slow
def test_two_second_drop_settles(built):
    """The issue's check: on a plane, 2 s at 8 kHz (one internal step each), motors off, the 120 muscles at
    activation 0.01 through MuscleRuntime and LimitSprings running: every link state answers and is
    finite, the mean link speed at the end is below 0.05 m/s, and after the first 50 ms every joint
    stays within its range + 5 deg."""
    from mbuild.apps.simulate.pybullet import simulate

    r = simulate(built, 2.0, None, log=lambda *a: None)
    print("\n".join(r.lines()))
    assert r.finite and not r.warnings  # includes: every link state answered, with finite values
    assert r.seconds == pytest.approx(2.0) and r.timestep == pytest.approx(0.000125)
    assert r.extra["engine"]["numSubSteps"] == 1
    assert r.extra["activation"] == pytest.approx(0.01) and r.extra["muscles"] == 120
    assert "limit springs" in r.extra
    assert r.mean_link_speed_m_s < 0.05
    assert r.max_limit_excess_deg < 5.0
    assert r.contacts > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 3])
def test_muscle_driven_run_stays_finite(built, seed):
    """Random excitations (uniform in [0, 0.3], resampled every 50 ms) for 0.5 s: finite, in range,
    and calm at the end as in MuJoCo (0.016-0.046 m/s over seeds 0-4). Seed 3 is the one on which,
    with the muscle forces held over 1 ms, the mouse ended at 7.5 m/s and 0.95 J."""
    from mbuild.apps.simulate.pybullet import simulate

    r = simulate(built, 0.5, "random:0.3:0.05", log=lambda *a: None, seed=seed)
    print("\n".join(r.lines()))
    assert r.finite and not r.warnings
    assert r.seconds == pytest.approx(0.5)
    assert r.max_limit_excess_deg < 5.0
    assert r.mean_link_speed_m_s < 0.5 and r.kinetic_energy_J < 1e-3, r.lines()


@pytest.mark.slow
def test_vectorised_muscles_match_per_segment_forces(built):
    """MuscleRuntime (net force + torque per link, length rate from link velocities) moves the mouse as
    the per-segment forces would, and its l_mt rate is the derivative of l_mt along the joint speeds."""
    import pybullet as pb
    from mbuild.core import muscle as hill
    from mbuild.apps.runtime.pybullet_muscles import MuscleRuntime

    urdf, yml = built / "mouse-pybullet.urdf", built / "mouse-pybullet.muscles.yaml"
    out = []
    for mode in ("runtime", "segments"):
        c = pb.connect(pb.DIRECT)
        try:
            uid = pb.loadURDF(str(urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
            pb.setGravity(0, 0, 0, physicsClientId=c)
            n = pb.getNumJoints(uid, physicsClientId=c)
            lo_hi = [pb.getJointInfo(uid, i, physicsClientId=c)[8:10] for i in range(n)]
            q = np.array([0.5 * (a + b) for a, b in lo_hi])
            qd = np.random.default_rng(1).normal(size=n) * 0.5
            for i in range(n):
                pb.resetJointState(uid, i, q[i], qd[i], physicsClientId=c)
            pb.setJointMotorControlArray(uid, list(range(n)), pb.VELOCITY_CONTROL, forces=[0.0] * n,
                                         physicsClientId=c)
            m = MuscleRuntime(pb, uid, yml, c)
            m.activation[:] = 0.5
            length, rate, _ = m.lengths()
            if mode == "runtime":
                # central difference of l_mt along the joint speeds; pybullet's link orientations are
                # good to ~1e-9 rad, so h is large and the tolerance 0.1 % of the largest rate
                h, ends = 1e-3, []
                for sign in (1, -1):
                    for i in range(n):
                        pb.resetJointState(uid, i, q[i] + sign * h * qd[i], qd[i], physicsClientId=c)
                    ends.append(m.lengths()[0])
                np.testing.assert_allclose(rate, (ends[0] - ends[1]) / (2 * h), rtol=0, atol=1e-3 * np.abs(rate).max())
                for i in range(n):
                    pb.resetJointState(uid, i, q[i], qd[i], physicsClientId=c)
                F = m.step(0.5, 1e-3)
            else:
                m.activation = hill.activation_step(m.activation, 0.5, 1e-3)
                P = m.params
                F = np.maximum(hill.tendon_force(m.activation, length, rate, P["f_max"], P["l_opt"], P["l_slack"],
                                                 P["pennation"], P["v_max"]), 0.0)
                for f, p, links in zip(F, m.waypoints(), m.links):
                    for k in range(len(p) - 1):
                        u = (p[k + 1] - p[k]) / np.linalg.norm(p[k + 1] - p[k])
                        pb.applyExternalForce(uid, links[k], (f * u).tolist(), p[k].tolist(), pb.WORLD_FRAME,
                                              physicsClientId=c)
                        pb.applyExternalForce(uid, links[k + 1], (-f * u).tolist(), p[k + 1].tolist(),
                                              pb.WORLD_FRAME, physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
            out.append((F, np.array([s[1] for s in pb.getJointStates(uid, range(n), physicsClientId=c)])))
        finally:
            pb.disconnect(c)
    assert out[0][0].max() > 0.1  # the muscles pull
    np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=0, atol=1e-9)


def test_welded_joint_frames_equal_unwelded_kinematics(tmp_path):
    rest = {"Hip_rotation": 5.0, "Hip_adduction": -12.0, "Knee_flexion": -70.0}  # degrees
    full_path = tiny_recipe(tmp_path / "full", poses={"rest": rest})
    full, _, _ = pipeline.load(full_path, str(tmp_path / "full" / "data"))
    red_path = tiny_recipe(tmp_path / "red", poses={"rest": rest},
                           reduce={"weld": ["Hip_rot*", "Hip_adduction", "Knee_flexion"]})
    red, _, _ = pipeline.load(red_path, str(tmp_path / "red" / "data"))
    rep = red.reports.reduce
    assert red.dof_names() == ["Hip_flexion"] and rep["kept_dofs"] == ["Hip_flexion"]
    assert set(rep["welded_dofs"]) == {"Hip_rotation", "Hip_adduction", "Knee_flexion"}
    assert red.joints["Lower"].fixed and red.poses["rest"] == {}
    kin_f, kin_r = Kinematics(full), Kinematics(red)
    for flex in (-0.4, 0.0, 0.7):
        qf = full.pose_vector({k: math.radians(v) for k, v in rest.items()} | {"Hip_flexion": flex})
        Rf, pf = kin_f.forward(qf)
        Rr, pr = kin_r.forward(red.pose_vector({"Hip_flexion": flex}))
        for b in full.order():
            i, k = kin_f.index[b], kin_r.index[b]
            np.testing.assert_allclose(Rr[0, k], Rf[0, i], atol=1e-14)
            np.testing.assert_allclose(pr[0, k], pf[0, i], atol=1e-14)


def test_merged_urdf_frames_match_in_pybullet(tmp_path):
    """Welded bodies merged into their parent link: pybullet's frames (link frame x offset) agree."""
    from mbuild.backends import urdf
    from mbuild.stages import inertia
    from mbuild.validate import crosssim

    path = tiny_recipe(tmp_path, poses={"rest": {"Knee_flexion": -70.0}},
                       reduce={"weld": ["Knee_flexion"]}, simulation={"pybullet": {"merge_fixed": True}})
    model, doc, _ = pipeline.load(path, str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    import shutil

    (tmp_path / "meshes").mkdir()
    for b in model.bones():
        shutil.copyfile(b.mesh.path, tmp_path / "meshes" / b.mesh.filename)
    out = tmp_path / "arm.urdf"
    urdf.export(model, out)
    assert out.read_text().count("<link ") == 4  # Base, Upper's 2 interim links, Upper (+ Lower, Tip)
    frames = urdf.link_frames(model)
    assert frames["Tip"][0] == "Upper" and frames["Lower"][0] == "Upper"
    bodies = ["Base", "Upper", "Lower", "Tip"]
    Q = model.random_poses(5, seed=3)
    R, p = crosssim.pybullet_frames(out, bodies, model.dof_names(), Q, link_of=frames)
    Rm, pm = crosssim.mbuild_frames(model, bodies, Q)
    assert np.abs(p - pm).max() < 5e-8 and crosssim.rotation_angle(R, Rm).max() < 5e-6
    # the merged link carries the three bodies' mass
    total = sum(model.bodies[b].inertial.mass for b in ("Upper", "Lower", "Tip"))
    assert abs(_mass(out, "Upper") - total) < 1e-12


def _mass(urdf_path, link):
    from lxml import etree

    el = etree.parse(str(urdf_path)).getroot().find(f"link[@name='{link}']")
    return float(el.find("inertial/mass").get("value"))


def test_weld_after_kept_dof_is_refused(tmp_path):
    from mbuild.core.errors import MbuildError

    path = tiny_recipe(tmp_path, reduce={"weld": ["Hip_flexion"]})
    with pytest.raises(MbuildError, match="Hip_flexion"):
        pipeline.load(path, str(tmp_path / "data"))


def test_weld_pattern_matching_nothing_exits_2(tmp_path):
    path = tiny_recipe(tmp_path, reduce={"weld": ["Hip_*", "Nothing*"]})
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "build", str(path), "--data", str(tmp_path / "data"),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert "reduce.weld[1]" in res.stderr and "Nothing*" in res.stderr
