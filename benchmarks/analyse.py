"""Wall time of `mbuild analyse all` on the built mouse, step by step, beside the machine's load
(the analyses are single-threaded numpy and matplotlib; on a shared 2-core machine other work
slows them).

    .venv/bin/python benchmarks/analyse.py [--recipe recipes/mouse.yaml] [--build build/mouse] [--json out.json]

Runs on a copy of the built folder, so build/mouse is left as it is. The goal: at most 3 minutes."""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

from mbuild.apps import analyse as steps

GOAL_S = 180.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--recipe", default="recipes/mouse.yaml")
    ap.add_argument("--build", default="build/mouse")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mbuild-analyse-") as tmp:
        folder = Path(tmp) / Path(args.build).name
        shutil.copytree(args.build, folder)
        t0 = time.perf_counter()
        times = steps.run(Path(args.recipe), folder, log=lambda s: print(s, flush=True))
        total = time.perf_counter() - t0
    print(f"\n{'step':<14} {'s':>7}")
    for name, (_, dt) in times.items():
        print(f"{name:<14} {dt:7.1f}")
    print(f"{'total':<14} {total:7.1f}  (goal <= {GOAL_S:.0f} s: {'met' if total <= GOAL_S else 'NOT met'}; "
          f"load average {load0:.2f} before, {os.getloadavg()[0]:.2f} after, {os.cpu_count()} CPUs)")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": platform.platform(), "cpus": os.cpu_count(),
                                               "load_before": load0, "total_s": total,
                                               "steps": {k: dt for k, (_, dt) in times.items()}}, indent=1) + "\n")


if __name__ == "__main__":
    main()
