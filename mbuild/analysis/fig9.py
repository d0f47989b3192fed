"""Paper Fig. 9 as `analyse all` makes it: fig9.png and fig9.csv, the first-order Sobol indices of
the moment arms (attachments +-0.5 mm) and moments (parameters +-10 %) of every right-side muscle
over the DoFs of the paper's Fig. 9 joints, each converged until its 95 % interval is narrower
than 0.05 (mbuild.analysis.sensitivity)."""

from __future__ import annotations

from pathlib import Path

from mbuild.core.model import Model
from mbuild.analysis import sensitivity
from mbuild.analysis.fig7 import FIGURE_JOINTS


def make(model: Model, folder: Path, progress=None, n_base: int | None = None) -> dict:
    """`n_base`: one fixed Sobol N for every pair, not converged (the quick path of `analyse all`);
    the figure's title and fig9.json say the N and the widest interval it left."""
    if n_base is None:
        rows = sensitivity.analyse(model, joints=FIGURE_JOINTS, progress=progress)
    else:
        rows = sensitivity.analyse(model, joints=FIGURE_JOINTS, progress=progress, n_base=n_base, ci_width=None)
    sensitivity.write(rows, folder, stem="fig9")
    n = sorted({r[k] for r in rows for k in ("n_geometry", "n_parameters")})
    return {"figure": str(Path(folder) / "fig9.png"), "csv": str(Path(folder) / "fig9.csv"), "pairs": len(rows),
            "n_base_range": [n[0], n[-1]], "ci_width_target": sensitivity.CI_WIDTH,
            "max_ci_width": max(r["max_ci_width"] for r in rows),
            "converged_pairs": sum(r["max_ci_width"] < sensitivity.CI_WIDTH for r in rows)}
