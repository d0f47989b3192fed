"""Sobol sensitivity (paper §II-D, Fig. 9), first-order indices with SALib:
- of each moment arm (RMS over the DoF's range) to the 3-D positions of P_WO and P_WI, the two
  attachment points of the segment that crosses the DoF, each varied within +-0.5 mm; reported as
  the sum of the x, y, z indices per point, as in the paper;
- of each isometric moment at a = 1 (RMS over the range) to F_max, l_opt, l_slack and alpha_o,
  each varied within +-10 %."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import muscle as hill
from ..kinematics import Kinematics, MusclePaths
from ..model import Model
from ..validate.muscles import cases
from .output import pyplot, write_csv, write_png


def crossing_segment(paths: MusclePaths, col: int) -> tuple[int, int] | None:
    """Indices (P_WO, P_WI) of the first segment whose ends move differently with DoF `col`."""
    moved = paths.kin.ancestry()[paths.body, col]
    for i in range(len(moved) - 1):
        if moved[i] != moved[i + 1]:
            return (i, i + 1) if not moved[i] else (i + 1, i)
    return None


def analyse(model: Model, n_poses: int = 25, n_base: int = 128, seed: int = 0, muscles=None, progress=None) -> list[dict]:
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    kin = Kinematics(model)
    names = model.dof_names()
    geo = {"num_vars": 6, "names": ["wo_x", "wo_y", "wo_z", "wi_x", "wi_y", "wi_z"], "bounds": [[-5e-4, 5e-4]] * 6}
    par = {"num_vars": 4, "names": ["f_max", "l_opt", "l_slack", "pennation"], "bounds": [[0.9, 1.1]] * 4}
    X_geo = sobol_sample.sample(geo, n_base, calc_second_order=False, seed=seed)
    X_par = sobol_sample.sample(par, n_base, calc_second_order=False, seed=seed)
    rows = []
    pairs = [(m, dof, Q) for m, dof, Q in cases(model, n_poses) if muscles is None or m.name in muscles]
    for k, (m, dof, Q) in enumerate(pairs):
        col = names.index(dof)
        paths = MusclePaths(kin, [m])
        seg = crossing_segment(paths, col)
        if seg is None:
            continue
        base = paths.local.copy()
        Y = np.empty(len(X_geo))
        for s, x in enumerate(X_geo):
            paths.local[seg[0]] = base[seg[0]] + x[:3]
            paths.local[seg[1]] = base[seg[1]] + x[3:]
            _, dL = paths.lengths_and_derivatives(Q)
            Y[s] = np.sqrt(np.mean(dL[:, 0, col] ** 2))
        paths.local[:] = base
        Sg = sobol_analyze.analyze(geo, Y, calc_second_order=False, seed=seed)["S1"]
        L, dL = paths.lengths_and_derivatives(Q)
        r = dL[:, 0, col]
        F = hill.tendon_force(1.0, L[:, 0][None, :], 0.0, m.f_max * X_par[:, :1], m.l_opt * X_par[:, 1:2],
                              m.l_slack * X_par[:, 2:3], m.pennation * X_par[:, 3:4])
        Z = np.sqrt(np.mean((F * r[None, :]) ** 2, axis=1))
        Sp = sobol_analyze.analyze(par, Z, calc_second_order=False, seed=seed)["S1"]
        rows.append({"muscle": m.name, "dof": dof, "P_WO": float(Sg[:3].sum()), "P_WI": float(Sg[3:].sum()),
                     "f_max": float(Sp[0]), "l_opt": float(Sp[1]), "l_slack": float(Sp[2]), "pennation": float(Sp[3]),
                     "rms_moment_arm_m": float(np.sqrt(np.mean(r ** 2)))})
        if progress:
            progress(k + 1, len(pairs), f"{m.name} / {dof}")
    return rows


def write(rows: list[dict], folder: Path) -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / "sensitivity.csv")
    cols = ["P_WO", "P_WI", "f_max", "l_opt", "l_slack", "pennation"]
    M = np.clip(np.array([[r[c] for c in cols] for r in rows]), 0, 1)
    fig, ax = plt.subplots(figsize=(5.5, 0.14 * len(rows) + 1.5))
    im = ax.imshow(M, aspect="auto", cmap="viridis", vmin=0, vmax=1)
    ax.set_xticks(range(len(cols)), ["P_WO\n(moment arm)", "P_WI\n(moment arm)", "F_max", "l_opt", "l_slack", "α_o"], fontsize=7)
    ax.set_yticks(range(len(rows)), [f"{r['muscle']} {r['dof']}" for r in rows], fontsize=5)
    ax.axvline(1.5, color="w", lw=2)
    fig.colorbar(im, ax=ax, label="first-order Sobol index")
    ax.set_title("Sensitivity of moment arms (left) and moments (right)", fontsize=9)
    fig.tight_layout()
    write_png(fig, folder / "sensitivity.png")
