"""Activate one forelimb muscle in MuJoCo and watch the elbow move the way its moment arm says.

    .venv/bin/python examples/mujoco_elbow.py [build/mouse] [R_BBS]

The whole mouse is simulated with gravity off. The other muscles' actuators are switched off
(gear 0), because their passive forces would act too: the stretched triceps alone extend the elbow.
The chosen MJCF muscle actuator is driven at full excitation."""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np


def run(build_dir: Path, muscle: str, steps: int = 200) -> dict:
    m = mujoco.MjModel.from_xml_path(str(Path(build_dir) / "mouse.xml"))
    m.opt.gravity[:] = 0.0
    chosen = m.actuator(muscle).id
    for a in range(m.nu):
        if a != chosen:
            m.actuator_gear[a, 0] = 0.0
    d = mujoco.MjData(m)
    elbow = m.joint("RElbow_flexion")
    lo, hi = m.jnt_range[elbow.id]
    d.qpos[elbow.qposadr[0]] = 0.5 * (lo + hi)
    mujoco.mj_forward(m, d)
    q0 = float(d.qpos[elbow.qposadr[0]])
    d.ctrl[m.actuator(muscle).id] = 1.0
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return {"start_rad": q0, "end_rad": float(d.qpos[elbow.qposadr[0]]), "seconds": float(d.time)}


if __name__ == "__main__":
    build_dir = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse")
    muscle = sys.argv[2] if len(sys.argv) > 2 else "R_BBS"
    r = run(build_dir, muscle)
    print(f"{muscle}: elbow {np.degrees(r['start_rad']):.2f} -> {np.degrees(r['end_rad']):.2f} deg in MuJoCo")
