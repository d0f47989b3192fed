"""Forelimb tendon slack lengths (paper Appendix C, after Manal & Buchanan 2004, as the paper
modified it): at full activation and isometric, an elastic De Groote tendon in series with the
fibres gives, for a muscle-tendon length l_mt and a normalised fibre length l~_m,

    l_slack = (l_mt - l~_m l_opt cos a) / l~_t,   l~_t = c2 + log((f_l + f_PE) cos a + c3) / c1) / k_T

(eq. 17, with eq. 16 read as the inverse of eq. 10). For the short, middle and long l_mt of every
DoF the muscle moves (moment arm at least 5 % of its largest), l~_m is chosen within [0.6, 1.4]
(eq. 19) so that all these l_slack agree: eq. 18's pairwise spread, here over all the lengths
together, so that one l_slack serves every DoF.

The paper minimises eq. 18 by differential evolution. It is solved here exactly instead: each
length's l~_m enters only its own l_slack_i, which over l~_m in [0.6, 1.4] sweeps an interval
R_i = [lo_i, hi_i]; and the pairwise spread sum_{i<j} (x_i - x_j)^2 equals k sum_i (x_i - mean)^2,
so its minimum over x_i in R_i is k min_c sum_i dist(c, R_i)^2, a convex function of one number c.

The problem is not identifiable: when the R_i overlap, every l_slack in their intersection makes
the spread zero (the stage reports that interval). The stage takes the intersection's midpoint, the
value farthest from both ends of what the procedure admits (differential evolution settled on an
arbitrary point of it, varying with its seed). When they do not overlap, the minimiser is unique."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths, span, sweep
from mbuild.core.model import Model, Muscle

LM_BOUNDS = (0.6, 1.4)
GRID = 401  # l~_m samples over the bounds for each length's interval R_i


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


def consensus(lo: np.ndarray, hi: np.ndarray) -> float:
    """The c minimising sum_i dist(c, [lo_i, hi_i])^2: the intersection's midpoint if the intervals
    overlap, else a root of the piecewise-linear derivative: on each piece between the intervals'
    ends the objective is one quadratic, whose minimum (clipped to the piece) is exact."""
    a, b = float(np.max(lo)), float(np.min(hi))
    if a <= b:
        return 0.5 * (a + b)
    knots = np.unique(np.concatenate([lo, hi]))
    knots = knots[(knots >= b) & (knots <= a)]

    def cost(c: float) -> float:
        return float(((np.clip(c, lo, hi) - c) ** 2).sum())

    candidates = []
    for left, right in zip(knots[:-1], knots[1:]):
        mid = 0.5 * (left + right)
        below, above = hi < mid, lo > mid  # intervals left of c pull it down, right of c up
        c = (hi[below].sum() + lo[above].sum()) / (below.sum() + above.sum())
        candidates.append(float(min(max(c, left), right)))
    return min(candidates, key=cost)


def _lm_for(lmt: float, target: float, grid: np.ndarray, per: np.ndarray, l_opt: float, alpha0: float) -> float:
    """The l~_m in the bounds whose l_slack at this l_mt is `target`, nearest optimal length (1)."""
    d = per - target
    roots = [float(grid[j]) for j in np.flatnonzero(d == 0.0)]
    g = lambda x: float(slack_from(np.array(lmt), np.array(x), l_opt, alpha0)) - target  # noqa: E731
    roots += [brentq(g, grid[j], grid[j + 1], xtol=1e-14) for j in np.flatnonzero(d[:-1] * d[1:] < 0)]
    return min(roots, key=lambda x: (abs(x - 1.0), x))


def solve(lmt: np.ndarray, l_opt: float, alpha0: float) -> dict:
    """Eq. 18 under eq. 19 for these muscle-tendon lengths: the l_slack, each length's l~_m, the
    remaining spread (std of the per-length l_slack) and the interval of l_slack that all admit."""
    lo = max(LM_BOUNDS[0], math.sin(alpha0) + 1e-6)
    grid = np.linspace(lo, LM_BOUNDS[1], GRID)
    per = slack_from(lmt[:, None], grid[None, :], l_opt, alpha0)  # (k, grid)
    R_lo, R_hi = per.min(axis=1), per.max(axis=1)
    ls = np.clip(consensus(R_lo, R_hi), R_lo, R_hi)  # each length's l_slack nearest the consensus
    lm = [_lm_for(lmt[i], ls[i], grid, per[i], l_opt, alpha0) for i in range(len(lmt))]
    interval = (float(R_lo.max()), float(R_hi.min()))
    return {"l_slack_m": float(ls.mean()), "spread_m": float(ls.std()), "norm_fibre_lengths": lm,
            "identifiable_interval_m": interval if interval[0] <= interval[1] else None}


def estimate(model: Model, m: Muscle) -> dict:
    lmt, dofs = lengths_of_interest(model, m)
    return {"muscle": m.name, "dofs": dofs, **solve(lmt, m.l_opt, m.pennation)}
