"""Realtime factor of the built mouse in each engine, at each file's own timestep, measured in one run
(so the ratios compare like with like on this machine): a drop from the rest pose with the muscles
at their resting activation, and the same under random excitation.

    .venv/bin/python benchmarks/simulate.py [--mujoco build/mouse] [--pybullet build/mouse-pybullet]
                                            [--opensim build/mouse] [--json out.json]

The goal for MuJoCo is a realtime factor of at least 1 on this 2-core machine."""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from mbuild.apps.simulate import run

RUNS = {  # engine -> (seconds, excitation) pairs; OpenSim's variable step makes long runs costly
    "mujoco": [(2.0, None), (0.5, "random:0.3:0.05")],
    "pybullet": [(2.0, None), (0.5, "random:0.3:0.05")],
    "opensim": [(0.05, None)],
}


def mujoco_profile(folder: Path, steps: int = 400) -> dict:
    """Where MuJoCo's step time goes (its own timers), after the drop has landed."""
    import mujoco

    from mbuild.apps.simulate import mujoco as sm

    _, m = sm.load(folder)
    d = sm.start(m, drop=0.0)
    for _ in range(steps):
        mujoco.mj_step(m, d)
    timers = {mujoco.mjtTimer(i).name.replace("mjTIMER_", "").lower(): d.timer[i].duration / max(d.timer[i].number, 1)
              for i in range(int(mujoco.mjtTimer.mjNTIMER)) if d.timer[i].number}
    return {"per_step_us": {k: v * 1e6 for k, v in timers.items()}, "nv": int(m.nv), "nu": int(m.nu),
            "ncon_end": int(d.ncon), "nefc_end": int(d.nefc)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mujoco", default="build/mouse")
    ap.add_argument("--pybullet", default="build/mouse-pybullet")
    ap.add_argument("--opensim", default="build/mouse")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    folders = {"mujoco": Path(args.mujoco), "pybullet": Path(args.pybullet), "opensim": Path(args.opensim)}
    out = {"machine": f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} cores",
           "date": time.strftime("%Y-%m-%d"), "runs": []}
    for engine, runs in RUNS.items():
        if not folders[engine].is_dir():
            print(f"{engine:9s} skipped: {folders[engine]} is not built")
            continue
        for seconds, excite in runs:
            r = run(folders[engine], engine, seconds, excite, log=lambda s: None)
            row = {"engine": engine, "seconds": seconds, "excitation": excite or "rest", **
                   {k: v for k, v in r.as_dict().items() if k in ("timestep", "steps", "wall_s", "realtime_factor",
                                                                 "stable", "max_limit_excess_deg", "worst_joint",
                                                                 "mean_link_speed_m_s", "warnings")}}
            out["runs"].append(row)
            print(f"{engine:9s} {seconds:5.2f} s {row['excitation']:16s} step {r.timestep * 1e3:6.3g} ms  "
                  f"wall {r.wall_s:7.2f} s  realtime factor {r.realtime_factor:6.3f}  "
                  f"{'stable' if r.stable else 'UNSTABLE'}, limits +{r.max_limit_excess_deg:.1f} deg")
    if folders["pybullet"].is_dir():
        # the same 35-DoF reduced model in MuJoCo: what the size of the model costs
        r = run(folders["pybullet"], "mujoco", 2.0, None, log=lambda s: None)
        out["mujoco_reduced"] = {"realtime_factor": r.realtime_factor, "stable": r.stable,
                                 "nv_note": "recipes/mouse-pybullet.yaml, 35 DoFs"}
        print(f"{'mujoco':9s} {2.0:5.2f} s {'rest':16s} step {r.timestep * 1e3:6.3g} ms  wall {r.wall_s:7.2f} s  "
              f"realtime factor {r.realtime_factor:6.3f}  (the 35-DoF pybullet variant)")
    ref = {row["excitation"]: row["realtime_factor"] for row in out["runs"] if row["engine"] == "mujoco"}
    for row in out["runs"]:
        base = ref.get(row["excitation"]) or ref.get("rest")
        if base and row["engine"] != "mujoco":
            row["vs_mujoco"] = row["realtime_factor"] / base
            print(f"{row['engine']:9s} {row['excitation']:16s} {base / row['realtime_factor']:8.1f}x slower than MuJoCo")
    if folders["mujoco"].is_dir():
        out["mujoco_profile"] = mujoco_profile(folders["mujoco"])
        prof = out["mujoco_profile"]["per_step_us"]
        print("MuJoCo per step (us): " + ", ".join(f"{k} {v:.0f}" for k, v in prof.items()
                                                   if k in ("step", "position", "constraint", "velocity", "actuation", "advance")))
        best = max(r["realtime_factor"] for r in out["runs"] if r["engine"] == "mujoco")
        print(f"MuJoCo realtime factor goal >= 1: {'met' if best >= 1 else 'not met'} (best {best:.2f})")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
