"""The Hill curves against OpenSim's DeGrooteFregly2016Muscle on the same normalised inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mbuild.core import muscle


@pytest.fixture(scope="module")
def degroote():
    from mbuild.engines.opensim import quiet_opensim

    m = quiet_opensim().DeGrooteFregly2016Muscle()
    m.set_passive_fiber_strain_at_one_norm_force(muscle.EPS0)
    m.finalizeFromProperties()
    return m


# OpenSim's re-fitted constants (DeGrooteFregly2016Muscle.h): f_v(0) = 1 and f_v(-1) = 0 exactly,
# f_t(1) = 0 and f_t(1 + strain) = 1
OS_D1, OS_D4 = muscle.OPENSIM_CURVES["d1"], muscle.OPENSIM_CURVES["d4"]
OS_C1, OS_C2, OS_C3 = 0.2, 1.0, 0.2


LM = np.linspace(0.3, 1.8, 61)


def test_active_force_length(degroote):
    ours = muscle.active_force_length(LM)
    ref = np.array([degroote.calcActiveForceLengthMultiplier(float(x)) for x in LM])
    assert np.abs(ours - ref).max() < 1e-12
    assert muscle.active_force_length(1.0) == pytest.approx(1.0, abs=2e-3)


def test_force_velocity(degroote):
    v = np.linspace(-1.0, 1.0, 41)
    ours = muscle.force_velocity(v, d1=OS_D1, d4=OS_D4)
    ref = np.array([degroote.calcForceVelocityMultiplier(float(x)) for x in v])
    assert np.abs(ours - ref).max() < 1e-12
    # the paper's (De Groote's published) constants leave f_v(0) 0.2 % above one
    assert muscle.force_velocity(0.0) == pytest.approx(1.0, abs=3e-3)
    assert abs(muscle.force_velocity(0.0) - 1.0) > 1e-4


def test_passive_force_length(degroote):
    """OpenSim shifts the paper's eq. 5 so that it is zero at its minimum fibre length (0.2):
    f_os = (f_paper (e^k - 1) + 1 - s) / (e^k - s), s = exp(k (0.2 - 1) / e0). Both sides computed."""
    s = math.exp(muscle.K_PE * (0.2 - 1.0) / muscle.EPS0)
    ek = math.exp(muscle.K_PE)
    ours = (muscle.passive_force_length(LM) * (ek - 1) + 1 - s) / (ek - s)
    ref = np.array([degroote.calcPassiveForceMultiplier(float(x)) for x in LM])
    assert np.abs(ours - ref).max() < 1e-12
    assert np.abs(muscle.passive_force_length(LM, zero_at=0.2) - ref).max() < 1e-12
    assert muscle.passive_force_length(1.0) == 0.0
    assert muscle.passive_force_length(1.0 + muscle.EPS0) == pytest.approx(1.0)


def test_tendon_force_length(degroote):
    lt = np.linspace(0.99, 1.06, 36)
    k_t = math.log((1 + OS_C3) / OS_C1) / degroote.get_tendon_strain_at_one_norm_force()
    ours = muscle.tendon_force_length(lt, OS_C1, OS_C2, OS_C3, k_t)
    ref = np.array([degroote.calcTendonForceMultiplier(float(x)) for x in lt])
    assert np.abs(ours - ref).max() < 1e-12
    paper = muscle.tendon_force_length(lt)
    assert np.allclose(muscle.tendon_length_for_force(paper), lt, atol=1e-14)


def test_activation_dynamics_converges_with_tau():
    a = muscle.activation_step(np.zeros(3), np.array([1.0, 0.5, 2.0]), dt=muscle.TAU_ACT)
    assert np.allclose(a, np.array([1.0, 0.5, 1.0]) * (1 - math.exp(-1)))


def test_rigid_tendon_pennation_and_force():
    f_max, l_opt, l_slack, a0 = 1.0, 0.01, 0.005, math.radians(20)
    lmt = l_slack + l_opt * math.cos(a0)  # fibres at optimal length
    lm, cos_a = muscle.fibre_geometry(lmt, l_opt, l_slack, a0)
    assert lm == pytest.approx(l_opt, rel=1e-12) and cos_a == pytest.approx(math.cos(a0), rel=1e-12)
    F = muscle.tendon_force(1.0, lmt, 0.0, f_max, l_opt, l_slack, a0)
    expected = f_max * muscle.active_force_length(1.0) * muscle.force_velocity(0.0) * math.cos(a0)
    assert F == pytest.approx(expected, rel=1e-12)
    # vectorised over muscles x time
    F2 = muscle.tendon_force(np.ones((4, 3)), np.full((4, 3), lmt), 0.0, f_max, l_opt, l_slack, a0)
    assert F2.shape == (4, 3) and np.allclose(F2, F)
