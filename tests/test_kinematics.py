"""mbuild's kinematics on a tiny arm: against hand-composed transforms and against the three engines."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mbuild.apps import build
from mbuild.inputs import recipe
from mbuild.stages import pipeline
from mbuild.core.kinematics import Kinematics, axis_angle_matrices
from mbuild.stages import inertia
from mbuild.validate import crosssim
from mbuild.report import validation as report


def test_axis_angle_matches_scipy():
    axis = np.array([0.6, 0.0, 0.8])
    angles = np.linspace(-3, 3, 7)
    ours = axis_angle_matrices(axis, angles)
    ref = Rotation.from_rotvec(axis[None] * angles[:, None]).as_matrix()
    assert np.abs(ours - ref).max() < 1e-15


def test_forward_composes_ordered_dofs(arm, arm_data):
    model, _, _ = pipeline.load(arm, arm_data)
    kin = Kinematics(model)
    q = np.array([[0.1, -0.2, 0.3, -1.0]])
    R, p = kin.forward(q)
    hip = model.joints["Upper"]
    R_upper = hip.rotation @ Rotation.from_rotvec([0, 0, 0.1]).as_matrix() \
        @ Rotation.from_rotvec([0, -0.2, 0]).as_matrix() @ Rotation.from_rotvec([0.3, 0, 0]).as_matrix()
    i = kin.index["Upper"]
    assert np.allclose(R[0, i], R_upper, atol=1e-15)
    assert np.allclose(p[0, i], hip.position, atol=1e-15)
    j = kin.index["Lower"]
    assert np.allclose(p[0, j], hip.position + R_upper @ model.joints["Lower"].position, atol=1e-15)
    # a point on the tip moves with the chain
    pts = kin.transform_points(q, "Tip", np.array([[0.0, 0.0, 0.0]]))
    assert np.allclose(pts[0, 0], p[0, kin.index["Tip"]])


def test_batch_equals_one_by_one(arm, arm_data):
    model, _, _ = pipeline.load(arm, arm_data)
    kin = Kinematics(model)
    Q = model.random_poses(20, seed=3)
    R, p = kin.forward(Q)
    for k in (0, 7, 19):
        R1, p1 = kin.forward(Q[k])
        assert np.array_equal(R1[0], R[k]) and np.array_equal(p1[0], p[k])


def test_random_poses_inside_ranges(arm, arm_data):
    model, _, _ = pipeline.load(arm, arm_data)
    Q = model.random_poses(100, seed=1)
    lo = np.array([d.lower for d in model.dofs()])
    hi = np.array([d.upper for d in model.dofs()])
    assert np.all(Q >= lo) and np.all(Q <= hi)


@pytest.mark.parametrize("floating", [True, False])
def test_engines_agree_on_tiny_arm(arm, arm_data, tmp_path, floating):
    model, doc, _ = pipeline.load(arm, arm_data)
    model.floating = floating
    inertia.compute(model, doc["inertia"])
    files = build.export_all(model, tmp_path / "out")
    res = crosssim.compare(model, files, n_poses=20)
    for engine, e in res["engines"].items():
        tol_p, tol_r = report.TOLERANCE[engine]
        assert e["max_position_error_m"] <= tol_p, (engine, e)
        assert e["max_orientation_error_rad"] <= tol_r, (engine, e)
    assert set(res["engines"]) == {"pybullet", "mujoco", "opensim"}


def test_crosssim_detects_a_wrong_axis(arm, arm_data, tmp_path):
    """The check can fail: an export whose knee axis differs from the IR's is caught by every engine."""
    model, doc, _ = pipeline.load(arm, arm_data)
    inertia.compute(model, doc["inertia"])
    knee = model.joints["Lower"].dofs[0]
    knee.axis = np.array([0.8, 0.0, 0.6])
    files = build.export_all(model, tmp_path / "out")
    knee.axis = np.array([0.6, 0.0, 0.8])
    res = crosssim.compare(model, files, n_poses=5)
    for engine, e in res["engines"].items():
        assert e["max_position_error_m"] > 1e-4, engine
        assert e["worst_body"] == "Tip"


def test_urdf_subtrees_cover_bodies_within_link_budget(arm, arm_data, tmp_path):
    from lxml import etree

    model, doc, _ = pipeline.load(arm, arm_data)
    inertia.compute(model, doc["inertia"])
    files = build.export_all(model, tmp_path / "out")
    bodies = [b.name for b in model.bones()]
    # the arm is a chain of 5 non-base links (two interim links at the hip)
    assert len(crosssim.urdf_subtrees(files["urdf"], bodies, max_links=5)) == 1
    docs = crosssim.urdf_subtrees(files["urdf"], bodies[:3], max_links=4)
    seen = set()
    for d in docs:
        root = etree.fromstring(d)
        assert len(root.findall("joint")) <= 4
        seen |= {l.get("name") for l in root.findall("link")}
    assert set(bodies[:3]) <= seen and "Tip" not in seen
