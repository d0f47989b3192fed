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
