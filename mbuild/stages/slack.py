"""Forelimb tendon slack lengths (paper Appendix C, after Manal & Buchanan 2004, as the paper
modified it): at full activation and isometric, an elastic De Groote tendon in series with the
fibres gives, for a muscle-tendon length l_mt and a normalised fibre length l~_m,

    l_slack = (l_mt - l~_m l_opt cos a) / l~_t,   l~_t = c2 + log((f_l + f_PE) cos a + c3) / c1) / k_T

(eq. 17, with eq. 16 read as the inverse of eq. 10). For the short, middle and long l_mt of every
DoF the muscle moves (moment arm at least 5 % of its largest), l~_m is chosen within [0.6, 1.4]
(eq. 19) so that all these l_slack agree; scipy's differential evolution minimises the pairwise
spread (eq. 18; here over all the lengths together, so that one l_slack serves every DoF), and
l_slack is their mean.

The problem is not identifiable: every l_slack in the intersection of the per-length intervals
that l~_m in [0.6, 1.4] allows makes the spread zero. The stage reports that interval beside the
value the optimiser settled on."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import differential_evolution

from .. import muscle as hill
from ..kinematics import Kinematics, MusclePaths, span, sweep
from ..model import Model, Muscle

LM_BOUNDS = (0.6, 1.4)


def slack_from(lmt: np.ndarray, lm: np.ndarray, l_opt: float, alpha0: float) -> np.ndarray:
    sin_a = np.clip(math.sin(alpha0) / lm, 0.0, 1.0)
    cos_a = np.sqrt(1.0 - sin_a ** 2)
    f = (hill.active_force_length(lm) + hill.passive_force_length(lm)) * cos_a
    lt = hill.tendon_length_for_force(f)
    return (lmt - lm * l_opt * cos_a) / lt


def lengths_of_interest(model: Model, m: Muscle, n: int = 21, significant: float = 0.05) -> tuple[np.ndarray, list[str]]:
    kin = Kinematics(model)
    names = model.dof_names()
    per_dof = {}
    for dof in span(model, m):
        L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(sweep(model, dof, n))
        per_dof[dof] = (L[:, 0], np.sqrt(np.mean(dL[:, 0, names.index(dof)] ** 2)))
    top = max(r for _, r in per_dof.values())
    used = [d for d, (_, r) in per_dof.items() if r >= significant * top]
    lmt = np.concatenate([[L.min(), 0.5 * (L.min() + L.max()), L.max()] for L, _ in (per_dof[d] for d in used)])
    return lmt, used


def estimate(model: Model, m: Muscle, seed: int = 0) -> dict:
    lmt, dofs = lengths_of_interest(model, m)
    lo = max(LM_BOUNDS[0], math.sin(m.pennation) + 1e-6)
    k = len(lmt)

    def spread(X):  # X: (k, population)
        ls = slack_from(lmt[:, None], X, m.l_opt, m.pennation)
        return ((ls[:, None, :] - ls[None, :, :]) ** 2).sum(axis=(0, 1)) / 2.0

    res = differential_evolution(spread, [(lo, LM_BOUNDS[1])] * k, popsize=20, maxiter=1000, tol=1e-10,
                                 atol=1e-10, seed=seed, vectorized=True, updating="deferred", polish=False)
    ls = slack_from(lmt, res.x, m.l_opt, m.pennation)
    grid = np.linspace(lo, LM_BOUNDS[1], 401)
    per = slack_from(lmt[:, None], grid[None, :], m.l_opt, m.pennation)  # (k, grid)
    interval = (float(per.min(axis=1).max()), float(per.max(axis=1).min()))
    return {"muscle": m.name, "dofs": dofs, "l_slack_m": float(ls.mean()), "spread_m": float(ls.std()),
            "norm_fibre_lengths": [float(x) for x in res.x],
            "identifiable_interval_m": interval if interval[0] <= interval[1] else None}
