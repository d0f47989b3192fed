"""Operating range of each muscle's normalised fibre length over every pose of the DoFs it spans
(paper Fig. 8): corners and random poses inside their ranges, rigid tendon. A muscle whose range
lies below 1 works on the ascending limb only (no passive force); above 1, passively only."""

from __future__ import annotations

from pathlib import Path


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
    fig, ax = plt.subplots(figsize=(7, 0.2 * len(right) + 1.5))
    for i, r in enumerate(right):
        color = "C0" if r["group"] == "hindlimb" else "C1"
        ax.plot([r["min_norm_fibre_length"], r["max_norm_fibre_length"]], [i, i], color=color, lw=4,
                solid_capstyle="butt")
    ax.axvline(1.0, color="k", lw=0.8)
    ax.set_yticks(range(len(right)), [r["muscle"][2:] for r in right], fontsize=6)
    ax.set_xlabel("normalised fibre length l_m / l_opt (range over the DoFs spanned)")
    ax.set_title("Operating range of the fibres (blue hindlimb, orange forelimb; right side)", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    write_png(fig, folder / f"{stem}.png")
