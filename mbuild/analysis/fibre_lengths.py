"""Operating range of each muscle's normalised fibre length over every pose of the DoFs it spans
(paper Fig. 8): corners and random poses inside their ranges, rigid tendon. A muscle whose range
lies below 1 works on the ascending limb only (no passive force); above 1, passively only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths, sample_poses, span
from mbuild.core.model import Model
from mbuild.core.figures import pyplot, write_csv, write_png


def compute(model: Model, n_random: int = 512) -> list[dict]:
    kin = Kinematics(model)
    rows = []
    for m in model.muscles.values():
        L = MusclePaths(kin, [m]).lengths(sample_poses(model, span(model, m), n_random))[:, 0]
        lm, _ = hill.fibre_geometry(L, m.l_opt, m.l_slack, m.pennation)
        lo, hi = float(lm.min() / m.l_opt), float(lm.max() / m.l_opt)
        region = "active only" if hi <= 1.0 else "passive only" if lo >= 1.0 else "active and passive"
        rows.append({"muscle": m.name, "group": m.group, "min_norm_fibre_length": lo,
                     "max_norm_fibre_length": hi, "region": region})
    return rows


def write(rows: list[dict], folder: Path, stem: str = "fibre_lengths") -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / f"{stem}.csv")
    right = [r for r in rows if r["muscle"].startswith("R_")]
    # (A) each muscle's range; (B) where those ranges lie on the force-length curves (the paper's 8B)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 0.2 * len(right) + 1.5), width_ratios=[3, 2])
    for i, r in enumerate(right):
        color = "C0" if r["group"] == "hindlimb" else "C1"
        ax.plot([r["min_norm_fibre_length"], r["max_norm_fibre_length"]], [i, i], color=color, lw=4,
                solid_capstyle="butt")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(range(len(right)), [r["muscle"][2:] for r in right], fontsize=6)
    ax.set_xlabel("normalised fibre length l_m / l_opt (range over the DoFs spanned)")
    ax.set_title("(A) Operating range of the fibres (blue hindlimb, orange forelimb; right side)", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    lo = min(r["min_norm_fibre_length"] for r in right)
    hi = max(r["max_norm_fibre_length"] for r in right)
    x = np.linspace(min(0.3, lo), max(1.8, hi), 400)
    bx.plot(x, hill.active_force_length(x), color="C2", label="active (a = 1)")
    bx.plot(x, hill.passive_force_length(x), color="C3", label="passive")
    for group, color in (("hindlimb", "C0"), ("forelimb", "C1")):
        rs = [r for r in right if r["group"] == group]
        if rs:
            bx.axvspan(min(r["min_norm_fibre_length"] for r in rs), max(r["max_norm_fibre_length"] for r in rs),
                       color=color, alpha=0.15, label=f"{group} fibres' range")
    bx.axvline(1.0, color="k", lw=0.8)
    bx.set_ylim(0, 1.6)
    bx.set_xlabel("normalised fibre length l_m / l_opt")
    bx.set_ylabel("force / F_max")
    bx.set_title("(B) Force-length curves and where the fibres work", fontsize=9)
    bx.legend(fontsize=7, loc="upper left")
    bx.grid(alpha=0.3)
    fig.tight_layout()
    write_png(fig, folder / f"{stem}.png")
