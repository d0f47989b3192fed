"""`mbuild convert` on the shared OpenSim models (the seven of OpenSim's distribution and ToyLanding, a
contact model), timed beside OpenSim's own load of the
same file, with the validation's counts over all of them.

    .venv/bin/python benchmarks/convert.py [--out build/convert] [--data DATA_ROOT] [--repeat 3]

OpenSim's load is `opensim.Model(path); initSystem()`, the best of --repeat runs; the conversion is
timed once, in this process, from the .osim to every output; the validation against OpenSim that
follows is timed apart. Each model's report lands in OUT/<stem>/report/."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MODELS = ["Arm26/arm26.osim", "Gait2354_Simbody/gait2354_simbody.osim",
          "Gait2392_Simbody/gait2392_thelen2003muscle.osim", "Rajagopal/Rajagopal2016.osim",
          "Leg6Dof9Musc/leg6dof9musc.osim", "WristModel/wrist.osim", "Tug_of_War/Tug_of_War_Millard.osim",
          "ToyLanding/ToyLandingModel.osim"]
GOAL_S = 60.0  # each conversion (the validation apart) within this, on this machine


def opensim_load_time(path: Path, repeat: int) -> float:
    import opensim

    opensim.Logger.setLevelString("error")
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        m = opensim.Model(str(path))
        m.initSystem()
        best = min(best, time.perf_counter() - t)
    return best


def convert_one(path: Path, out: Path) -> dict:
    """Convert, then validate into OUT/report; returns the validation result with the conversion and
    validation times in it, or {'error': ...}."""
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate
    from mbuild.core.errors import MbuildError

    t = time.perf_counter()
    try:
        summary = convert(path, out, validate=False)  # validated below, timed apart from the conversion
    except MbuildError as e:
        return {"error": e.format(), "conversion_time_s": time.perf_counter() - t}
    elapsed = time.perf_counter() - t
    t = time.perf_counter()
    result = validate(path, out / f"{path.stem}.xml", out / "report", conversion_time=elapsed)
    result["validation_time_s"] = time.perf_counter() - t
    result["conversion_cpu_s"] = summary["timings_s"]["total_cpu"]  # this process alone (the cores are shared)
    return result


def totals(results: dict[str, dict]) -> dict:
    ok = [r for r in results.values() if "error" not in r]
    n = sum(r["counts"]["pairs"] for r in ok)
    within = sum(r["counts"]["pairs_within_bar"] for r in ok)
    myo = sum(r["counts"]["pairs_myoconverter_pass"] for r in ok)
    nc = sum(r["counts"].get("pairs_combined", 0) for r in ok)
    wc = sum(r["counts"].get("pairs_within_bar_combined", 0) for r in ok)
    return {"pairs_combined": nc, "within_bar_combined": wc,
            "within_bar_combined_pct": 100.0 * wc / nc if nc else 0.0, "models": len(results), "converted": len(ok), "pairs": n, "within_bar": within,
            "myoconverter_pass": myo, "within_bar_pct": 100.0 * within / n if n else 0.0,
            "myoconverter_pct": 100.0 * myo / n if n else 0.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(REPO / "build" / "convert"))
    ap.add_argument("--data", default=None, help="data root (default: mbuild's)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default=None, help="comma-separated model stems (default: all)")
    args = ap.parse_args(argv)
    from mbuild.inputs.sources import DEFAULT_DATA_ROOT

    root = Path(args.data or DEFAULT_DATA_ROOT) / "opensim-models"
    results, loads = {}, {}
    print(f"{'model':34s} {'OpenSim load':>12s} {'convert':>9s} {'CPU':>7s} {'ratio':>7s} {'pairs in bar':>14s} "
          f"{'MyoConverter':>13s} {'combined poses':>15s} {'frames (m)':>11s} {'uncoupled':>10s} {'validation':>10s} {'both':>7s}")
    only = set(args.only.split(",")) if args.only else None
    for rel in MODELS:
        path = root / rel
        if only is not None and path.stem not in only:
            continue
        loads[path.stem] = opensim_load_time(path, args.repeat)
        r = convert_one(path, Path(args.out) / path.stem)
        results[path.stem] = r
        t = r["conversion_time_s"]
        if "error" in r:
            print(f"{path.stem:34s} {loads[path.stem]:11.2f}s {t:8.2f}s {'':>7s} FAILED: {r['error'][:200]}")
            continue
        c = r["counts"]
        print(f"{path.stem:34s} {loads[path.stem]:11.2f}s {t:8.2f}s {r['conversion_cpu_s']:6.2f}s {t / loads[path.stem]:6.1f}x "
              f"{c['pairs_within_bar']:>6d}/{c['pairs']:<7d} {c['pairs_myoconverter_pass']:>6d}/{c['pairs']:<6d} "
              f"{c.get('pairs_within_bar_combined', 0):>7d}/{c.get('pairs_combined', 0):<7d} "
              f"{r['frames']['max_dp_m']:11.2e} {r['frames']['max_dp_uncoupled_m']:10.2e} {r['validation_time_s']:9.1f}s {t + r['validation_time_s']:6.1f}s")
    s = totals(results)
    print(f"\n{s['converted']}/{s['models']} models converted; {s['within_bar']}/{s['pairs']} pairs "
          f"({s['within_bar_pct']:.1f} %) within RMS <= max(5 % of peak, 0.1 mm); MyoConverter's check "
          f"(every sample within 1 mm or 5 %): {s['myoconverter_pass']}/{s['pairs']} ({s['myoconverter_pct']:.1f} %); "
          f"at random combined poses against OpenSim's -dL/dq: {s['within_bar_combined']}/{s['pairs_combined']} "
          f"({s['within_bar_combined_pct']:.1f} %)")
    over = [k for k, r in results.items() if r["conversion_time_s"] > GOAL_S]
    print(f"conversions over {GOAL_S:.0f} s: " + (", ".join(over) if over else "none"))
    slow = [k for k, r in results.items()
            if r["conversion_time_s"] + r.get("validation_time_s", 0.0) > 60.0]
    if slow:
        print("over 60 s with the validation: " + ", ".join(slow))
    return 0 if s["converted"] == s["models"] else 1


if __name__ == "__main__":
    sys.exit(main())
