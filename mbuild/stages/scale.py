"""Scale stage, hindlimb (paper Appendix B, after Modenese et al. 2016): per muscle, over a grid of
poses of the Charles coordinates it spans, the Charles muscle's normalised fibre length, pennation
and (rigid) tendon give l_mt = l_opt (l~_m cos a) + l_slack l~_t at every pose; this model's l_mt at
the same anatomical poses then gives its l_opt and l_slack by non-negative least squares. F_max and
alpha_o stay Charles's."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.optimize import nnls

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.core.model import Model, Muscle


def grid(charles: Model, dofs: list[str], n: int, cap: int = 300) -> np.ndarray:
    names = charles.dof_names()
    by = {d.name: d for d in charles.dofs()}
    while n > 2 and n ** len(dofs) > cap:
        n -= 1
    axes = [np.linspace(by[d].lower, by[d].upper, n) for d in dofs]
    Q = np.zeros((n ** len(dofs), len(names)))
    for k, combo in enumerate(itertools.product(*axes)):
        Q[k, [names.index(d) for d in dofs]] = combo
    return Q


def modenese(mouse: Model, charles: Model, muscle: Muscle, ref, pose_map, dofs: list[str], n: int = 5,
             cache: dict | None = None) -> dict:
    cname = muscle.name.split("_", 1)[1]
    cm = charles.muscles[cname]
    key = tuple(dofs)
    if cache is not None and key in cache:
        Qc, Qm = cache[key]
    else:
        Qc = grid(charles, dofs, n)
        Qm = pose_map(Qc)
        if cache is not None:
            cache[key] = (Qc, Qm)
    Lc, _ = ref.length_and_dl(cname, charles.dof_names(), Qc, [])
    lm, cos_a = hill.fibre_geometry(Lc, cm.l_opt, cm.l_slack, cm.pennation)
    A = np.c_[lm / cm.l_opt * cos_a, np.ones(len(Lc))]  # rigid tendon: l~_t = 1
    Lm = MusclePaths(Kinematics(mouse), [muscle]).lengths(Qm)[:, 0]
    (l_opt, l_slack), _ = nnls(A, Lm)
    resid = A @ np.array([l_opt, l_slack]) - Lm
    return {"muscle": muscle.name, "poses": int(len(Qc)), "l_opt_m": float(l_opt), "l_slack_m": float(l_slack),
            "charles_l_opt_m": cm.l_opt, "charles_l_slack_m": cm.l_slack,
            "rms_residual_m": float(np.sqrt(np.mean(resid ** 2))),
            "l_mt_ratio": float(Lm.mean() / Lc.mean()),
            "norm_fibre_length_range": [float((lm / cm.l_opt).min()), float((lm / cm.l_opt).max())]}
