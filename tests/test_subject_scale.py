"""Recipe key `scale:` (a subject's own size, written by mbuild track): meshes, joint positions and
mass by volume, checked on the built MJCF with MuJoCo; the factors from keypoint distances."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mbuild.apps import track_scale
from mbuild.cli import main
from mbuild.engines.mujoco_markers import MarkerModel
from mbuild.inputs import keypoints as kpio

from conftest import REPO, tiny_recipe


def _build(capsys, recipe, data, out):
    with pytest.raises(SystemExit) as e:
        main(["build", str(recipe), "--data", str(data), "--out", str(out), "--poses", "2"])
    err = capsys.readouterr().err
    return e.value.code, err


def test_scale_meshes_joints_mass(tmp_path, capsys):
    base = tiny_recipe(tmp_path)
    scaled = tiny_recipe(tmp_path / "s", scale={"groups": {"hindlimb": 1.3}, "bones": {"Tip": 0.5}})
    for r, d, o in ((base, tmp_path / "data", tmp_path / "b"), (scaled, tmp_path / "s" / "data", tmp_path / "sb")):
        code, err = _build(capsys, r, d, o)
        assert code == 0, err
    m0 = mujoco.MjModel.from_xml_path(str(tmp_path / "b" / "arm.xml"))
    m1 = mujoco.MjModel.from_xml_path(str(tmp_path / "sb" / "arm.xml"))
    f = {"Base": 1.0, "Upper": 1.3, "Lower": 1.3, "Tip": 0.5}
    parent = {"Upper": "Base", "Lower": "Upper", "Tip": "Lower"}
    for b, s in f.items():
        i0, i1 = m0.body(b).id, m1.body(b).id
        if b in parent:  # the joint sits on the parent bone: its position scales with the parent
            np.testing.assert_allclose(m1.body_pos[i1], m0.body_pos[i0] * f[parent[b]], rtol=1e-9, atol=1e-12)
        assert m1.body_mass[i1] == pytest.approx(m0.body_mass[i0] * s ** 3, rel=1e-6)  # mass follows the volume
        g0 = [g for g in range(m0.ngeom) if m0.geom_bodyid[g] == i0 and m0.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
        g1 = [g for g in range(m1.ngeom) if m1.geom_bodyid[g] == i1 and m1.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
        r0 = m0.geom_rbound[g0[0]]
        assert m1.geom_rbound[g1[0]] == pytest.approx(r0 * s, rel=1e-6)


def test_scale_unknown_group_is_exit_2(tmp_path, capsys):
    r = tiny_recipe(tmp_path, scale={"groups": {"wings": 1.1}})
    code, err = _build(capsys, r, tmp_path / "data", tmp_path / "o")
    assert code == 2 and "scale.groups.wings" in err and "unknown body group" in err


def test_factors_of_a_uniformly_larger_animal(built_mouse):
    """Keypoints of the model at its zero pose with the paws moved, the whole animal 1.2x larger:
    every group's factor is 1.2. (The pairs are measured against the model's zero pose: a pair
    across a joint whose marker is off the joint centre, e.g. Knee on the tibia, changes length as
    the joint moves, and a chain shortens as it bends; so only this pose gives the exact factor.)"""
    kmap = kpio.read_map(REPO / "sources" / "mocap" / "mouse_keypoints.yaml")
    names = kmap.names()
    xml = built_mouse / "mouse.xml"
    mm = MarkerModel(xml, [m.body for m in kmap.markers], np.array([m.offset for m in kmap.markers]))
    rng = np.random.default_rng(3)
    Y = []
    for _ in range(20):
        q = mm.set_root(np.array(mm.m.qpos0), np.eye(3), np.zeros(3))
        for j in ("LAnkle_flexion", "RAnkle_flexion", "LWrist_flexion", "RWrist_adduction"):
            a = mm.m.joint(j).qposadr[0]
            q[a] = rng.uniform(*mm.m.jnt_range[mm.m.joint(j).id])
        Y.append(mm.forward(q) * 1.2)
    Y = np.array(Y)
    sc = track_scale.factors(mm, mm.offsets.copy(), names, Y, np.ones(Y.shape[:2]))
    assert set(sc) == {"head", "spine", "tail", "pelvis", "hindlimb", "forelimb"}
    for g, v in sc.items():
        assert v["factor"] == pytest.approx(1.2, rel=1e-9), g
