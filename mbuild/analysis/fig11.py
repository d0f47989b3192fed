"""Paper Fig. 11: moments (a = 1, isometric) and moment arms of the hip flexors over hip flexion and
of the elbow muscles over elbow flexion, every other DoF at the rest pose; where a moment arm
changes sign (a zero crossing: the muscle's function flips within the range) it is marked and
listed. Crossings are bracketed on the sweep and solved on the kinematics engine (brentq)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.core.model import Model
from mbuild.analysis.fig7 import functions
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.analysis.sweeps import arm_and_moment, sweep_at_rest

# The paper's panels: (A, B) hip flexors, (C, D) elbow muscles.
PANELS = (
    ("RHip_flexion", ("AB", "GEM", "ILI", "OE", "OI", "PECT", "PMA", "PMI", "RF")),
    ("RElbow_flexion", ("AN", "BRA", "ECRL", "ECU", "TBL", "TBM", "TBO")),
)


def crossings(kin: Kinematics, m, dof: str, Q: np.ndarray, arm: np.ndarray) -> list[float]:
    """Angles (rad) where the signed moment arm changes sign between consecutive poses of Q."""
    col = kin.dof_names.index(dof)
    paths = MusclePaths(kin, [m])

    def f(q):
        x = Q[0].copy()
        x[col] = q
        return -paths.lengths_and_derivatives(x[None])[1][0, 0, col]

    out = []
    for k in np.flatnonzero(np.sign(arm[:-1]) * np.sign(arm[1:]) < 0):
        out.append(float(brentq(f, Q[k, col], Q[k + 1, col], xtol=1e-10)))
    return out


def compute(model: Model, n: int = 121, panels=PANELS) -> tuple[list[dict], list[dict]]:
    """(curves, crossings): the sweep of each muscle and every sign change of its moment arm."""
    kin = Kinematics(model)
    curves, zeros = [], []
    for dof, short in panels:
        plus, minus = functions(dof)
        for s in short:
            name = f"{dof[0]}_{s}"
            if name not in model.muscles:
                continue
            m = model.muscles[name]
            Q = sweep_at_rest(model, dof, n)
            arm, moment, force = arm_and_moment(kin, m, dof, Q)
            q = Q[:, kin.dof_names.index(dof)]
            curves += [{"muscle": name, "dof": dof, "angle_deg": float(np.degrees(a)), "moment_arm_m": float(r),
                        "moment_Nm": float(t), "tendon_force_N": float(F)} for a, r, t, F in zip(q, arm, moment, force)]
            for z in crossings(kin, m, dof, Q, arm):
                before = arm[np.searchsorted(q, z) - 1]
                zeros.append({"muscle": name, "dof": dof, "angle_deg": float(np.degrees(z)),
                              "from": plus if before > 0 else minus, "to": minus if before > 0 else plus})
    return curves, zeros


def write(curves: list[dict], zeros: list[dict], folder: Path) -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(curves, folder / "fig11_curves.csv", digits=9)
    write_csv(zeros or [{"muscle": "", "dof": "", "angle_deg": "", "from": "", "to": ""}], folder / "fig11.csv", digits=9)
    dofs = list(dict.fromkeys(c["dof"] for c in curves))
    fig, axes = plt.subplots(len(dofs), 2, figsize=(11, 3.6 * len(dofs)), squeeze=False, layout="constrained")
    letters = iter("ABCDEFGH")
    for k, dof in enumerate(dofs):
        muscles = list(dict.fromkeys(c["muscle"] for c in curves if c["dof"] == dof))
        for i, name in enumerate(muscles):
            rs = [c for c in curves if c["muscle"] == name]
            a = [c["angle_deg"] for c in rs]
            style = {"color": f"C{i % 10}", "ls": "-" if i < 10 else "--", "label": name[2:]}
            axes[k, 0].plot(a, [c["moment_Nm"] * 1e3 for c in rs], **style)
            axes[k, 1].plot(a, [c["moment_arm_m"] * 1e3 for c in rs], **style)
            for z in (z for z in zeros if z["muscle"] == name):
                for ax in axes[k]:
                    ax.plot([z["angle_deg"]], [0.0], "o", mfc="none", color=style["color"], ms=7)
        plus, minus = functions(dof)
        for ax, what in zip(axes[k], ("moment at a = 1 (mN m)", "moment arm (mm)")):
            ax.axhline(0, color="0.5", lw=0.8)
            ax.grid(alpha=0.3)
            ax.set_xlabel(f"{dof} (deg); others at the rest pose")
            ax.set_ylabel(f"{what}\n+ {plus} / - {minus}", fontsize=8)
            ax.set_title(f"({next(letters)}) {what.split(' (')[0]}: {dof}", fontsize=9)
        axes[k, 1].legend(fontsize=7, ncol=2)
    fig.suptitle("Fig. 11: moments and moment arms; circles mark the zero crossings (fig11.csv)", fontsize=10)
    write_png(fig, folder / "fig11.png", dpi=100)


def make(model: Model, folder: Path, progress=None) -> dict:
    curves, zeros = compute(model)
    write(curves, zeros, folder)
    if progress:
        progress(1, 1, "fig11")
    return {"figure": str(Path(folder) / "fig11.png"), "csv": str(Path(folder) / "fig11.csv"),
            "muscles": len({c["muscle"] for c in curves}), "zero_crossings": len(zeros),
            "crossing": [f"{z['muscle']} {z['dof']} {z['angle_deg']:.1f} deg ({z['from']} -> {z['to']})" for z in zeros]}
