"""Realtime factor of the built mouse in each engine, at each file's own timestep, measured in one run
(so the ratios compare like with like on this machine): a drop from the rest pose with the muscles
at their resting activation, and the same under random excitation.

    .venv/bin/python benchmarks/simulate.py [--mujoco build/mouse] [--pybullet build/mouse-pybullet]
                                            [--opensim build/mouse] [--json out.json]

The goal for MuJoCo is a realtime factor of at least 1 on this 2-core machine, and at least 0.13 of
dm_control's rodent's in the same run (issue 16). The peers (dm_control's rodent, MyoSuite's myoLegs)
are measured beside the mouse from one process on one MuJoCo build, each resting on a floor, with
MuJoCo's per-stage timers; a peer that is not installed (or, MyoSuite, whose myo_sim assets its wheel
does not ship) is listed as skipped with the reason.

    .venv/bin/python benchmarks/simulate.py --table docs/simulation.md

writes the comparison into docs/simulation.md's generated block (<!-- bench-simulate:begin --> ...
<!-- bench-simulate:end -->); any other path gets the table alone."""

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


PEER_STEPS = 2000  # stepped after a warm-up of WARMUP steps, each model resting on a floor
WARMUP = 500
STAGES = ("step", "position", "velocity", "actuation", "constraint", "advance", "pos_kinematics",
          "pos_inertia", "pos_collision", "pos_make")


def _warm(m, d, ctrl, warmup: int) -> None:
    """`warmup` steps, then MuJoCo's timers zeroed: what is measured starts here."""
    import mujoco

    for _ in range(warmup):
        if ctrl is not None:
            d.ctrl[:] = ctrl(d)
        mujoco.mj_step(m, d)
    for i in range(int(mujoco.mjtTimer.mjNTIMER)):
        d.timer[i].duration, d.timer[i].number = 0.0, 0


def _timed_steps(m, d, ctrl, n: int) -> tuple[float, float]:
    """Wall and CPU seconds of `n` mj_step calls (the controller's time left out)."""
    import mujoco

    wall = cpu = 0.0
    for _ in range(n):
        if ctrl is not None:
            d.ctrl[:] = ctrl(d)
        t0, c0 = time.perf_counter(), time.process_time()
        mujoco.mj_step(m, d)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
    return wall, cpu


def _figures(m, d, n: int, wall: float, cpu: float) -> dict:
    """Realtime factors and MuJoCo's own per-stage timers (us per step) of `n` steps that took
    `wall` and `cpu` seconds."""
    import mujoco

    timers = {mujoco.mjtTimer(i).name.replace("mjTIMER_", "").lower(): d.timer[i].duration / max(d.timer[i].number, 1) * 1e6
              for i in range(int(mujoco.mjtTimer.mjNTIMER)) if d.timer[i].number}
    warned = [mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING)) if d.warning[i].number]
    return {"nv": int(m.nv), "nu": int(m.nu), "dt_ms": float(m.opt.timestep * 1e3),
            "realtime_factor": n * m.opt.timestep / wall, "us_per_step": wall / n * 1e6,
            # the same on this process's CPU time: what the machine's load (other processes on its
            # cores) takes out of the wall-clock figure
            "realtime_factor_cpu": n * m.opt.timestep / max(cpu, 1e-12),
            "us_per_step_per_dof": wall / n * 1e6 / m.nv, "ncon": int(d.ncon), "nM": int(m.nM),
            "per_step_us": {k: timers[k] for k in STAGES if k in timers}, "warnings": warned}


def step_profile(m, d, steps: int = PEER_STEPS, warmup: int = WARMUP, ctrl=None) -> dict:
    """Realtime factor and MuJoCo's own per-stage timers (us per step) of `steps` steps from d."""
    _warm(m, d, ctrl, warmup)
    return _figures(m, d, steps, *_timed_steps(m, d, ctrl, steps))


ROUNDS = 10  # the models take turns, PEER_STEPS / ROUNDS steps each, so the machine's load falls on all alike


def interleaved(setups: dict, steps: int = PEER_STEPS, warmup: int = WARMUP, rounds: int = ROUNDS) -> dict:
    """step_profile's figures for every (m, d, ctrl) in `setups`, measured in turns: on a shared machine
    a load that comes and goes then slows every model alike instead of whichever ran at the time."""
    acc = {}
    for name, (m, d, ctrl) in setups.items():
        _warm(m, d, ctrl, warmup)
        acc[name] = [0.0, 0.0]
    per = max(1, steps // rounds)
    for _ in range(rounds):
        for name, (m, d, ctrl) in setups.items():
            wall, cpu = _timed_steps(m, d, ctrl, per)
            acc[name][0] += wall
            acc[name][1] += cpu
    n = per * rounds
    return {name: {**_figures(m, d, n, *acc[name]), "steps": n, "rounds": rounds}
            for name, (m, d, ctrl) in setups.items()}


def rodent():
    """dm_control's rodent walker (the model mice are usually simulated with) on a plane."""
    import mujoco
    from dm_control import mjcf
    from dm_control.locomotion.walkers import rodent as dm_rodent

    arena = mjcf.RootElement()
    arena.worldbody.add("geom", type="plane", size=[1, 1, 0.1])
    frame = arena.attach(dm_rodent.Rat().mjcf_model)
    frame.add("freejoint")
    m = mujoco.MjModel.from_xml_string(arena.to_xml_string(), arena.get_assets())
    d = mujoco.MjData(m)
    d.qpos[2] = 0.05
    return m, d


def myolegs():
    """MyoSuite's myoLegs (80 muscles, two legs on a rigid torso) on its plane."""
    import mujoco
    import myosuite

    path = Path(myosuite.__file__).parent / "envs" / "myo" / "assets" / "leg" / "myolegs_with_torso_plane.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    if m.nkey:
        mujoco.mj_resetDataKeyframe(m, d, 0)
    return m, d


def peers(setups: dict | None = None) -> dict:
    """The peers in this run, or why one is missing; with `setups` (name -> (m, d, ctrl)), the peers'
    models are added to it for `interleaved` instead of being measured here."""
    out = {}
    for name, make in (("dm_control rodent", rodent), ("MyoSuite myoLegs", myolegs)):
        try:
            m, d = make()
        except ModuleNotFoundError as e:
            why = {"myosuite": "MyoSuite is not installed (and its wheel does not ship the myo_sim models "
                               "myoLegs needs: it fetches them at run time)",
                   "dm_control": "dm_control is not installed (pip install '.[bench]')"}
            out[name] = {"skipped": why.get(e.name, f"{e.name} is not installed")}
            continue
        except Exception as e:  # installed, but its models are not there
            out[name] = {"skipped": f"{type(e).__name__}: {str(e).splitlines()[0][:160]}"}
            continue
        if setups is not None:
            setups[name] = (m, d, None)
        else:
            out[name] = step_profile(m, d)
    return out


def mouse_setup(folder: Path, controller: bool = False):
    """(m, d, ctrl) of the built mouse as the peers are measured: from its rest keyframe on the floor,
    muscles at their resting control (or the stand controller's)."""
    import mujoco

    from mbuild.apps.simulate import mujoco as sm
    from mbuild.apps.simulate.stand import Stand

    _, m = sm.load(folder)
    d = sm.start(m, drop=None)
    ctl = Stand(m, d, sm.paw_bodies(m)).ctrl if controller and sm.paw_bodies(m) else None
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.act[:] = d.qpos, d.act
    d2.ctrl[:] = d.ctrl
    return m, d2, ctl


def mouse_profile(folder: Path, controller: bool = False) -> dict:
    """The built mouse as the peers are measured: from its rest keyframe on the floor, muscles at
    their resting control (or the stand controller's)."""
    import mujoco

    from mbuild.apps.simulate import mujoco as sm
    from mbuild.apps.simulate.stand import Stand

    _, m = sm.load(folder)
    d = sm.start(m, drop=None)
    ctl = Stand(m, d, sm.paw_bodies(m)).ctrl if controller and sm.paw_bodies(m) else None
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.act[:] = d.qpos, d.act
    d2.ctrl[:] = d.ctrl
    return step_profile(m, d2, ctrl=ctl)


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


BLOCK = ("<!-- bench-simulate:begin -->", "<!-- bench-simulate:end -->")


def table(rows: dict, out: dict) -> list[str]:
    """The mouse beside its peers as Markdown lines: one run, one process, one MuJoCo build."""
    import mujoco

    lines = [f"Measured by `benchmarks/simulate.py --table` on {out['machine']} ({out['date']}, MuJoCo "
             f"{mujoco.__version__}), every model resting on a floor and stepped {PEER_STEPS} times after "
             f"{WARMUP}, in one process, taking turns ({ROUNDS} rounds) so that the shared machine's load falls on all alike (do not edit by hand). RTF: simulated over wall-clock time; CPU RTF: "
             "over this process's CPU time (the wall clock also counts what other processes on the shared "
             "cores take).", "",
             "| model | nv | dt (ms) | RTF | CPU RTF | µs per step per DoF | position | constraint | advance (µs/step) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        if "skipped" in r:
            lines.append(f"| {name} | — | — | — | — | — | skipped: {r['skipped'][:160]} | | |")
            continue
        t = r["per_step_us"]
        lines.append(f"| {name} | {r['nv']} | {r['dt_ms']:.3g} | {r['realtime_factor']:.2f} | "
                     f"{r.get('realtime_factor_cpu', float('nan')):.2f} | {r['us_per_step_per_dof']:.1f} | "
                     f"{t.get('position', 0):.0f} | {t.get('constraint', 0):.0f} | {t.get('advance', 0):.0f} |")
    ref = rows.get("dm_control rodent", {}).get("realtime_factor")
    mine = rows.get("mouse.xml (stand controller)", {}).get("realtime_factor")
    if ref and mine:
        lines += ["", f"mouse.xml (stand controller) at {mine / ref:.3f} of the rodent's realtime factor in this run."]
    return lines


def write_table(path: Path, lines: list[str]) -> None:
    """Into the generated block of a Markdown page that has one (docs/simulation.md), else the file."""
    block = "\n".join([BLOCK[0], "", *lines, "", BLOCK[1]])
    text = path.read_text() if path.is_file() else ""
    if BLOCK[0] in text and BLOCK[1] in text:
        head, rest = text.split(BLOCK[0], 1)
        text = head + block + rest.split(BLOCK[1], 1)[1]
    elif path.suffix == ".md" and text:
        raise SystemExit(f"{path} has no {BLOCK[0]} ... {BLOCK[1]} block to fill")
    else:
        text = block + "\n"
    path.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mujoco", default="build/mouse")
    ap.add_argument("--pybullet", default="build/mouse-pybullet")
    ap.add_argument("--opensim", default="build/mouse")
    ap.add_argument("--locomotion", default="build/mouse-locomotion")
    ap.add_argument("--json", default=None)
    ap.add_argument("--table", action="append", default=[], help="also write the MuJoCo comparison as a Markdown "
                    "table into the bench-simulate block of this page (docs/simulation.md, README.md; repeatable)")
    ap.add_argument("--peers-only", action="store_true", help="only the mouse beside its peers (no engine runs)")
    args = ap.parse_args()
    folders = {"mujoco": Path(args.mujoco), "pybullet": Path(args.pybullet), "opensim": Path(args.opensim)}
    out = {"machine": f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} cores",
           "date": time.strftime("%Y-%m-%d"), "runs": []}
    for engine, runs in ({} if args.peers_only else RUNS).items():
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
    if folders["pybullet"].is_dir() and not args.peers_only:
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
    if folders["mujoco"].is_dir() and not args.peers_only:
        out["mujoco_profile"] = mujoco_profile(folders["mujoco"])
        prof = out["mujoco_profile"]["per_step_us"]
        print("MuJoCo per step (us): " + ", ".join(f"{k} {v:.0f}" for k, v in prof.items()
                                                   if k in ("step", "position", "constraint", "velocity", "actuation", "advance")))
        best = max(r["realtime_factor"] for r in out["runs"] if r["engine"] == "mujoco")
        print(f"MuJoCo realtime factor goal >= 1: {'met' if best >= 1 else 'not met'} (best {best:.2f})")
    # the mouse beside its peers, one process, one MuJoCo build, each model resting on a floor
    setups = {}
    for label, folder, ctl in (("mouse.xml (stand controller)", folders["mujoco"], True),
                               ("mouse.xml (muscles at rest)", folders["mujoco"], False),
                               ("mouse-locomotion.xml (stand controller)", Path(args.locomotion), True)):
        if folder.is_dir():
            setups[label] = mouse_setup(folder, controller=ctl)
    skipped = peers(setups)
    rows = interleaved(setups)
    rows.update(skipped)
    out["peers"] = rows
    print(f"{'model':40s} {'nv':>4s} {'dt ms':>6s} {'RTF':>6s} {'us/step/DoF':>11s}  per step (us): "
          + ", ".join(STAGES[1:6]))
    for name, r in rows.items():
        if "skipped" in r:
            print(f"{name:40s} skipped ({r['skipped']})")
            continue
        print(f"{name:40s} {r['nv']:4d} {r['dt_ms']:6.3g} {r['realtime_factor']:6.2f} {r['us_per_step_per_dof']:11.1f}  "
              + ", ".join(f"{r['per_step_us'].get(k, 0):.0f}" for k in STAGES[1:6]))
    ref = rows.get("dm_control rodent", {}).get("realtime_factor")
    mine = rows.get("mouse.xml (stand controller)", {}).get("realtime_factor")
    if ref and mine:
        print(f"mouse.xml / rodent realtime factor: {mine / ref:.3f} (issue 16 asks >= 0.13, and >= 1 absolute)")
    for page in args.table:
        write_table(Path(page), table(rows, out))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
