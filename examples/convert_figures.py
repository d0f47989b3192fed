"""Regenerate the README's table of `mbuild convert` on the shared OpenSim models (benchmarks/convert.py's), from the
conversions' own validation reports (converting any model whose report is missing, or all of them
with --fresh), so that its numbers are the code's as it is, never typed by hand.

    .venv/bin/python examples/convert_figures.py [--readme docs/converter.md] [--out build/convert] [--fresh]

Rewrites the block between the README's `<!-- convert:begin -->` and `<!-- convert:end -->`
markers (appends it if they are missing) and prints it."""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- convert:begin -->", "<!-- convert:end -->"
# models outside OpenSim's distribution, relative to the data root: shown in a table of their own,
# outside the seven's totals (issue 9's bar is over the seven)
OTHERS = ["charles-hindlimb/charles_hindlimb.osim"]


def _benchmark():
    spec = importlib.util.spec_from_file_location("convert_benchmark", REPO / "benchmarks" / "convert.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def results(out: Path, data_root: Path, fresh: bool, models: list[str]) -> dict[str, dict]:
    bench = _benchmark()
    found = {}
    for rel in models:
        path = data_root / rel
        report = out / path.stem / "report" / "validation.json"
        if fresh or not report.is_file():
            print(f"converting {path.name}", file=sys.stderr)
            found[path.stem] = bench.convert_one(path, out / path.stem)
        else:
            found[path.stem] = json.loads(report.read_text())
    return found


def _poses(res: dict[str, dict]) -> str:
    """The number of random combined poses the reports were validated at (each report's own)."""
    n = sorted({r["combined"]["n_poses"] for r in res.values() if "combined" in r})
    return " or ".join(str(k) for k in n) or "no"


def block(res: dict[str, dict], others: dict[str, dict]) -> str:
    totals = _benchmark().totals(res)
    lines = [BEGIN, "", "Produced by `examples/convert_figures.py` from the conversions' reports (do not edit by hand). "
             "A pair is one muscle and one coordinate that moves it; within the bar: RMS moment-arm error "
             "<= max(5 % of the pair's peak, 0.1 mm) against OpenSim over the coordinate's range. "
             "MyoConverter's check: every sample within 1 mm or 5 %.", "",
             "Body frame error: the largest over random poses, position and rotation; in brackets, over the "
             "bodies that no coupled joint (a MuJoCo joint equality, fitted where OpenSim has a spline) moves.", "",
             f"At {_poses(res)} random combined poses (every free coordinate at once; the conversion's own "
             "validation, its seed not the fit's), against OpenSim's -dL/dq; in brackets, "
             "the pairs out of reach of any continuous path, OpenSim's length jumping where a conditional path "
             "point switches (their RMS error at least sqrt(mean J^2) / range, above the bar: "
             "`mbuild/validate/continuity.py`).", "",
             "| model | bodies | coordinates | muscles | pairs within the bar | at combined poses | "
             "MyoConverter's check | max body frame error | conversion time |",
             "|---|---|---|---|---|---|---|---|---|"]
    header = lines[-2:]
    lines += _rows(res)
    ok = [r for r in res.values() if "error" not in r]
    n = sum(r["counts"]["pairs"] for r in ok)
    k = sum(r["counts"].get("pairs_within_bar_combined", 0) for r in ok)
    far = sum(r["counts"].get("pairs_out_of_reach_combined", 0) for r in ok)
    lines += ["", f"All models: {totals['within_bar']}/{totals['pairs']} pairs ({totals['within_bar_pct']:.1f} %) "
              f"within the bar; at combined poses {k}/{n} ({100.0 * k / max(n, 1):.1f} %), {far} out of reach of "
              f"any continuous path, {k}/{n - far} ({100.0 * k / max(n - far, 1):.1f} %) of the rest; "
              f"{totals['myoconverter_pass']}/{totals['pairs']} ({totals['myoconverter_pct']:.1f} %) "
              f"pass MyoConverter's check; {totals['converted']}/{totals['models']} models converted. "
              "The times are this machine's; `benchmarks/convert.py` sets them beside OpenSim's own load.", ""]
    if others:
        lines += ["Beyond OpenSim's distribution (" + ", ".join(f"`{k}`" for k in OTHERS) + "):", "", *header,
                  *_rows(others), ""]
    return "\n".join(lines + [END])


def _rows(res: dict[str, dict]) -> list[str]:
    lines = []
    for stem, r in res.items():
        if "error" in r:
            lines.append(f"| {stem} | | | | **not converted**: {_cell(r['error'])[:200]} | | | | |")
            continue
        c = r["counts"]
        n = c["pairs"]
        pct = (lambda k: f"{k}/{n} ({100.0 * k / n:.0f} %)") if n else (lambda k: "no pairs")
        lines.append(f"| {r['model']} | {c['bodies']} | {c['coordinates']} | {c['muscles']} | "
                     f"{pct(c['pairs_within_bar'])} | {_combined(c, pct)} | {pct(c['pairs_myoconverter_pass'])} | "
                     f"{_frames(r['frames'])} | "
                     f"{r['conversion_time_s']:.1f} s |")
    return lines


def _combined(c: dict, pct) -> str:
    if "pairs_within_bar_combined" not in c:
        return "not measured"
    far = c.get("pairs_out_of_reach_combined", 0)
    return pct(c["pairs_within_bar_combined"]) + (f" ({far})" if far else "")


def _frames(fr: dict) -> str:
    text = f"{fr['max_dp_m']:.2g} m, {fr['max_dR_rad']:.2g} rad"
    if "max_dp_uncoupled_m" in fr and fr["max_dp_uncoupled_m"] != fr["max_dp_m"]:
        text += f" ({fr['max_dp_uncoupled_m']:.2g} m, {fr['max_dR_uncoupled_rad']:.2g} rad)"
    return text


def _cell(text: str) -> str:
    """A message inside a table cell: one line, no column bars."""
    return " ".join(str(text).split()).replace("|", "/")


def replace(text: str, block_text: str) -> str:
    if BEGIN in text and END in text:
        return re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: block_text, text, flags=re.S)
    return text.rstrip("\n") + "\n\n" + block_text + "\n"


def main(argv=None) -> None:
    from mbuild.inputs.sources import DEFAULT_DATA_ROOT

    ap = argparse.ArgumentParser()
    ap.add_argument("--readme", default=str(REPO / "docs" / "converter.md"), help="the page holding the block")
    ap.add_argument("--out", default=str(REPO / "build" / "convert"))
    ap.add_argument("--data", default=None, help="data root (default: mbuild's)")
    ap.add_argument("--fresh", action="store_true", help="convert every model again")
    args = ap.parse_args(argv)
    root, out = Path(args.data or DEFAULT_DATA_ROOT), Path(args.out)
    seven = results(out, root, args.fresh, [f"opensim-models/{rel}" for rel in _benchmark().MODELS])
    text = block(seven, results(out, root, args.fresh, OTHERS))
    readme = Path(args.readme)
    readme.write_text(replace(readme.read_text(), text))
    print(text)


if __name__ == "__main__":
    main()
