"""Moment arms and moments over each DoF's range, per muscle and DoF it spans (others at the zero pose).

moment arm r = dl_mt/dq (the paper's eq. 2, in m/rad); moment at full activation, isometric,
tau = -F_t r (N m): a muscle's tension F_t shortens it, so it turns the DoF the way that shortens it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.core.model import Model
from mbuild.validate.muscles import cases
from mbuild.core.figures import pyplot, write_csv, write_png


def compute(model: Model, n: int = 25) -> list[dict]:
    kin = Kinematics(model)
    names = model.dof_names()
    rows = []
    for m, dof, Q in cases(model, n):
        L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
        r = dL[:, 0, names.index(dof)]
        F = hill.tendon_force(1.0, L[:, 0], 0.0, m.f_max, m.l_opt, m.l_slack, m.pennation)
        lm, _ = hill.fibre_geometry(L[:, 0], m.l_opt, m.l_slack, m.pennation)
        for k in range(n):
            rows.append({"muscle": m.name, "dof": dof, "angle_deg": float(np.degrees(Q[k, names.index(dof)])),
                         "l_mt_m": float(L[k, 0]), "moment_arm_m": float(r[k]),
                         "norm_fibre_length": float(lm[k] / m.l_opt), "tendon_force_N": float(F[k]),
                         "moment_Nm": float(-F[k] * r[k])})
    return rows


def write(rows: list[dict], folder: Path, progress=None) -> list[Path]:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / "moment_arms.csv", digits=9)
    by_muscle: dict[str, dict[str, list[dict]]] = {}
    for r in rows:
        by_muscle.setdefault(r["muscle"], {}).setdefault(r["dof"], []).append(r)
    written = [folder / "moment_arms.csv"]
    for i, (muscle, dofs) in enumerate(by_muscle.items()):
        fig, axes = plt.subplots(2, len(dofs), figsize=(3.2 * len(dofs), 5), squeeze=False, sharex="col")
        for c, (dof, rs) in enumerate(dofs.items()):
            a = [r["angle_deg"] for r in rs]
            axes[0, c].plot(a, [r["moment_arm_m"] * 1e3 for r in rs], color="C0")
            axes[1, c].plot(a, [r["moment_Nm"] * 1e3 for r in rs], color="C3")
            axes[0, c].set_title(dof, fontsize=9)
            axes[1, c].set_xlabel("angle (deg)")
            for ax in axes[:, c]:
                ax.axhline(0, color="0.7", lw=0.8)
                ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel("moment arm dl/dq (mm)")
        axes[1, 0].set_ylabel("moment at a=1 (mN m)")
        fig.suptitle(f"{muscle}: moment arm and isometric moment over each DoF's range")
        fig.tight_layout()
        write_png(fig, folder / f"{muscle}.png", dpi=90)
        written.append(folder / f"{muscle}.png")
        if progress:
            progress(i + 1, len(by_muscle), muscle)
    return written
