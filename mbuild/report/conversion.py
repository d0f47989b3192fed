"""The validation report of a conversion: validation.md, validation.json, CSV tables, and sheets of
plots of the pairs outside the bar. Byte-stable: the same result gives the same files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.core.files import write_text
from mbuild.validate.conversion import N_COMBINED, compare

SHEET_COLUMNS, SHEET_ROWS = 5, 4


def _round(v, digits=9):
    """Floats to `digits` significant digits, so that the JSON does not carry round-off noise."""
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return float(f"{v:.{digits}g}")
    if isinstance(v, dict):
        return {k: _round(x, digits) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_round(x, digits) for x in v]
    return v


def _mm(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v * 1e3:.3f}"


def outside(result: dict) -> list[dict]:
    return [p for p in result["pairs"] if not p["within_bar"]]


def sheets(result: dict) -> int:
    per = SHEET_COLUMNS * SHEET_ROWS
    return -(-len(outside(result)) // per)


def markdown(result: dict) -> str:
    c, fr = result["counts"], result["frames"]
    n = c["pairs"]

    def pct(k):
        return f"{100.0 * k / n:.1f} %" if n else "n/a"

    t = result["conversion_time_s"]
    s = result["settings"]
    paths = f" and {c['path_actuators']} path actuators" if c.get("path_actuators") else ""
    lines = [
        f"# Validation of {result['mjcf']} against OpenSim ({result['osim']})",
        "",
        f"Model `{result['model']}`: {c['bodies']} bodies, {c['coordinates']} coordinates, {c['muscles']} muscles{paths}; "
        f"MuJoCo: {c['mujoco_joints']} joints, {c['mujoco_tendons']} tendons.",
        f"Conversion time: {'not given' if t is None else f'{t:.2f} s'}.",
        "",
        "## Summary",
        "",
        "| check | result |",
        "|---|---|",
        f"| body frames, {s['n_poses']} random poses (seed {s['seed']}) | max {fr['max_dp_m']:.3g} m, "
        f"{fr['max_dR_rad']:.3g} rad |",
        f"| the same, bodies that no coupled joint moves | max {fr['max_dp_uncoupled_m']:.3g} m, "
        f"{fr['max_dR_uncoupled_rad']:.3g} rad |",
        f"| muscle x coordinate pairs | {n} |",
        *undefined_row(result),
        f"| within RMS <= max({s['bar_relative'] * 100:g} % of peak, {s['bar_absolute_m'] * 1e3:g} mm) | "
        f"{c['pairs_within_bar']} ({pct(c['pairs_within_bar'])}) |",
        *combined_row(result),
        f"| MyoConverter's check (every sample within 1 mm or 5 %) | {c['pairs_myoconverter_pass']} "
        f"({pct(c['pairs_myoconverter_pass'])}) |",
        f"| gravity (OpenSim / MuJoCo) | {_v(result['gravity']['opensim'])} / {_v(result['gravity']['mujoco'])} |",
        *dLdq_row(result),
        "",
        "Moment arm r = -dL/dq (OpenSim's sign). OpenSim's from `computeMomentArm`; MuJoCo's from the "
        "tendon Jacobian, coupled joints included through their equality polynomials. Each coordinate is "
        f"swept over its range at {s['n_sweep']} points with the others at their defaults. MyoConverter's "
        "check (its getMomentArmDiff): a sample is off when |error| > 1 mm and |error| / max(|r|, 1 mm) > 5 %; "
        "a pair passes when no sample is off.",
        "",
    ]
    problems = []
    if fr["missing_bodies"]:
        problems.append("OpenSim bodies missing from the MJCF: " + ", ".join(fr["missing_bodies"]))
    if result["missing_tendons"]:
        problems.append("muscles without a MuJoCo tendon: " + ", ".join(result["missing_tendons"]))
    if result["unmapped_mujoco_joints"]:
        problems.append("MuJoCo joints that follow no coordinate (held at qpos0): "
                        + ", ".join(result["unmapped_mujoco_joints"]))
    for name, why in result.get("loose_coordinates", {}).items():
        problems.append(f"coordinate {name}: {why}")
    for name, (lo, hi) in result.get("ranges_from_splines", {}).items():
        problems.append(f"coordinate {name} states no range (OpenSim's default: -10 to 10): swept and sampled "
                        f"over its splines' knots and its default value, {lo:.4g} to {hi:.4g}")
    g_os, g_mj = np.array(result["gravity"]["opensim"]), np.array(result["gravity"]["mujoco"])
    if not np.allclose(g_os, g_mj, rtol=0, atol=1e-9):
        problems.append(f"gravity differs: OpenSim {_v(g_os)}, MuJoCo {_v(g_mj)}")
    if problems:
        lines += ["## Problems", ""] + [f"- {p}" for p in problems] + [""]
    bad = outside(result)
    lines += ["## Pairs outside the bar", ""]
    if bad:
        lines += ["| cause named (a pair may have several) | pairs |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in causes(bad).items()] + [""]
        lines += ["| muscle | coordinate | peak (mm) | RMS error (mm) | bar (mm) | max error (mm) | MyoConverter | reason |",
                  "|---|---|---|---|---|---|---|---|"]
        for p in bad:
            lines.append(f"| {p['muscle']} | {p['coordinate']} | {_mm(p['peak_m'])} | {_mm(p['rms_m'])} | "
                         f"{_mm(p['bar_m'])} | {_mm(p['max_dr_m'])} | {'pass' if p['myoconverter_pass'] else 'fail'} "
                         f"| {p['reason']} |")
        lines += [""] + [f"![pairs outside the bar, sheet {i + 1}](failing_pairs_{i + 1}.png)"
                         for i in range(sheets(result))] + [""]
    else:
        lines += ["None.", ""]
    if result["spurious_pairs"]:
        lines += ["## Moment arms MuJoCo has and OpenSim does not", "",
                  "| muscle | coordinate | peak in MuJoCo (mm) |", "|---|---|---|"]
        lines += [f"| {p['muscle']} | {p['coordinate']} | {_mm(p['peak_mujoco_m'])} |" for p in result["spurious_pairs"]]
        lines.append("")
    lines += ["## Body frames", "", "Largest error over the poses, per body (MuJoCo world vs OpenSim ground). "
              "A coupled body is moved by a joint that follows another through a MuJoCo joint-equality "
              "polynomial (fitted where OpenSim's function is a spline).", "",
              "| body | max position error (m) | max rotation error (rad) | coupled |", "|---|---|---|---|"]
    lines += [f"| {b['body']} | {b['max_dp_m']:.3g} | {b['max_dR_rad']:.3g} | {'yes' if b['coupled'] else ''} |"
              for b in fr["bodies"]]
    lines += ["", "![frame errors](frames.png)", ""]
    if fr["coupling_error"]:
        lines += ["Coupled coordinates: largest |MuJoCo polynomial - OpenSim| over the poses.", "",
                  "| coordinate | error |", "|---|---|"]
        lines += [f"| {k} | {v:.3g} |" for k, v in fr["coupling_error"].items()]
        lines.append("")
    lines += ["Every pair: `pairs.csv` (at the combined poses: `pairs_combined.csv`); every sample: `curves.csv`; per body: `frames.csv`; all of it: "
              "`validation.json`.", ""]
    return "\n".join(lines)


def undefined_row(result: dict) -> list[str]:
    """The sweep samples left out because OpenSim's own moment arm is undefined there (a path of zero
    length), when there are any."""
    bad = [(p["muscle"], p["coordinate"], p["undefined_samples"]) for p in result["pairs"]
           if p.get("undefined_samples")]
    if not bad:
        return []
    return [f"| sweep samples left out, OpenSim's moment arm undefined (a path of zero length) | "
            f"{sum(k for *_, k in bad)}: " + ", ".join(f"{m} x {c} ({k})" for m, c, k in bad) + " |"]


def combined_row(result: dict) -> list[str]:
    """The pairs within the bar at random combined poses (every free coordinate at once), against
    OpenSim's own -dL/dq by central differences."""
    cb = result.get("combined")
    if not cb:
        return []
    n, k = len(cb["pairs"]), cb["pairs_within_bar"]
    pct = f"{100.0 * k / n:.1f} %" if n else "n/a"
    rows = [f"| the same at {cb['n_poses']} random combined poses (seed {cb['seed']}), against OpenSim's "
            f"-dL/dq by central differences | {k} of {n} ({pct}) |"]
    far = [p for p in cb["pairs"] if p.get("out_of_reach")]
    if far:
        rows.append("| of those outside, out of reach of any continuous path (OpenSim's length jumps where a "
                    "conditional path point switches: RMS >= sqrt(mean J^2) / range > bar, J along lines through "
                    f"the first {cb.get('bound_lines', cb['n_poses'])} poses) | "
                    f"{len(far)}: " + ", ".join(f"{p['muscle']} x {p['coordinate']} (>= "
                                                f"{1e3 * p['continuity_bound_m']:.2f} mm, bar {1e3 * p['bar_m']:.2f})"
                                                for p in far) + " |")
        rows.append(f"| within the bar of the pairs a continuous path can reach | {k} of {n - len(far)} "
                    f"({100.0 * k / max(n - len(far), 1):.1f} %) |")
    if "mujoco_steps" in cb:
        steps = cb["mujoco_steps"]
        rows.append(f"| MuJoCo tendon lengths stepping along the {cb['n_poses'] - 1} lines between those poses "
                    "(a wrap taken the long way round; > 5 mm between neighbouring samples) | "
                    + (", ".join(f"{s['muscle']} ({1e3 * s['step_m']:.1f} mm)" for s in steps) if steps else "none")
                    + " |")
    return rows


def dLdq_row(result: dict) -> list[str]:
    """The wrapped pairs outside the bar that are within it against OpenSim's own -dL/dq (where its
    computeMomentArm, the bar's oracle, is not -dL/dq), if any pair outside the bar is wrapped."""
    asked = [p for p in outside(result) if "rms_vs_dLdq_m" in p]
    if not asked:
        return []
    k = sum(p["rms_vs_dLdq_m"] <= p["bar_m"] for p in asked)
    return [f"| wrapped pairs outside the bar, within it against OpenSim's own -dL/dq | {k} of {len(asked)} |"]


def _v(x) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in x) + ")"


CAUSES = (("out of reach of any continuous path", "out of reach of any continuous path"),
          ("wrapping", "wrapping"), ("conditional path point", "conditional path point"),
          ("moving path point", "moving path point"), ("coupled joints", "coupled joints (polynomial)"),
          ("mm longer", "MuJoCo path longer"), ("mm shorter", "MuJoCo path shorter"), ("no MuJoCo", "missing in MuJoCo"))


def causes(bad: list[dict]) -> dict[str, int]:
    """How many pairs outside the bar name each kind of cause; 'unknown' those naming none."""
    out = {label: 0 for _, label in CAUSES}
    out["unknown"] = 0
    for p in bad:
        hit = [label for key, label in CAUSES if key in p["reason"]]
        for label in hit:
            out[label] += 1
        if not hit:
            out["unknown"] += 1
    return {k: v for k, v in out.items() if v}


# a sheet's layout in inches, fixed (matplotlib's tight_layout took seconds a sheet: measured)
PLOT_W, PLOT_H, GAP_W, GAP_H, TOP, BOTTOM, LEFT = 2.6, 1.7, 0.45, 0.6, 0.75, 0.45, 0.55


def sheet_figure(pairs: list[dict], curves: dict, title: str):
    from matplotlib.ticker import MaxNLocator

    plt = pyplot()
    cols = min(SHEET_COLUMNS, len(pairs))
    rows = -(-len(pairs) // cols)
    width = max(LEFT + cols * PLOT_W + (cols - 1) * GAP_W + 0.15, 4.5)
    height = TOP + rows * PLOT_H + (rows - 1) * GAP_H + BOTTOM
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), squeeze=False)
    fig.subplots_adjust(left=LEFT / width, right=(LEFT + cols * PLOT_W + (cols - 1) * GAP_W) / width,
                        bottom=BOTTOM / height, top=1 - TOP / height, wspace=GAP_W / PLOT_W, hspace=GAP_H / PLOT_H)
    for ax in axes.ravel()[len(pairs):]:
        ax.axis("off")
    for ax, p in zip(axes.ravel(), pairs):
        cv = curves[(p["muscle"], p["coordinate"])]
        x = np.degrees(cv["x"]) if cv["rotational"] else cv["x"] * 1e3
        ax.plot(x, cv["r_os"] * 1e3, color="k", lw=1.5, label="OpenSim")
        ax.plot(x, cv["r_mj"] * 1e3, color="C3", lw=1.2, ls="--", label="MuJoCo")
        ax.set_title(f"{p['muscle']} / {p['coordinate']}", fontsize=8)
        ax.set_xlabel("deg" if cv["rotational"] else "mm", fontsize=7, labelpad=1)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.yaxis.set_major_locator(MaxNLocator(4))
        ax.tick_params(labelsize=7, pad=1)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("moment arm (mm)", fontsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    return fig


def frames_figure(bodies: list[dict]):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(4.0, 0.35 * len(bodies) + 1.5), 3.2))
    floor = 1e-16  # exact agreement shown at the bottom of the log axis
    x = np.arange(len(bodies))
    ax.bar(x - 0.2, [max(b["max_dp_m"], floor) for b in bodies], 0.4, label="position (m)", color="C0")
    ax.bar(x + 0.2, [max(b["max_dR_rad"], floor) for b in bodies], 0.4, label="rotation (rad)", color="C1")
    ax.set_yscale("log")
    ax.axhline(1e-9, color="0.5", lw=0.8, ls=":")
    ax.set_xticks(x, [b["body"] for b in bodies], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("max error over poses")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write(result: dict, curves: dict, folder: Path) -> list[Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    cols = ["muscle", "coordinate", "peak_m", "rms_m", "bar_m", "max_dr_m", "within_bar", "myoconverter_pass",
            "max_dL_m", "mean_dL_m", "problem", "continuity_bound_m", "reason"]
    if result["pairs"]:
        write_csv([{k: p.get(k) for k in cols} for p in result["pairs"]], folder / "pairs.csv", digits=9)
        rows = []
        for p in result["pairs"]:
            cv = curves[(p["muscle"], p["coordinate"])]
            for k in range(len(cv["x"])):
                rows.append({"muscle": p["muscle"], "coordinate": p["coordinate"], "q": float(cv["x"][k]),
                             "length_opensim_m": float(cv["L_os"][k]), "length_mujoco_m": float(cv["L_mj"][k]),
                             "moment_arm_opensim_m": float(cv["r_os"][k]),
                             "moment_arm_mujoco_m": float(cv["r_mj"][k])})
        write_csv(rows, folder / "curves.csv", digits=9)
        out += [folder / "pairs.csv", folder / "curves.csv"]
    if result.get("combined", {}).get("pairs"):
        write_csv(result["combined"]["pairs"], folder / "pairs_combined.csv", digits=9)
        out.append(folder / "pairs_combined.csv")
    if result["frames"]["bodies"]:
        write_csv(result["frames"]["bodies"], folder / "frames.csv", digits=6)
        write_png(frames_figure(result["frames"]["bodies"]), folder / "frames.png", dpi=90)
        out += [folder / "frames.csv", folder / "frames.png"]
    bad = outside(result)
    per = SHEET_COLUMNS * SHEET_ROWS
    n_sheets = sheets(result)
    for i in range(n_sheets):
        chunk = bad[i * per:(i + 1) * per]
        fig = sheet_figure(chunk, curves, f"{result['model']}: pairs outside the bar ({i + 1}/{n_sheets})\n"
                                          "moment arm, OpenSim vs MuJoCo")
        write_png(fig, folder / f"failing_pairs_{i + 1}.png", dpi=80)
        out.append(folder / f"failing_pairs_{i + 1}.png")
    for old in folder.glob("failing_pairs_*.png"):
        if old not in out:
            old.unlink()  # a sheet of an earlier, worse run would otherwise stay behind
    write_text(folder / "validation.json", json.dumps(_round(result), indent=1, sort_keys=True) + "\n")
    write_text(folder / "validation.md", markdown(result))
    return out + [folder / "validation.json", folder / "validation.md"]


def validate(osim_path, mjcf_path, report_dir=None, n_poses: int = 20, n_sweep: int = 21, seed: int = 0,
             conversion_time: float | None = None, notes: dict[str, str] | None = None, progress=None,
             n_combined: int = N_COMBINED, progress_combined=None) -> dict:
    """`validate.conversion.compare` (options as there), its report written into `report_dir` if given;
    returns the summary and tables (the content of validation.json)."""
    result, curves = compare(osim_path, mjcf_path, n_poses, n_sweep, seed, conversion_time, notes, progress,
                             n_combined, progress_combined)
    if report_dir is not None:
        write(result, curves, Path(report_dir))
    return result
