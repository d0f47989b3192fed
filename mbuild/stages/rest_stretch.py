"""Rest-stretch stage: no muscle starts a simulation far beyond its optimal fibre length.

The transferred and scaled muscles inherit the reference model's operating ranges, and some of
Charles et al.'s own muscles work far beyond l_opt over the whole grid (EHL 2.3-3.0 l_opt, the vasti
1.2-1.9). With the paper's exponential passive curve, such a fibre carries several times F_max at
rest: the whole model is then held by its passive muscles, and every engine must integrate forces
tens of times the body weight. The recipe may therefore bound the normalised fibre length at the
rest pose (`muscle_lengths.max_at_rest`): a muscle beyond it gets the l_slack that puts its fibre
exactly at the bound at rest (the tendon takes up the excess), flagged as provisional with the old
value. Mirror pairs (R_/L_) get one value, from the longer of the two, so the model stays symmetric.

The stage also measures what a user checks: the distribution of normalised fibre lengths over each
muscle's range of motion."""

from __future__ import annotations

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths, sample_poses, span
from mbuild.core.model import Model

# MuJoCo's muscle produces active force on [0.5, 1.6] l_opt (its lmin, lmax)
BAND = (0.5, 1.6)


def pair_key(name: str) -> str:
    for prefix in ("R_", "L_"):
        if name.startswith(prefix):
            return name[len(prefix):]
    return name


def _rest_mt_lengths(model: Model) -> dict[str, float]:
    """Each muscle's muscle-tendon length at the rest pose."""
    muscles = list(model.muscles.values())
    q = model.pose_vector(model.poses.get("rest", {}))[None]
    return dict(zip((m.name for m in muscles), MusclePaths(Kinematics(model), muscles).lengths(q)[0]))


def _normalised(m, lmt: float) -> float:
    return float(hill.fibre_geometry(lmt, m.l_opt, m.l_slack, m.pennation)[0] / m.l_opt)


def rest_lengths(model: Model) -> dict[str, float]:
    """Each muscle's normalised fibre length at the rest pose (rigid tendon)."""
    L = _rest_mt_lengths(model)
    return {m.name: _normalised(m, L[m.name]) for m in model.muscles.values()}


def bound(model: Model, max_at_rest: float) -> dict:
    """Lengthen the tendon of every muscle beyond `max_at_rest` l_opt at rest; returns the changes."""
    muscles = list(model.muscles.values())
    L = _rest_mt_lengths(model)
    before = {m.name: _normalised(m, L[m.name]) for m in muscles}
    need: dict[str, float] = {}
    for m in muscles:
        along = np.sqrt((max_at_rest * m.l_opt) ** 2 - (m.l_opt * np.sin(m.pennation)) ** 2)
        slack = float(L[m.name] - along)
        if slack > m.l_slack:
            key = pair_key(m.name)
            need[key] = max(need.get(key, -np.inf), slack)
    changed = {}
    for m in muscles:
        key = pair_key(m.name)
        if key in need and need[key] > m.l_slack:
            old = m.l_slack
            m.l_slack = need[key]
            m.provisional["l_slack"] = (f"lengthened from {old * 1e3:.3f} mm so that the fibre is at most "
                                        f"{max_at_rest:g} l_opt at rest (it was {before[m.name]:.2f})")
            changed[m.name] = {"old_m": old, "new_m": m.l_slack, "rest_norm_fibre_length_before": before[m.name]}
    return {"max_at_rest": max_at_rest, "changed": changed}


def distribution(model: Model, n_random: int = 256) -> dict:
    """Normalised fibre length over each muscle's spanned DoFs' ranges (corners and random poses):
    quantiles per muscle and the share of samples outside MuJoCo's active band."""
    kin = Kinematics(model)
    rest = rest_lengths(model)
    per, outside, total = {}, 0, 0
    base = model.pose_vector(model.poses.get("rest", {}))
    index = {n: i for i, n in enumerate(model.dof_names())}
    for m in model.muscles.values():
        spanned = span(model, m)
        Q = sample_poses(model, spanned, n_random=n_random)
        dofs = [index[d] for d in spanned]
        Q2 = np.tile(base, (len(Q), 1))
        Q2[:, dofs] = Q[:, dofs]
        L = MusclePaths(kin, [m]).lengths(Q2)[:, 0]
        ln = hill.fibre_geometry(L, m.l_opt, m.l_slack, m.pennation)[0] / m.l_opt
        outside += int(((ln < BAND[0]) | (ln > BAND[1])).sum())
        total += len(ln)
        per[m.name] = {"rest": rest[m.name], "min": float(ln.min()), "p50": float(np.median(ln)),
                       "max": float(ln.max()),
                       "passive_at_rest_f_max": float(hill.passive_force_length(np.array(rest[m.name])))}
    return {"band": list(BAND), "outside_share": outside / max(total, 1), "samples": total, "muscles": per}
