"""The validation report: a readable Markdown page, the same figures as JSON, and a PNG of the ranges."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mbuild.core.files import write_bytes, write_text
from mbuild.core.figures import png_bytes, pyplot
from mbuild.validate import hindlimb as hlmod
from mbuild.validate.hindlimb import fig6_rms as _rms

# Agreement required of each engine against mbuild's kinematics, (metres, radians). MuJoCo and
# OpenSim read and compute in double precision. pybullet 3.2.7 parses URDF numbers in single
# precision (0.1 is read as 0.10000000149) and reports link orientations with ~1e-8 rad error even
# for one exactly specified joint (tests/test_engines.py measures both), so along the mouse's longest
# chains (the tail: 69 DoFs) it can agree only to float32 accuracy.
TOLERANCE = {"mujoco": (1e-9, 1e-9), "opensim": (1e-9, 1e-9), "pybullet": (5e-8, 5e-6)}
# muscles: l_mt and moment arm (m) against OpenSim and MuJoCo; fibre length and force (relative)
# against OpenSim's DeGrooteFregly2016Muscle where the two models coincide (rigid tendon, isometric)
MUSCLE_TOLERANCE = {"length_m": 1e-9, "moment_arm_m": 1e-9, "fibre_length_rel": 1e-6, "force_rel": 1e-6}


def passed(results: dict) -> dict[str, bool]:
    facts = results["paper"]
    c = results["counts"]
    checks = {"inertias positive definite and obey the triangle inequality":
              not any(results["inertia_checks"].values())}
    if results.get("compare_paper"):
        checks[f"{facts['bones']} bones"] = c["bones"] == facts["bones"]
        checks[f"{facts['joints']} joints ({facts['revolute_dofs']} revolute DoFs + fixed)"] = (
            c["joints"] == facts["joints"] and c["revolute_dofs"] == facts["revolute_dofs"])
    for engine, e in results.get("crosssim", {}).get("engines", {}).items():
        tol_p, tol_r = TOLERANCE[engine]
        checks[f"{engine} agrees with mbuild (<= {tol_p:g} m, {tol_r:g} rad)"] = (
            e["max_position_error_m"] <= tol_p and e["max_orientation_error_rad"] <= tol_r
        )
    mc = results.get("muscle_crosssim")
    if mc:
        for engine, e in mc["engines"].items():
            ok = all(v["max"] <= MUSCLE_TOLERANCE[k] for k, v in e.items())
            checks[f"{engine} muscle paths agree (l_mt, moment arm <= 1e-9 m"
                   + (", fibre length and force <= 1e-6 rel)" if "force_rel" in e else ")")] = ok
    return checks


def summary_lines(results: dict) -> list[str]:
    facts = results["paper"]
    c = results["counts"]
    inert = results["inertia"]

    def paper(key, fmt):
        return f" (paper {fmt(facts[key])})" if results.get("compare_paper") else ""

    lines = [
        f"bones            {c['bones']}{paper('bones', str)}",
        f"joints           {c['joints']} = {c['revolute_dofs']} revolute DoFs + {c['fixed_joints']} fixed"
        + paper("joints", str),
        f"total mass       {inert['total_mass_kg'] * 1e3:.2f} g{paper('total_mass_kg', lambda v: f'{v * 1e3:.2f} g')}; "
        f"{inert['method']}, bare solids {inert['unexpanded_mass_kg'] * 1e3:.2f} g, "
        f"calibration x{inert['calibration_factor']:.4f} linear",
    ]
    L = results.get("length", {})
    if L:
        rest = f", rest pose {L['pose'] * 100:.2f} cm" if "pose" in L else ""
        lines.append(f"nose to tail     {L['zero_pose'] * 100:.2f} cm zero pose{rest}"
                     + paper("nose_to_tail_m", lambda v: f"{v * 100:.2f} cm"))
    status: dict[str, int] = {}
    for r in results["ranges"]:
        status[r["status"]] = status.get(r["status"], 0) + 1
    lines.append("ranges vs Tab. 1 " + ", ".join(f"{v} {k}" for k, v in sorted(status.items())))
    for a, b in results.get("collinear_dofs", []):
        lines.append(f"warning          {a} and {b} rotate about the same axis")
    for engine, e in results.get("crosssim", {}).get("engines", {}).items():
        lines.append(
            f"{engine:<16} max |dp| {e['max_position_error_m']:.2e} m, max |dR| "
            f"{e['max_orientation_error_rad']:.2e} rad over {results['crosssim']['poses']} poses x "
            f"{results['crosssim']['bodies']} bones"
        )
    if results.get("muscles"):
        prov = sum(1 for m in results["muscles"] if m["provisional"])
        lines.append(f"muscles          {len(results['muscles'])} ({prov} with provisional parameters)")
    mc = results.get("muscle_crosssim")
    if mc:
        for engine, e in mc["engines"].items():
            parts = [f"{k.replace('_m', '').replace('_rel', ' rel')} {v['max']:.1e}" for k, v in e.items()]
            lines.append(f"{engine + ' muscles':<16} " + ", ".join(parts) + f" over {mc['pairs']} muscle-DoF pairs")
    rd = results.get("reduce")
    if rd:
        lines.append(f"reduced          {len(rd['kept_dofs'])} DoFs kept, {len(rd['welded_dofs'])} welded at rest; "
                     + ", ".join(f"{g} {c['kept']}/{c['kept'] + c['welded']}" for g, c in rd["groups"].items())
                     + f"; {rd['urdf_links_merged']} URDF links")
    fl = results.get("fibre_lengths")
    if fl:
        rest = [m["rest"] for m in fl["muscles"].values()]
        changed = len((fl.get("rest_stretch") or {}).get("changed", {}))
        lines.append(f"fibre lengths    at rest {min(rest):.2f}-{max(rest):.2f} l_opt ({changed} tendons lengthened to "
                     f"<= {(fl.get('rest_stretch') or {}).get('max_at_rest', float('nan')):g}); over the ranges "
                     f"{fl['outside_share']:.1%} of {fl['samples']} samples outside [{fl['band'][0]:g}, {fl['band'][1]:g}]")
    fs = results.get("forelimb_l_slack")
    if fs:
        lines.append(f"l_slack App. C   forelimb: median |rel. error| vs Table 2 {fs['median_abs_rel_error']:.1%}; "
                     f"Table 2's value inside the admissible interval for {fs['table2_inside']}/{fs['compared']}")
    hl = results.get("hindlimb")
    if hl:
        for bone, r in hl["registration"].items():
            sd = r["surface_distance"]
            lines.append(f"register {bone:<7} landmark RMS {r['rms_landmark_residual_m'] * 1e3:.2f} mm, surface distance "
                         f"median {sd['median_m'] * 1e3:.2f} / p95 {sd['p95_m'] * 1e3:.2f} mm ({r['method']})")
        vp = [v for v in hl["via_points"] if "rms_before_m" in v]
        if vp:
            rel_b = np.median([v["rms_before_m"] / v["target_rms_m"] for v in vp])
            rel_a = np.median([v["rms_after_m"] / v["target_rms_m"] for v in vp])
            refit = sum(1 for v in vp if v.get("path_points_fitted"))
            lines.append(f"via points       {sum(v['via_points'] for v in vp)} placed in {sum(1 for v in vp if v['via_points'])} "
                         f"muscles" + (f", path points refitted in {refit}" if refit else "")
                         + f"; moment-arm residual median {rel_b:.0%} -> {rel_a:.0%} of the target RMS")
        ad = hl.get("attachment_distances")
        if ad and ad["final"]:
            lines.append(f"attachments      origins/insertions to their bone's surface: median {ad['final']['median_m'] * 1e3:.3f} / "
                         f"p95 {ad['final']['p95_m'] * 1e3:.3f} mm (as registered, before projection: median "
                         f"{ad['registered']['median_m'] * 1e3:.3f} / p95 {ad['registered']['p95_m'] * 1e3:.3f} mm)")
        if ad and ad.get("via_points"):
            v, far = ad["via_points"], ad["via_points_farthest"]
            lines.append(f"via points off   {v['points']} intermediate points to their bone's surface: median "
                         f"{v['median_m'] * 1e3:.2f} / p95 {v['p95_m'] * 1e3:.2f} / max {v['max_m'] * 1e3:.2f} mm "
                         f"(farthest: " + ", ".join(f"{f['muscle']} on {f['body']} {f['distance_m'] * 1e3:.1f}" for f in far[:3]) + ")")
        med = hl["table2"]["median_abs_rel_error"]
        lines.append("Table 2 median   " + ", ".join(f"{k} {v:.1%}" for k, v in med.items() if v is not None)
                     + f" |rel. error| over {len(hl['table2']['rows'])} hindlimb muscles")
        fe = hl.get("fig6_engines")
        if hl.get("paths", "via_points") == "via_points" or not fe:
            lines.append("Fig. 6 RMS       " + ", ".join(f"{k.split('/')[0]} {v:.3f}" for k, v in hl["fig6_rms"].items())
                         + " (moment arm / thigh length; via-point polylines)")
        if fe:
            lines.append(f"Fig. 6 engines   {hl.get('paths', 'via_points')} paths, OpenSim / MuJoCo: "
                         + ", ".join(f"{k.split('/')[0]} {v['rms_opensim']:.3f}/{v['rms_mujoco']:.3f}" for k, v in fe.items()))
    for name, ok in passed(results).items():
        lines.append(f"{'PASS' if ok else 'FAIL'}             {name}")
    return lines


def _ranges_png(ranges: list[dict]) -> bytes:
    plt = pyplot()
    first: dict[str, dict] = {}
    for r in ranges:
        if r["table1"] is not None and not r["dof"].startswith("L"):
            first.setdefault(r["row"], r)
    rows = list(first.values())
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(rows) + 1.2))
    for i, r in enumerate(rows):
        ax.plot(r["model"], [i + 0.12] * 2, color="C0", lw=4, solid_capstyle="butt",
                label="model" if i == 0 else None)
        lo, hi = r["table1"]
        ax.plot([lo, hi if hi != lo else lo + 0.5], [i - 0.12] * 2, color="C1", lw=4, solid_capstyle="butt",
                label="Table 1" if i == 0 else None)
    ax.set_yticks(range(len(rows)), [r["dof"] for r in rows], fontsize=7)
    ax.set_xlabel("range of motion (degrees)")
    ax.set_title("Joint ranges: released model vs paper Table 1 (right side and first of each series)")
    if rows:
        ax.legend(loc="lower right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return png_bytes(fig, dpi=110)


def figures(results: dict) -> dict[str, bytes]:
    """The report's PNGs by file name. They need only the ranges and the hindlimb results, so a build
    draws them while its worker process still checks the muscle paths."""
    out = {"ranges.png": _ranges_png(results["ranges"])}
    hl = results.get("hindlimb")
    if hl:
        out["fig6.png"] = hlmod.fig6_png(hl)
        if hl.get("fig6_all"):
            out["fig6_all.png"] = hlmod.fig6_all_png(hl)
    return out


def write(results: dict, folder: Path, pngs: dict[str, bytes] | None = None) -> None:
    """validation.json, validation.md and the figures (`pngs`: figures(results), if already drawn)."""
    folder = Path(folder)
    write_text(folder / "validation.json", json.dumps(results, indent=1) + "\n")
    for name, data in (figures(results) if pngs is None else pngs).items():
        write_bytes(folder / name, data)
    md = [f"# Validation of `{results['model']}`", "", "## Summary", "", "```", *summary_lines(results), "```", ""]
    differs = [r for r in results["ranges"] if r["status"] == "differs" and not r["dof"].startswith("L")]
    md += ["## Ranges of motion beside Table 1", "", "![ranges](ranges.png)", "",
           f"### Where the model differs from Table 1 ({len(differs)} DoFs, right side and midline; the left mirrors them)", ""]
    md += [f"- {r['dof']}: model [{r['model'][0]:g}, {r['model'][1]:g}], Table 1 [{r['table1'][0]:g}, {r['table1'][1]:g}]"
           for r in differs]
    md += ["", "### Every DoF", "", "| DoF | model (deg) | Table 1 (deg) | status |", "|---|---|---|---|"]
    for r in results["ranges"]:
        t1 = "—" if r["table1"] is None else f"[{r['table1'][0]:g}, {r['table1'][1]:g}]"
        flag = f"**{r['status']}**" if r["status"] == "differs" else r["status"]
        md.append(f"| {r['dof']} | [{r['model'][0]:g}, {r['model'][1]:g}] | {t1} | {flag} |")
    if results.get("muscles"):
        md += ["", "## Muscles", "", "| muscle | F_max (N) | l_opt (mm) | l_slack (mm) | α_o (°) | l_mt range (mm) | DoFs | provisional |",
               "|---|---|---|---|---|---|---|---|"]
        for m in results["muscles"]:
            lo, hi = m["length_range_m"]
            md.append(f"| {m['name']} | {m['f_max_N']:.3g} | {m['l_opt_m'] * 1e3:.2f} | {m['l_slack_m'] * 1e3:.2f} | "
                      f"{m['pennation_deg']:.2f} | {lo * 1e3:.2f}–{hi * 1e3:.2f} | {', '.join(m['dofs'])} | "
                      f"{'; '.join(f'{k}: {v}' for k, v in m['provisional'].items())} |")
    rd = results.get("reduce")
    if rd:
        md += ["", "## Reduced model: DoFs kept and welded", "",
               f"{len(rd['kept_dofs'])} DoFs kept, {len(rd['welded_dofs'])} welded at their rest values "
               f"(recipe `reduce.weld`); welded bodies merge into their parent's URDF link: "
               f"{rd['urdf_links_merged']} links.", "", "| group | kept | welded |", "|---|---|---|"]
        md += [f"| {g} | {c['kept']} | {c['welded']} |" for g, c in rd["groups"].items()]
        md += ["", "Kept: " + ", ".join(rd["kept_dofs"]), ""]
    fl = results.get("fibre_lengths")
    if fl:
        rs = fl.get("rest_stretch") or {"changed": {}}
        md += ["", "## Fibre lengths at rest and over the ranges of motion", "",
               f"Normalised fibre length l_m / l_opt (rigid tendon) at the rest pose and over each muscle's spanned DoFs "
               f"(corners and random poses, other DoFs at rest); {fl['outside_share']:.1%} of {fl['samples']} samples fall "
               f"outside MuJoCo's active band [{fl['band'][0]:g}, {fl['band'][1]:g}]. Tendons lengthened so that no fibre "
               f"exceeds {rs.get('max_at_rest', '—')} l_opt at rest: "
               + (", ".join(f"{k} {v['old_m'] * 1e3:.2f} → {v['new_m'] * 1e3:.2f} mm (was {v['rest_norm_fibre_length_before']:.2f})"
                            for k, v in rs["changed"].items()) or "none") + ".", "",
               "| muscle | at rest | min | median | max | passive force at rest (F_max) |", "|---|---|---|---|---|---|"]
        for name, r in fl["muscles"].items():
            md.append(f"| {name} | {r['rest']:.2f} | {r['min']:.2f} | {r['p50']:.2f} | {r['max']:.2f} | "
                      f"{r['passive_at_rest_f_max']:.3f} |")
    fs = results.get("forelimb_l_slack")
    if fs:
        md += ["", "## Forelimb tendon slack lengths (Appendix C)", "",
               "l_slack by the paper's modified Manal & Buchanan procedure. The problem is not identifiable: every "
               "l_slack in the interval makes the objective zero; mbuild takes its midpoint (a muscle whose lengths admit "
               "no common value gets the least-squares compromise).", "",
               "| muscle | l_slack (mm) | Table 2 (mm) | admissible interval (mm) | Table 2 inside |", "|---|---|---|---|---|"]
        for r in fs["rows"]:
            iv = "none (compromise)" if r["interval_m"] is None else f"{r['interval_m'][0] * 1e3:.2f}–{r['interval_m'][1] * 1e3:.2f}"
            t2 = "—" if r["table2_m"] is None else f"{r['table2_m'] * 1e3:.2f}"
            inside = "—" if r["table2_inside"] is None else ("yes" if r["table2_inside"] else "no")
            md.append(f"| {r['muscle']} | {r['l_slack_m'] * 1e3:.2f} | {t2} | {iv} | {inside} |")
    hl = results.get("hindlimb")
    if hl:
        md += ["", "## Hindlimb: registration of the Charles bones", "",
               "Each step's residuals: the landmark RMS over all landmarks (the extreme points are not always the same "
               "anatomy on both bones; the warp holds only the joint centres), and the distance of the registered "
               "Charles bone points to this model's bone surface (for the pelvis: the right hemipelvis without the sacrum).", "",
               "| bone | step | landmarks | landmark RMS (mm) | surface distance median / p95 / max (mm) | singular values |",
               "|---|---|---|---|---|---|"]
        for bone, r in hl["registration"].items():
            for st in r.get("steps") or [{"step": r["method"], "rms_landmark_residual_m": r["rms_landmark_residual_m"],
                                          "surface_distance": r["surface_distance"]}]:
                sd = st["surface_distance"]
                md.append(f"| {bone} | {st['step']} | {', '.join(r['landmarks'])} | {st['rms_landmark_residual_m'] * 1e3:.2f} | "
                          f"{sd['median_m'] * 1e3:.3f} / {sd['p95_m'] * 1e3:.3f} / {sd['max_m'] * 1e3:.2f} | "
                          f"{', '.join(f'{x:.2f}' for x in r['singular_values'])} |")
        if hl.get("pose_map"):
            md += ["", "## Hindlimb: Charles poses mapped joint by joint", "",
                   "Over sweeps of every Charles coordinate: the angle between this model's child bone at the mapped DoFs "
                   "and the registered Charles child bone, both relative to the parent (nonzero where this joint has fewer "
                   "DoFs than Charles's), and the mapped DoFs' ranges.", "",
                   "| joint | Charles bones | median / max (deg) | mapped ranges (deg) |", "|---|---|---|---|"]
            for j, r in hl["pose_map"].items():
                rng = ", ".join(f"{d} {a:.0f}..{b:.0f}" for d, (a, b) in r["ranges_deg"].items())
                md.append(f"| {j} | {r['charles']} | {r['median_deg']:.2f} / {r['max_deg']:.2f} | {rng} |")
        md += ["", "## Hindlimb: wrapping replaced by via points", "",
               "Moment-arm residual against the wrapped Charles muscle (OpenSim) scaled by the thigh ratio, RMS over sweeps of each spanned coordinate.", "",
               "| muscle | DoFs | via points | path points refitted | residual before (mm) | after (mm) | target RMS (mm) | note |",
               "|---|---|---|---|---|---|---|---|"]
        for v in hl["via_points"]:
            if "rms_before_m" in v:
                md.append(f"| {v['muscle']} | {len(v['dofs'])} | {v['via_points']} | {v.get('path_points_fitted', 0)} | "
                          f"{v['rms_before_m'] * 1e3:.3f} | "
                          f"{v['rms_after_m'] * 1e3:.3f} | {v['target_rms_m'] * 1e3:.3f} | {v.get('note', '')} |")
        md += ["", "## Hindlimb parameters beside Table 2", "",
               "| muscle | F_max (N) | l_opt (mm) model / paper | l_slack (mm) model / paper | α_o (°) | l_slack/l_opt model / paper | rel. error l_opt, l_slack |",
               "|---|---|---|---|---|---|---|"]
        for r in hl["table2"]["rows"]:
            mo, pa, er = r["model"], r["paper"], r["rel_error"]
            md.append(f"| {r['muscle']} | {mo['f_max']:.3g} / {pa['f_max']:.3g} | {mo['l_opt']:.2f} / {pa['l_opt']:.2f} | "
                      f"{mo['l_slack']:.2f} / {pa['l_slack']:.2f} | {mo['pennation']:.2f} / {pa['pennation']:.2f} | "
                      f"{mo['ratio']:.2f} / {pa['ratio']:.2f} | {er['l_opt']:+.0%}, {er['l_slack']:+.0%} |")
        md += ["", "Median |relative error|: " + ", ".join(f"{k} {v:.1%}" for k, v in hl["table2"]["median_abs_rel_error"].items() if v is not None)]
        bh = hl.get("table2_beyond_half")
        if bh is not None:
            md += ["", f"Beyond 50 % from Table 2 in l_opt or l_slack: {len(bh)} muscle(s)."]
            for n, b in bh.items():
                md.append(f"- {n}: l_opt {b['l_opt']:+.0%}, l_slack {b['l_slack']:+.0%}; "
                          + ("; ".join(b["reasons"]) if b["reasons"] else "no reason the build can state"))
        ad = hl.get("attachment_distances")
        if ad:
            sc = {r["muscle"][2:]: r for r in hl["scaling"]}
            ratio = hl["thigh_length_m"]["model"] / hl["thigh_length_m"]["reference"]
            md += ["", "## Hindlimb per muscle: scaling, Table 2, attachments", "",
                   f"l_mt ratio: this path against Charles's wrapped one over the grid, divided by the thigh ratio ({ratio:.3f}); "
                   "Table 2's factor: Table 2's l_opt over Charles's, divided by the same. Modenese: Appendix B's least squares "
                   "on the same paths. Attachments: distance of the origin and insertion to their bone's surface on the built "
                   "model, and (in brackets) where the registration had put them before the projection.", "",
                   "| muscle | method | l_mt ratio / thigh | Table 2 factor / thigh | l_opt (mm) ours / Modenese / Table 2 | "
                   "l_slack (mm) ours / Modenese / Table 2 | origin (mm) | insertion (mm) |", "|---|---|---|---|---|---|---|---|"]
            for r in hl["table2"]["rows"]:
                s_ = sc.get(r["muscle"], {})
                a = ad["rows"].get(r["muscle"], {})
                mo, pa = r["model"], r["paper"]

                def mm(x):
                    return "—" if x is None else f"{x * 1e3:.3f}"
                md.append(f"| {r['muscle']} | {s_.get('method', 'modenese')}{' (flagged)' if 'flag' in s_ else ''} | "
                          f"{s_.get('l_mt_ratio', float('nan')) / ratio:.2f} | {pa['l_opt'] / (s_.get('charles_l_opt_m', float('nan')) * 1e3) / ratio:.2f} | "
                          f"{mo['l_opt']:.2f} / {s_.get('modenese_l_opt_m', float('nan')) * 1e3:.2f} / {pa['l_opt']:.2f} | "
                          f"{mo['l_slack']:.2f} / {s_.get('modenese_l_slack_m', float('nan')) * 1e3:.2f} / {pa['l_slack']:.2f} | "
                          f"{mm(a.get('origin_m'))} ({mm(a.get('registered_origin_m'))}) | {mm(a.get('insertion_m'))} ({mm(a.get('registered_insertion_m'))}) |")
            for k, title in (("final", "on the built model"), ("registered", "as registered, before projection"),
                             ("pelvis_final", "on the pelvis, built model")):
                if ad.get(k):
                    md.append(f"\nOrigins and insertions {title}: median {ad[k]['median_m'] * 1e3:.3f} mm, p95 "
                              f"{ad[k]['p95_m'] * 1e3:.3f} mm, max {ad[k]['max_m'] * 1e3:.3f} mm ({ad[k]['points']} points)")
        md += ["", "## Fig. 6 reproduced", "", "![fig6](fig6.png)", "",
               "RMS difference of the normalised moment arms (via-point polylines, mbuild's kinematics): "
               + ", ".join(f"{k}: {v:.3f}" for k, v in hl["fig6_rms"].items())]
        fe = hl.get("fig6_engines")
        if fe:
            md += ["", f"In the exported files ({hl.get('paths', 'via_points')} paths): RMS against Charles's (moment arm / "
                   "thigh length) in OpenSim and in MuJoCo, and the largest difference between the two engines.", "",
                   "| muscle / coordinate | OpenSim | MuJoCo | max OpenSim - MuJoCo (mm) |", "|---|---|---|---|"]
            for k, v in fe.items():
                md.append(f"| {k} | {v['rms_opensim']:.4f} | {v['rms_mujoco']:.4f} | {v['max_engine_difference_m'] * 1e3:.4f} |")
        if hl.get("fig6_all"):
            all_rms = _rms(hl, "fig6_all")
            md += ["", "### Every hindlimb muscle over its main coordinate (via-point polylines, this model's kinematics "
                   "= OpenSim = MuJoCo to 1e-9 m)", "", "![fig6_all](fig6_all.png)", "",
                   f"RMS (moment arm / thigh length): median {np.median(list(all_rms.values())):.3f}, "
                   f"{sum(v <= 0.01 for v in all_rms.values())}/{len(all_rms)} within 0.01. "
                   + ", ".join(f"{k.split('/')[0]} {v:.3f}" for k, v in all_rms.items())]
    md += ["", "## Meshes", "", "| body | faces | watertight | degenerate faces | hull volume (mm³) | mass (mg) |",
           "|---|---|---|---|---|---|"]
    masses = results["masses"]
    for m in results["meshes"]:
        md.append(f"| {m['body']} | {m['faces']} | {'yes' if m['watertight'] else 'no'} | {m['degenerate_faces']} | "
                  f"{m['hull_volume_m3'] * 1e9:.2f} | {masses[m['body']] * 1e6:.3f} |")
    write_text(folder / "validation.md", "\n".join(md) + "\n")
