"""Paper Fig. 7: each muscle's maximum moment arm and maximum moment (a = 1, isometric, rigid
tendon) for every joint function it spans, each DoF split into its two directions, over the DoF's
range with every other DoF at the rest pose. Heat maps for the hindlimb and the forelimb, each
column normalised by its strongest muscle as in the paper; a function of a spanned DoF that the
muscle never acts on is grey. The CSV holds every spanned DoF (the figure shows the paper's limb
joints), the right side's muscles (the left ones are their mirror images)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core.kinematics import Kinematics, span
from mbuild.core.model import Model
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.analysis.sweeps import ZERO_ARM, arm_and_moment, right_side, sweep_at_rest

# The paper's Fig. 7 / Fig. 9 joints; the other spanned DoFs (lumbar, digits) are in the CSV only.
FIGURE_JOINTS = ("Hip", "Knee", "Ankle", "Shoulder", "Elbow", "Wrist")

OPPOSITE = {"flexion": "extension", "adduction": "abduction", "supination": "pronation", "inversion": "eversion"}
# Where a DoF's positive direction is not the function its name says. Each was read off the model:
# the knee's vasti and rectus femoris pull towards +q, the hamstrings towards -q (the SDF's knee range
# is negative, [-145, -40] deg); the wrist's extensores carpi pull towards +q, the flexores carpi
# towards -q; the ankle's tibialis anterior (+q) and soleus (-q); +q of the hip's rotation swings the
# foot laterally with the knee flexed (internal rotation), +q of the shoulder's swings the hand
# medially with the elbow flexed (internal rotation). tests/test_analysis_figs.py holds these.
POSITIVE = {
    "Knee_flexion": ("extension", "flexion"),
    "Wrist_flexion": ("extension", "flexion"),
    "Ankle_flexion": ("dorsiflexion", "plantarflexion"),
    "Hip_rotation": ("internal rotation", "external rotation"),
    "Shoulder_rotation": ("internal rotation", "external rotation"),
}


def joint_of(dof: str) -> tuple[str, str]:
    """(joint, kind) of a DoF name without its side: 'RKnee_flexion' -> ('Knee', 'flexion')."""
    joint, _, kind = dof.partition("_")
    if joint[:1] in "RL" and joint[1:2].isupper():
        joint = joint[1:]
    return joint, kind


def functions(dof: str) -> tuple[str, str]:
    """Names of the DoF's two functions: (towards +q, towards -q), e.g. ('hip flexion', 'hip extension')."""
    joint, kind = joint_of(dof)
    plus, minus = POSITIVE.get(f"{joint}_{kind}") or (
        (kind, OPPOSITE[kind]) if kind in OPPOSITE else (f"{kind} +", f"{kind} -"))
    return f"{joint.lower()} {plus}", f"{joint.lower()} {minus}"


def compute(model: Model, n: int = 49, curves=None, muscles=None) -> list[dict]:
    """One row per muscle, spanned DoF and direction; values are maxima over n poses across the range."""
    kin = Kinematics(model)
    kw = {} if curves is None else {"curves": curves}
    rows = []
    for m in muscles if muscles is not None else right_side(model):
        for dof in span(model, m):
            Q = sweep_at_rest(model, dof, n)
            arm, moment, _ = arm_and_moment(kin, m, dof, Q, **kw)
            angle = np.degrees(Q[:, model.dof_names().index(dof)])
            for sign, name in zip((1.0, -1.0), functions(dof)):
                a, t = sign * arm, sign * moment
                ia, it = int(np.argmax(a)), int(np.argmax(t))
                acts = a[ia] > ZERO_ARM
                rows.append({"muscle": m.name, "group": m.group, "dof": dof, "function": name,
                             "direction": "+" if sign > 0 else "-", "acts": acts,
                             "max_moment_arm_m": float(max(a[ia], 0.0)), "at_deg": float(angle[ia]),
                             "max_moment_Nm": float(max(t[it], 0.0)) if acts else 0.0,
                             "moment_at_deg": float(angle[it])})
    return rows


def _panel(ax, rows, value, title):
    from matplotlib.colors import ListedColormap

    cols = []
    for r in rows:
        if joint_of(r["dof"])[0] in FIGURE_JOINTS and r["function"] not in cols:
            cols.append(r["function"])
    cols.sort(key=lambda f: FIGURE_JOINTS.index(f.split()[0].capitalize()))  # stable: DoF order, + then -
    names = list(dict.fromkeys(r["muscle"] for r in rows))
    V = np.full((len(names), len(cols)), np.nan)
    grey = np.zeros_like(V, bool)
    for r in rows:
        if r["function"] in cols:
            i, j = names.index(r["muscle"]), cols.index(r["function"])
            V[i, j] = r[value] if r["acts"] else np.nan
            grey[i, j] = not r["acts"]
    top = np.nanmax(np.where(np.isnan(V), 0.0, V), axis=0)
    N = V / np.where(top > 0, top, 1.0)
    ax.imshow(np.where(grey, 1.0, np.nan), cmap=ListedColormap(["0.75"]), vmin=0, vmax=1, aspect="auto")
    im = ax.imshow(N, cmap="YlOrRd", vmin=0, vmax=1, aspect="auto")
    for i, j in zip(*np.nonzero(N < 0.01)):
        ax.text(j, i, "ε", ha="center", va="center", fontsize=5)
    ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=6)
    ax.set_yticks(range(len(names)), [n[2:] for n in names], fontsize=6)
    ax.set_xticks(np.arange(len(cols) + 1) - 0.5, minor=True)
    ax.set_yticks(np.arange(len(names) + 1) - 0.5, minor=True)
    ax.grid(which="minor", color="w", lw=0.5)
    ax.tick_params(which="minor", length=0)
    ax.set_title(title, fontsize=8)
    return im


def write(rows: list[dict], folder: Path) -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / "fig7.csv", digits=9)
    groups = [g for g in ("hindlimb", "forelimb") if any(r["group"] == g for r in rows)]
    heights = [len({r["muscle"] for r in rows if r["group"] == g}) + 8 for g in groups]
    fig, axes = plt.subplots(len(groups), 2, figsize=(10, 0.16 * sum(heights) + 1.5), squeeze=False,
                             gridspec_kw={"height_ratios": heights}, layout="constrained")
    letters = iter("ABCD")
    for k, g in enumerate(groups):
        sub = [r for r in rows if r["group"] == g]
        _panel(axes[k, 0], sub, "max_moment_arm_m", f"({next(letters)}) {g}: maximum moment arm")
        im = _panel(axes[k, 1], sub, "max_moment_Nm", f"({next(letters)}) {g}: maximum moment at a = 1")
    fig.colorbar(im, ax=axes, shrink=0.4, aspect=30, label="normalised by the column's strongest muscle")
    fig.suptitle("Fig. 7: each muscle's maximum moment arm and moment per joint function "
                 "(grey: spanned, never acts; ε: below 1 %)", fontsize=9)
    write_png(fig, folder / "fig7.png", dpi=110)


def make(model: Model, folder: Path, progress=None) -> dict:
    rows = compute(model)
    write(rows, folder)
    if progress:
        progress(1, 1, "fig7")
    acting = [r for r in rows if r["acts"]]
    strongest = {}
    for r in acting:
        if joint_of(r["dof"])[0] in FIGURE_JOINTS and r["max_moment_Nm"] > strongest.get(r["function"], ("", 0.0))[1]:
            strongest[r["function"]] = (r["muscle"], r["max_moment_Nm"])
    return {"figure": str(Path(folder) / "fig7.png"), "csv": str(Path(folder) / "fig7.csv"),
            "muscles": len({r["muscle"] for r in rows}), "cells": len(rows),
            "grey_cells": len(rows) - len(acting),
            "strongest_by_moment": {f: {"muscle": m, "moment_Nm": t} for f, (m, t) in sorted(strongest.items())}}
