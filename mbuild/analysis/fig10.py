"""Paper Fig. 10: how one muscle's moment arms (A-D) and moments (E-H) vary over each hip and knee
DoF it spans when its attachments and parameters vary as in the sensitivity analysis (Fig. 9):
P_WO or P_WI moved within +-0.5 mm (the Sobol samples of the attachment analysis, one point at a
time), and F_max, l_opt or l_slack within +-10 % (one at a time; alpha_o, to which no moment is
sensitive, is left out as in the paper). Bands are the range over the samples, the line the model's
own value; every other DoF at the rest pose. Default gracilis anterior (R_GA), any muscle by option."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics, MusclePaths, span
from mbuild.core.model import Model
from mbuild.analysis.fig7 import functions, joint_of
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.analysis.sensitivity import crossing_segment, perturbed_arms, perturbed_moments, samples
from mbuild.analysis.sweeps import sweep_at_rest

MUSCLE = "R_GA"
JOINTS = ("Hip", "Knee")  # the paper's panels; a muscle spanning neither shows all its DoFs
N_SAMPLES = 128  # Sobol base samples per band: 128 x 8 attachment, 128 x 6 parameter variants


def compute(model: Model, muscle: str = MUSCLE, n: int = 49, n_base: int = N_SAMPLES) -> list[dict]:
    if muscle not in model.muscles:
        raise MbuildError(f"unknown muscle {muscle!r}; the model has e.g. {', '.join(list(model.muscles)[:4])}",
                          key="--muscle")
    m = model.muscles[muscle]
    kin = Kinematics(model)
    names = model.dof_names()
    dofs = [d for d in span(model, m) if joint_of(d)[0] in JOINTS] or span(model, m)
    Xg = np.array(samples("geometry", n_base))
    Xp = np.array(samples("parameters", n_base))
    only = {"P_WO": Xg * [1, 1, 1, 0, 0, 0], "P_WI": Xg * [0, 0, 0, 1, 1, 1]}
    alone = {p: np.where(np.arange(4) == i, Xp, 1.0) for i, p in enumerate(("f_max", "l_opt", "l_slack"))}
    rows = []
    for dof in dofs:
        col = names.index(dof)
        Q = sweep_at_rest(model, dof, n)
        seg = crossing_segment(MusclePaths(kin, [m]), col)
        L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
        arm = -dL[:, 0, col]
        moment = perturbed_moments(m, L[:, 0], arm, np.ones((1, 4)))[0]
        bands = {}
        for point, X in only.items():
            A = perturbed_arms(kin, m, col, seg, Q, X) if seg is not None else arm[None]
            bands[point] = (A.min(0), A.max(0))
        for p, X in alone.items():
            T = perturbed_moments(m, L[:, 0], arm, X)
            bands[p] = (T.min(0), T.max(0))
        for k in range(n):
            row = {"muscle": muscle, "dof": dof, "angle_deg": float(np.degrees(Q[k, col])),
                   "moment_arm_m": float(arm[k]), "moment_Nm": float(moment[k])}
            for key, (lo, hi) in bands.items():
                unit = "m" if key.startswith("P_") else "Nm"
                row[f"{key}_min_{unit}"] = float(lo[k])
                row[f"{key}_max_{unit}"] = float(hi[k])
            rows.append(row)
    return rows


def write(rows: list[dict], folder: Path) -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / "fig10.csv", digits=9)
    dofs = list(dict.fromkeys(r["dof"] for r in rows))
    fig, axes = plt.subplots(2, len(dofs), figsize=(3.4 * len(dofs), 6.2), squeeze=False, layout="constrained")
    letters = iter("ABCDEFGHIJKLMNOP")
    panels = [(0, "moment_arm_m", 1e3, "moment arm (mm)", (("P_WO", "C0"), ("P_WI", "C1")), "m"),
              (1, "moment_Nm", 1e3, "moment at a = 1 (mN m)", (("f_max", "C2"), ("l_opt", "C3"), ("l_slack", "C4")), "Nm")]
    for row, key, scale, label, bands, unit in panels:
        for c, dof in enumerate(dofs):
            rs = [r for r in rows if r["dof"] == dof]
            a = [r["angle_deg"] for r in rs]
            ax = axes[row, c]
            for band, colour in bands:
                ax.fill_between(a, [r[f"{band}_min_{unit}"] * scale for r in rs], [r[f"{band}_max_{unit}"] * scale for r in rs],
                                color=colour, alpha=0.35, lw=0, label=f"{band} varied")
            ax.plot(a, [r[key] * scale for r in rs], color="k", lw=1.2, label="model")
            ax.axhline(0, color="0.6", lw=0.7)
            ax.grid(alpha=0.3)
            plus, minus = functions(dof)
            ax.set_title(f"({next(letters) if row == 0 else chr(ord('A') + len(dofs) + c)}) {dof}", fontsize=9)
            ax.set_xlabel(f"angle (deg); + {plus.split(' ', 1)[1]}", fontsize=8)
        axes[row, 0].set_ylabel(label)
        axes[row, 0].legend(fontsize=7)
    muscle = rows[0]["muscle"]
    fig.suptitle(f"Fig. 10: {muscle}: moment arms with P_WO or P_WI moved within ±0.5 mm (top), "
                 "moments with F_max, l_opt or l_slack within ±10 % (bottom)", fontsize=9)
    write_png(fig, folder / "fig10.png", dpi=100)


def make(model: Model, folder: Path, progress=None, muscle: str = MUSCLE) -> dict:
    rows = compute(model, muscle)
    write(rows, folder)
    if progress:
        progress(1, 1, "fig10")
    spread = {}
    for dof in dict.fromkeys(r["dof"] for r in rows):
        rs = [r for r in rows if r["dof"] == dof]
        spread[dof] = {p: max(r[f"{p}_max_m"] - r[f"{p}_min_m"] for r in rs) for p in ("P_WO", "P_WI")}
    return {"figure": str(Path(folder) / "fig10.png"), "csv": str(Path(folder) / "fig10.csv"), "muscle": muscle,
            "dofs": list(spread), "max_moment_arm_spread_m": spread}
