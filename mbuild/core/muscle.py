"""The Hill-type muscle of the paper (Appendix A, eqs. 3-8; Table 3), vectorised over muscles and
time: De Groote et al.'s curves, a rigid tendon, constant fibre thickness for pennation, first-order
activation dynamics, and the tendon force-length curve of eq. 10 that Appendix C needs.

Table 3 as printed is misaligned (its rows slide one line); the constants below are De Groote et
al. 2016's, which the paper cites and Table 3 lists. For f_l Table 3 rounds De Groote's constants to
three digits; the full values (also OpenSim's) are used. For f_v, f_PE and f_t the paper's published
constants are the defaults; OpenSim's DeGrooteFregly2016Muscle re-fits them so that f_v(0) = 1,
f_PE(0.2) = 0 and f_t(1) = 0 (mbuild's f_PE is that shifted one everywhere, clipped at zero: it never
pushes), and each function takes its constants as arguments so that the tests
can check the functional forms against OpenSim with OpenSim's constants. Two printed equations are
garbled and read here as their source means: eq. 6 is exp(-0.5 ((l - b2) / (b3 + b4 l))^2), and
eq. 16 is the inverse of eq. 10, l_t = c2 + log((f + c3) / c1) / k_T."""

from __future__ import annotations

import numpy as np

TAU_ACT = 0.001  # s (Table 3)
B1 = np.array([0.815067113424354, 0.433004984392647, 0.1])
B2 = np.array([1.05503342897057, 0.716775413397760, 1.0])
B3 = np.array([0.162384573599574, -0.0299471169706956, 0.353553390593274])
B4 = np.array([0.0633034484654646, 0.200356847296188, 0.0])
D1, D2, D3, D4 = -0.318, -8.149, -0.374, 0.886
K_PE, EPS0 = 4.0, 0.6
K_T, C1, C2, C3 = 35.0, 0.200, 0.995, 0.250
BETA = 0.1
VMAX_PER_LOPT = 10.0  # v_max = 10 l_opt / s (paper §II-C3, after Charles et al.)


def active_force_length(lm: np.ndarray) -> np.ndarray:
    """f_l of normalised fibre length (eq. 6)."""
    lm = np.asarray(lm, float)
    # the three Gaussians one by one: no (..., 3) temporaries for the large batches of the Sobol analysis
    out = np.zeros(lm.shape)
    for b1, b2, b3, b4 in zip(B1, B2, B3, B4):
        out += b1 * np.exp(-0.5 * ((lm - b2) / (b3 + b4 * lm)) ** 2)
    return out


def force_velocity(vm: np.ndarray, d1: float = D1, d2: float = D2, d3: float = D3, d4: float = D4) -> np.ndarray:
    """f_v of normalised fibre velocity, v / v_max (eq. 7)."""
    x = d2 * np.asarray(vm, float) + d3
    return d1 * np.log(x + np.sqrt(x * x + 1.0)) + d4


# f_PE vanishes at this normalised fibre length: OpenSim's DeGrooteFregly2016Muscle shifts the paper's
# eq. 5 (which vanishes at l = 1 and is negative below it: -0.018 at 0.4-1.0, a muscle pushing) so
# that it is zero at its minimum fibre length 0.2 and positive above. mbuild takes OpenSim's form
# everywhere (analyses, the pybullet runtime, the stages) because it is the one the .osim's
# DeGrooteFregly2016Muscle computes: one curve in every output. Below 0.2 it is clipped at zero.
PASSIVE_ZERO_AT = 0.2


def passive_force_length(lm: np.ndarray, zero_at: float | None = PASSIVE_ZERO_AT, clip: bool = True) -> np.ndarray:
    """f_PE of normalised fibre length (eq. 5), never negative: OpenSim's shifted form, zero at
    `zero_at` (default 0.2) and clipped at zero below it. zero_at=1.0 (or None) is the paper's
    literal eq. 5, likewise clipped: zero up to l = 1."""
    s = np.exp(K_PE * ((1.0 if zero_at is None else zero_at) - 1.0) / EPS0)
    f = (np.exp(K_PE * (np.asarray(lm, float) - 1.0) / EPS0) - s) / (np.exp(K_PE) - s)
    return np.maximum(f, 0.0) if clip else f


def tendon_force_length(lt: np.ndarray, c1: float = C1, c2: float = C2, c3: float = C3, k_t: float = K_T) -> np.ndarray:
    """f_t of normalised tendon length l_t / l_slack (eq. 10)."""
    return c1 * np.exp(k_t * (np.asarray(lt, float) - c2)) - c3


def tendon_length_for_force(f: np.ndarray) -> np.ndarray:
    """Inverse of eq. 10: the normalised tendon length that carries normalised force f."""
    return C2 + np.log((np.asarray(f, float) + C3) / C1) / K_T


def activation_step(a: np.ndarray, u: np.ndarray, dt: float, tau: float = TAU_ACT) -> np.ndarray:
    """Eq. 4 advanced by dt exactly (u held constant over the step), so any dt is stable."""
    u = np.clip(u, 0.0, 1.0)
    return u + (np.asarray(a, float) - u) * np.exp(-dt / tau)


def fibre_geometry(lmt, l_opt, l_slack, alpha0):
    """Fibre length and pennation for a rigid tendon at constant fibre thickness:
    l_m sin(a) = l_opt sin(a0) and l_m cos(a) = l_mt - l_slack. Returns (l_m, cos a)."""
    # broadcast as the operations go: sin(alpha0) once per muscle (or sample), not per pose
    lmt, l_opt, l_slack, alpha0 = (np.asarray(x, float) for x in (lmt, l_opt, l_slack, alpha0))
    along = lmt - l_slack
    height = l_opt * np.sin(alpha0)
    lm = np.sqrt(along * along + height * height)
    return lm, np.where(lm > 0, along / np.where(lm > 0, lm, 1.0), 1.0)


# OpenSim's DeGrooteFregly2016Muscle re-fits f_v so that f_v(0) = 1 and f_v(-1) = 0, and shifts
# f_PE to vanish at l = 0.2 (DeGrooteFregly2016Muscle.h); used to compare with OpenSim like for like.
# OpenSim does not clip f_PE: below l = 0.2 (a fibre shorter than DeGroote's minimum, which a sweep to
# a range's end can reach) its curve is slightly negative, and the comparison follows it.
OPENSIM_CURVES = {"d1": -0.3211346127989808, "d4": 0.8825327733249912, "passive_zero_at": 0.2, "passive_clip": False}
# the paper's f_v constants; f_PE is OpenSim's shifted form there too (see PASSIVE_ZERO_AT): the
# paper's literal eq. 5 pushes below optimal length
PAPER_CURVES = {"d1": D1, "d4": D4, "passive_zero_at": PASSIVE_ZERO_AT}


def tendon_force(a, lmt, vmt, f_max, l_opt, l_slack, alpha0, v_max=None, curves=PAPER_CURVES):
    """Force along the tendon (eqs. 3 and 8) for activation a, length l_mt and lengthening speed
    v_mt of the muscle-tendon unit; rigid tendon, so the fibre speed along the tendon is v_mt."""
    lm, cos_a = fibre_geometry(lmt, l_opt, l_slack, alpha0)
    if v_max is None:
        v_max = VMAX_PER_LOPT * np.asarray(l_opt, float)
    # isometric (v_mt = 0, the analyses' case): f_v(0) once instead of over every sample
    vm = 0.0 if np.ndim(vmt) == 0 and vmt == 0 else np.asarray(vmt, float) * cos_a / v_max
    ln = lm / l_opt
    fv = force_velocity(vm, d1=curves["d1"], d4=curves["d4"])
    F = f_max * (np.asarray(a, float) * active_force_length(ln) * fv
                 + passive_force_length(ln, curves["passive_zero_at"], curves.get("passive_clip", True)) + BETA * vm)
    return F * cos_a
