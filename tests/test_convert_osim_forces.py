"""The .osim output keeps a converted model's contact, actuators, passive springs and constraints
(backends/osim_forces.py): before, it left them all out without a word. OpenSim is the oracle: the
source model and mbuild's .osim, simulated in OpenSim from the same state with the same controls,
move alike (a ball dropped on its floor under each contact law, an arm under its actuators and
springs, free bodies held by each kind of constraint)."""

from __future__ import annotations

import numpy as np
import opensim
import pytest

import osim_synth_forces as synth
from mbuild.apps.convert import convert

T = 0.4
STATION = opensim.Vec3(0.1, -0.1, 0.05)  # m, in each body


def _simulate(path, controls: dict[str, float] | None = None, t: float = T, samples: int = 41, station=None):
    """A point off each body's origin (which a pin does not move), in ground, at `samples` times over
    [0, t], from OpenSim's assembled default state."""
    m = opensim.Model(str(path))
    if controls:
        pc = opensim.PrescribedController()
        for name, value in controls.items():
            pc.addActuator(opensim.ScalarActuator.safeDownCast(m.getForceSet().get(name)))
            pc.prescribeControlForActuator(name, opensim.Constant(value))
        m.addController(pc)
    s = m.initSystem()
    bodies = sorted(b.getName() for b in m.getBodySet() if not b.getName().endswith("_carrier"))
    times = np.linspace(0.0, t, samples)
    manager = opensim.Manager(m)
    manager.setIntegratorAccuracy(1e-8)
    manager.initialize(s)
    out = []
    for ti in times:
        s = manager.integrate(float(ti)) if ti > 0 else s
        m.realizePosition(s)
        out.append([[m.getBodySet().get(b).findStationLocationInGround(s, station or STATION).get(i) for i in range(3)]
                    for b in bodies])
    return bodies, np.array(out)


def _round_trip(tmp_path, src, controls=None, t: float = T, station=None):
    convert(src, tmp_path / "out", to=("osim",), validate=False, warn=lambda s: None)
    written = tmp_path / "out" / f"{src.stem}.osim"
    names0, x0 = _simulate(src, controls, t, station=station)
    names1, x1 = _simulate(written, controls, t, station=station)
    shared = [n for n in names0 if n in names1]
    assert shared == names0, (names0, names1)
    x1 = x1[:, [names1.index(n) for n in shared]]
    return x0, x1


@pytest.mark.parametrize("law", ["HuntCrossleyForce", "SmoothSphereHalfSpaceForce", "ElasticFoundationForce"])
def test_contact_round_trip(tmp_path, law):
    src = synth.contact_drop(tmp_path, law)
    x0, x1 = _round_trip(tmp_path, src, t=0.6, station=opensim.Vec3(0, 0, 0))  # the ball's centre
    height0, height1 = x0[:, 0, 1], x1[:, 0, 1]  # y up, as OpenSim's models
    assert height0.min() > synth.BALL_RADIUS * 0.5  # the floor held the ball in the source
    assert np.max(np.abs(height1 - height0)) < 1e-5, np.c_[height0, height1]


def test_actuators_and_springs_round_trip(tmp_path):
    src = synth.actuated(tmp_path, cubic=False)
    x0, x1 = _round_trip(tmp_path, src, {"elbow_motor": 0.3, "elbow_torque": -0.2, "tip_push": 0.5})
    moved = np.max(np.abs(x0 - x0[0]))
    assert moved > 0.01  # the controls moved the arm
    assert np.max(np.abs(x1 - x0)) < 1e-6 * max(1.0, moved), np.max(np.abs(x1 - x0))


def test_constraints_round_trip(tmp_path):
    src = synth.constrained(tmp_path)
    x0, x1 = _round_trip(tmp_path, src)
    assert np.max(np.abs(x0[-1] - x0[0])) > 0.01  # they swing and fall
    assert np.max(np.abs(x1 - x0)) < 1e-5, np.max(np.abs(x1 - x0), axis=(0, 2))
