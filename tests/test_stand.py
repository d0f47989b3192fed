"""The mouse stands (issue 16): its `rest` keyframe puts all four paws just above the floor with no
bone below them, and its passive muscles at rest hold a mouse's forces, not thirty times its weight."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
import yaml

from conftest import REPO

BODY_WEIGHT_N = 0.03432 * 9.81  # the recipe's target mass


def _rest(built_mouse):
    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)
    mujoco.mj_forward(m, d)
    return m, d


def _lowest_by_body(m, d) -> dict[str, float]:
    """Lowest mesh vertex (world z) of every bone, as MuJoCo places it."""
    out = {}
    for g in range(m.ngeom):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid]:m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        z = float((v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])[:, 2].min())
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g])
        out[name] = min(out.get(name, np.inf), z)
    return out


@pytest.mark.slow
def test_rest_stands_on_four_paws(built_mouse):
    m, d = _rest(built_mouse)
    low = _lowest_by_body(m, d)
    paws = yaml.safe_load((REPO / "recipes" / "mouse.yaml").read_text())["stance"]["paws"]
    heights = {p: min(z for b, z in low.items() if re.search(rx, b)) for p, rx in paws.items()}
    others = min(z for b, z in low.items() if not any(re.search(rx, b) for rx in paws.values()))
    for p, h in heights.items():
        assert 0.0 <= h <= 0.0015, (p, h)  # issue 16: each paw 0-1.5 mm above the floor
    assert others > max(heights.values()), others  # no bone below the paws
    # every hinge inside its range
    hinge = np.where(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)[0]
    q = d.qpos[m.jnt_qposadr[hinge]]
    lim = m.jnt_limited[hinge] == 1
    assert np.all(q[lim] >= m.jnt_range[hinge[lim], 0]) and np.all(q[lim] <= m.jnt_range[hinge[lim], 1])
    # a standing mouse, not a lying or a rearing one: the hips above the shoulders' height and both
    # below the length of the hind leg (femur + tibia + foot, ~50 mm), the trunk within 30 deg of level
    z = {b: float(d.xpos[m.body(b).id][2]) for b in ("Pelvis", "LFemur", "LHumerus", "RHumerus")}
    assert 0.015 < z["LHumerus"] < z["LFemur"] < 0.045, z
    R = d.xmat[m.body("Pelvis").id].reshape(3, 3)
    assert np.degrees(np.arccos(np.clip(R[2, 2], -1, 1))) < 30.0


@pytest.mark.slow
def test_passive_muscle_forces_at_rest_are_a_mouse_s(built_mouse):
    m, d = _rest(built_mouse)
    d.act[:] = 0.0
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    f_max = m.actuator_gainprm[:, 2]
    passive = -d.actuator_force
    assert np.all(passive >= -1e-12)
    # issue 16: summed at most 3 x body weight, none above 0.1 F_max, on average under 1.5 % of F_max
    assert passive.sum() <= 3 * BODY_WEIGHT_N, passive.sum()
    assert (passive / f_max).max() <= 0.1, (passive / f_max).max()
    assert (passive / f_max).mean() < 0.015


@pytest.mark.slow
def test_stand_controller_stands_and_its_trajectory_replays(built_mouse, tmp_path):
    """A short standing run through the CLI, then anyone's replay of its ctrl rows on the MJCF from
    its initial state: the same end state, and the standing criteria measured on the replay."""
    import subprocess
    import sys

    from mbuild.apps.simulate import mujoco as sm
    from mbuild.apps.simulate.stand import replay

    T = tmp_path / "T.npz"
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "simulate", str(built_mouse), "--engine", "mujoco",
                          "--controller", "stand", "--seconds", "1.5", "--trajectory", str(T)],
                         capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "verdict          STABLE" in res.stdout
    z = np.load(T)
    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    assert z["ctrl"].shape == (int(round(1.5 / m.opt.timestep)), m.nu)
    assert np.all((z["ctrl"] >= 0) & (z["ctrl"] <= 1))
    rest = sm.start(m, drop=None)
    z_stand, R_stand = float(rest.qpos[2]), rest.xmat[1].reshape(3, 3).copy()
    watch = sm._Standing(m, z_stand, R_stand)
    d = replay(m, z["qpos0"], z["qvel0"], z["act0"], z["ctrl"], observe=watch.observe)
    assert np.array_equal(d.qpos, z["qpos_end"])  # the run, reproduced
    assert not any(d.warning[i].number for i in range(int(mujoco.mjtWarning.mjNWARNING)))
    # issue 16's criteria, on the replay: pelvis above 70 % of its standing height, tilt < 20 deg,
    # each paw on the floor in >= 80 % of the steps after 1 s
    assert watch.z_min > 0.7 * z_stand, (watch.z_min, z_stand)
    assert watch.tilt_max < 20.0
    for paw, share in watch.paw_share(int(round(1.0 / m.opt.timestep)), len(z["ctrl"])).items():
        assert share >= 0.8, (paw, share)


@pytest.mark.slow
def test_a_mouse_left_to_itself_is_reported_fallen(built_mouse):
    """The honest verdict: without a controller the passive mouse collapses, and simulate says so."""
    from mbuild.apps.simulate import run

    r = run(built_mouse, "mujoco", 1.0, log=lambda s: None)
    assert r.stable and not r.passed
    assert any(f.startswith("fell") for f in r.failures), r.lines()
