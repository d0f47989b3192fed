"""Drop the whole mouse onto a plane in stock pybullet 3.2.7, muscles on (the Hill runtime at its
resting activation, or random excitations), motors off.

    .venv/bin/mbuild build recipes/mouse-pybullet.yaml      # 35 links: pybullet answers every query
    .venv/bin/python examples/pybullet_drop.py [build/mouse-pybullet] [seconds] [excitation high]

The steps themselves (plane, rest pose, lift, motors off, MuscleRuntime and LimitSprings every step,
the recipe's engine parameters) are in mbuild/simulate/pybullet.py, which `mbuild simulate` runs."""

from __future__ import annotations

import sys
from pathlib import Path

from mbuild.apps.simulate import run

if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse-pybullet")
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    high = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    result = run(folder, "pybullet", seconds, f"random:{high}:0.05" if high else None, log=lambda s: None)
    print("\n".join(result.lines()))
