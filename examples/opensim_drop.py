"""Drop the whole mouse (mouse.osim) onto the floor in OpenSim: paw contact spheres against a ground
half-space, muscles at the resting activation or random excitations.

    .venv/bin/python examples/opensim_drop.py [build/mouse] [seconds] [excitation high]

The steps (drop height from the lowest paw sphere, one PrescribedController per muscle, the
integrator the recipe chose, integration in 5 ms chunks with the state checked after each) are in
mbuild/simulate/opensim.py, which `mbuild simulate --engine opensim` runs. OpenSim's variable-step
integrator resolves the stiff paw contacts in microsecond steps: expect seconds per 10 ms."""

from __future__ import annotations

import sys
from pathlib import Path

from mbuild.apps.simulate import run

if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse")
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 0.05
    high = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    result = run(folder, "opensim", seconds, f"random:{high}:0.05" if high else None, log=print)
    print("\n".join(result.lines()))
