"""Drop the whole mouse onto the floor in MuJoCo, from its rest keyframe, and check the run as a user
should: not only for NaN but for MuJoCo's warnings, because after a bad step MuJoCo resets the state
silently and the run goes on from qpos0.

    .venv/bin/python examples/mujoco_drop.py [build/mouse] [seconds] [random excitation high, e.g. 0.3]

`mbuild simulate build/mouse --engine mujoco` does the same with more measurements."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import mujoco
import numpy as np


def run(build_dir: Path, seconds: float = 2.0, excite: float = 0.0, drop: float = 0.02, seed: int = 0) -> dict:
    m = mujoco.MjModel.from_xml_path(str(Path(build_dir) / f"{Path(build_dir).name}.xml"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("rest").id)  # rest pose, muscles at the resting activation
    d.qpos[2] += drop  # the rest keyframe stands 1 mm above the floor
    rng = np.random.default_rng(seed)
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    lo, hi = m.jnt_range[hinges].T
    worst, resample = 0.0, 0.0
    wall = time.perf_counter()
    while d.time < seconds:
        if excite and d.time >= resample:
            d.ctrl[:] = rng.uniform(0.0, excite, m.nu)  # resampled every 50 ms
            resample += 0.05
        mujoco.mj_step(m, d)
        if d.time > 0.05:
            q = d.qpos[m.jnt_qposadr[hinges]]
            worst = max(worst, float(np.max(np.maximum(lo - q, q - hi))))
    wall = time.perf_counter() - wall
    warnings = {mujoco.mjtWarning(i).name: d.warning[i].number for i in range(int(mujoco.mjtWarning.mjNWARNING))
                if d.warning[i].number}
    return {"seconds": float(d.time), "timestep": float(m.opt.timestep), "warnings": warnings,
            "finite": bool(np.isfinite(d.qpos).all()), "worst_limit_excess_deg": float(np.degrees(worst)),
            "pelvis_height_m": float(d.qpos[2]), "contacts": int(d.ncon), "realtime_factor": float(d.time / wall)}


if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse")
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0
    excite = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    r = run(folder, seconds, excite)
    print(f"MuJoCo, {r['seconds']:.2f} s at {r['timestep'] * 1e3:g} ms: warnings {r['warnings'] or 'none'}, "
          f"worst limit excess {r['worst_limit_excess_deg']:.2f} deg, pelvis at {r['pelvis_height_m'] * 1e3:.1f} mm, "
          f"{r['contacts']} contacts, realtime factor {r['realtime_factor']:.2f}")
