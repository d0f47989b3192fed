"""Contact converted from OpenSim, OpenSim the oracle: a ball dropped on a floor in both engines
(tests/osim_synth_forces.contact_drop) touches down at the same time (within 5 %) and brakes with
the same peak vertical force (within 20 %); ToyLanding, a contact model with muscles, converts with
its feet's contact spheres paired with the platform as its HuntCrossleyForces declare. The elastic
foundation drop is a mesh ball (ContactMesh), a MuJoCo mesh geom."""

from __future__ import annotations

import mujoco
import numpy as np
import opensim
import pytest

import osim_synth_forces as synth
from mbuild.apps.convert import convert
from mbuild.inputs.sources import data_root

DROP_TIME = 0.3  # s: the ball (10 cm above the floor) lands at ~0.143 s and bounces
G = 9.80665


def _mujoco_drop(mjcf):
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)  # the OpenSim default state
    f6 = np.zeros(6)
    t, F = [], []
    while d.time < DROP_TIME:
        mujoco.mj_step(m, d)
        total = 0.0
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            total += f6[0]  # the normal force, the floor's normal is vertical
        t.append(d.time)
        F.append(total)
    assert not any(w.number for w in d.warning), [w.number for w in d.warning]
    return np.array(t), np.array(F)


def _opensim_drop(src, dt=2.5e-4):
    om = opensim.Model(str(src))
    s = om.initSystem()
    c = om.getCoordinateSet().get("height")
    mgr = opensim.Manager(om)
    mgr.setIntegratorAccuracy(1e-7)
    mgr.initialize(s)
    t, F = [], []
    for k in range(1, int(round(DROP_TIME / dt)) + 1):
        s = mgr.integrate(k * dt)
        om.realizeAcceleration(s)
        t.append(k * dt)
        F.append(synth.BALL_MASS * (c.getAccelerationValue(s) + G))  # what holds the ball up
    return np.array(t), np.array(F)


def _impact(t, F):
    return float(t[np.argmax(F > 0.01 * F.max())])


@pytest.mark.parametrize("law", ["HuntCrossleyForce", "SmoothSphereHalfSpaceForce", "ElasticFoundationForce"])
def test_drop_matches_opensim(tmp_path, law):
    src = synth.contact_drop(tmp_path, law)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    tm, Fm = _mujoco_drop(tmp_path / "out" / f"{src.stem}.xml")
    to, Fo = _opensim_drop(src)
    ti_m, ti_o = _impact(tm, Fm), _impact(to, Fo)
    print(f"{law}: impact MuJoCo {ti_m:.4f} s, OpenSim {ti_o:.4f} s; peak MuJoCo {Fm.max():.1f} N, "
          f"OpenSim {Fo.max():.1f} N")
    assert abs(ti_m - ti_o) <= 0.05 * ti_o
    assert abs(Fm.max() - Fo.max()) <= 0.2 * Fo.max()


def test_toylanding_contact_pairs(tmp_path):
    src = data_root() / "opensim-models" / "ToyLanding" / "ToyLandingModel.osim"
    if not src.is_file():
        pytest.skip("ToyLanding is not in the data root")
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "ToyLandingModel.xml"))
    pairs = {tuple(sorted((mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, m.pair_geom1[i]),
                           mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, m.pair_geom2[i]))))
             for i in range(m.npair)}
    for side in "rl":
        for sphere in (f"heel_{side}", f"ball_big_toe_{side}", f"small_toe_{side}"):
            assert tuple(sorted(("platform_surface", sphere))) in pairs
    # what is not converted is named by element path
    assert any("BushingForce[@name='ankle_r_bushing']" in w for w in warnings), warnings
    assert any("ControllerSet/objects/ToyReflexController[@name='Reflexes']" in w for w in warnings)


def test_contact_parameters_at_full_precision():
    """A contact law's parameters as OpenSim holds them, not as its toString prints them (6 digits)."""
    import opensim

    from mbuild.inputs.osim_forces import _parameter_sets

    f = opensim.HuntCrossleyForce()
    f.addGeometry("floor")
    f.setStiffness(1234567.891)
    f.setDissipation(0.123456789)
    (p,) = _parameter_sets(opensim, f)
    assert p["stiffness"] == 1234567.891 and p["dissipation"] == 0.123456789
