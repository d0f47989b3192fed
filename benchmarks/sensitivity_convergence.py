"""How many Sobol base samples N the first-order indices of Fig. 9 need before every 95 % interval
is narrower than 0.05, and what that costs: the widest interval at fixed N, then the converged
analysis (N raised per muscle-DoF pair and per analysis), with CPU and wall time.

    .venv/bin/python benchmarks/sensitivity_convergence.py [--fixed 1024,4096] [--joints paper|all]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.analysis import sensitivity as sa
    from mbuild.analysis.fig7 import FIGURE_JOINTS

    ap = argparse.ArgumentParser()
    ap.add_argument("--fixed", default="1024", help="comma-separated fixed N to report the widest interval at")
    ap.add_argument("--joints", choices=["paper", "all"], default="paper")
    args = ap.parse_args()
    model = pipeline.load(REPO / "recipes" / "mouse.yaml")[0]
    joints = FIGURE_JOINTS if args.joints == "paper" else None
    print(f"{len(sa.pairs(model, joints=joints))} muscle-DoF pairs ({args.joints} joints), target width {sa.CI_WIDTH}")
    for n in [int(x) for x in args.fixed.split(",") if x]:
        cpu, wall = time.process_time(), time.perf_counter()
        rows = sa.analyse(model, n_base=n, ci_width=None, joints=joints)
        w = np.array([r["max_ci_width"] for r in rows])
        print(f"fixed N = {n:6d}: widest interval {w.max():.3f}, median {np.median(w):.3f}, "
              f"{(w >= sa.CI_WIDTH).sum()} pairs above; {time.process_time() - cpu:.0f} s CPU, "
              f"{time.perf_counter() - wall:.0f} s wall")
    cpu, wall = time.process_time(), time.perf_counter()
    rows = sa.analyse(model, joints=joints)
    w = np.array([r["max_ci_width"] for r in rows])
    print(f"converged: widest interval {w.max():.4f}; {time.process_time() - cpu:.0f} s CPU, "
          f"{time.perf_counter() - wall:.0f} s wall")
    for key in ("n_geometry", "n_parameters"):
        print(f"  {key}: " + ", ".join(f"N={n}: {c} pairs" for n, c in sorted(Counter(r[key] for r in rows).items())))


if __name__ == "__main__":
    main()
