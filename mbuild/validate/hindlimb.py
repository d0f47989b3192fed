"""The hindlimb against the paper: every hindlimb muscle's parameters beside Table 2 with relative
errors, and Fig. 6 (moment arms normalised by thigh length, this model against Charles et al.'s in
OpenSim) with the RMS differences."""

from __future__ import annotations

import math

import numpy as np

from mbuild.core.model import Model
from mbuild.stages.muscles import table2
from mbuild.core import meshes
from mbuild.core.figures import png_bytes, pyplot
from mbuild.engines.opensim import quiet_opensim
from mbuild.validate.muscles import tendon_jacobian


def table2_comparison(model: Model) -> dict:
    rows, rel = [], {"f_max": [], "l_opt": [], "l_slack": [], "pennation": [], "ratio": []}
    t2 = table2()["hindlimb"]
    for m in model.muscles.values():
        if m.group != "hindlimb" or not m.name.startswith("R_"):
            continue
        t = t2.get(m.name[2:])
        if t is None:
            continue
        ours = {"f_max": m.f_max, "l_opt": m.l_opt * 1e3, "l_slack": m.l_slack * 1e3,
                "pennation": math.degrees(m.pennation), "ratio": m.l_slack / m.l_opt}
        paper = {"f_max": t["f_max_N"], "l_opt": t["l_opt_mm"], "l_slack": t["l_slack_mm"],
                 "pennation": t["pennation_deg"], "ratio": t["ratio"]}
        err = {k: (ours[k] - paper[k]) / paper[k] if paper[k] else None for k in ours}
        for k, e in err.items():
            if e is not None:
                rel[k].append(abs(e))
        rows.append({"muscle": m.name[2:], "model": ours, "paper": paper, "rel_error": err})
    return {"rows": rows, "median_abs_rel_error": {k: float(np.median(v)) if v else None for k, v in rel.items()}}


def beyond_half(model: Model, t2: dict, scaling: list[dict]) -> dict:
    """Each muscle more than 50 % from Table 2 in l_opt or l_slack, and why, where the build can
    say: Table 2 itself does not keep Charles's l_slack / l_opt (no scaling of Charles's muscle can
    then match both), or the rest-stretch bound lengthened the tendon (provisional, stated)."""
    sc = {r["muscle"][2:]: r for r in scaling}
    out = {}
    for r in t2["rows"]:
        e = r["rel_error"]
        if max(abs(e["l_opt"]), abs(e["l_slack"])) <= 0.5:
            continue
        c = sc.get(r["muscle"], {})
        why = []
        if c:
            change = r["paper"]["ratio"] / (c["charles_l_slack_m"] / c["charles_l_opt_m"])
            if abs(change - 1) > 0.5:
                why.append(f"Table 2's l_slack/l_opt is {change:.2f} x Charles's")
        note = model.muscles[f"R_{r['muscle']}"].provisional.get("l_slack", "")
        if "lengthened" in note:
            why.append(f"rest stretch: tendon {note}")
        out[r["muscle"]] = {"l_opt": e["l_opt"], "l_slack": e["l_slack"], "reasons": why}
    return out


def attachment_distances(model: Model, report: dict) -> dict:
    """Distance of every right hindlimb muscle's origin and insertion to the surface of the bone it
    is fixed to, measured on the built model (the bone's own mesh, in its own frame), beside the
    distance at which the registration had put it before any projection."""
    import trimesh

    queries, rows, via = {}, {}, []

    def distance(w):
        if w.body not in queries:
            b = model.bodies[w.body]
            mesh = meshes.load(b.mesh.path, b.mesh.scale)
            queries[w.body] = trimesh.proximity.ProximityQuery(trimesh.Trimesh(mesh.vertices, mesh.faces))
        return float(queries[w.body].on_surface(np.asarray(w.point)[None])[1][0])

    for m in model.muscles.values():
        if m.group != "hindlimb" or not m.name.startswith("R_"):
            continue
        ends = [distance(m.waypoints[0]), distance(m.waypoints[-1])]
        # a via point stands in for a tangent point on a wrap surface or a point on soft tissue:
        # off the bone by design, but how far says whether the path still runs through the limb
        via += [(distance(w), m.name[2:], w.body) for w in m.waypoints[1:-1]]
        reg = (report.get("attachments") or {}).get(m.name, {})
        rows[m.name[2:]] = {"origin_m": ends[0], "insertion_m": ends[1], "origin_body": m.waypoints[0].body,
                            "insertion_body": m.waypoints[-1].body,
                            "registered_origin_m": reg.get("origin_m"), "registered_insertion_m": reg.get("insertion_m")}

    def stats(keys):
        return stats_of([r[k] for r in rows.values() for k in keys if r[k] is not None])

    on_pelvis = [r[k] for r in rows.values() for k, b in (("origin_m", "origin_body"), ("insertion_m", "insertion_body"))
                 if r[b] == "Pelvis"]
    via.sort(key=lambda r: (-r[0], r[1]))
    # per bone: the recipe's soft-tissue depth (via_point_fit.off_bone) is per bone
    by_body = {}
    for d, _, b in via:
        by_body.setdefault(b, []).append(d)
    return {"via_points_by_body": {b: stats_of(d) for b, d in sorted(by_body.items())},"rows": rows, "final": stats(["origin_m", "insertion_m"]),
            "registered": stats(["registered_origin_m", "registered_insertion_m"]), "pelvis_final": stats_of(on_pelvis),
            "via_points": stats_of([d for d, _, _ in via]),
            "via_points_farthest": [{"muscle": n, "body": b, "distance_m": d} for d, n, b in via[:5]]}


def stats_of(d) -> dict | None:
    d = np.asarray(d, float)
    return {"median_m": float(np.median(d)), "p95_m": float(np.percentile(d, 95)), "max_m": float(d.max()),
            "points": int(len(d))} if len(d) else None


def fig6_rms(report: dict, key: str = "fig6") -> dict:
    ratio_c, ratio_m = report["thigh_length_m"]["reference"], report["thigh_length_m"]["model"]
    out = {}
    for key, c in report.get(key, {}).items():
        a = np.array(c["charles_m"]) / ratio_c
        b = np.array(c["model_m"]) / ratio_m
        out[key] = float(np.sqrt(np.mean((a - b) ** 2)))
    return out


def fig6_engines(files: dict, report: dict) -> dict:
    """Fig. 6's six muscles in the exported files, OpenSim (.osim) and MuJoCo (MJCF), at the mapped
    poses of each Charles coordinate's sweep: the moment arm about that coordinate is the chain rule
    over this model's DoFs, sum_d dl/dq_d dq_d/dq_charles. With via-point polylines the engines agree
    with mbuild's own curve to 1e-9 m; with native wrapping each engine wraps in its own way."""
    import mujoco

    osim = quiet_opensim()
    om = osim.Model(str(files["osim"]))
    state = om.initSystem()
    coords = om.getCoordinateSet()
    mm = mujoco.MjModel.from_xml_path(str(files["mjcf"]))
    d = mujoco.MjData(mm)
    ratio_c, ratio_m = report["thigh_length_m"]["reference"], report["thigh_length_m"]["model"]
    out = {}
    for key, fp in report["fig6_poses"].items():
        name = "R_" + key.split("/")[0]
        gp = om.getMuscles().get(name).getGeometryPath()
        t = mm.tendon(name).id
        dofadr = [mm.joint(n).dofadr[0] for n in fp["dofs"]]
        qadr = [mm.joint(n).qposadr[0] for n in fp["dofs"]]
        o_ma, m_ma = [], []
        for q, J in zip(np.array(fp["q"]), np.array(fp["dq_dcharles"])):
            for i in range(coords.getSize()):
                coords.get(i).setValue(state, 0.0, False)
            for n, v in zip(fp["dofs"], q):
                coords.get(n).setValue(state, float(v), False)
            om.realizePosition(state)
            o_ma.append(sum(-gp.computeMomentArm(state, coords.get(n)) * j for n, j in zip(fp["dofs"], J)))
            d.qpos[:] = mm.qpos0
            d.qpos[qadr] = q
            mujoco.mj_kinematics(mm, d)
            mujoco.mj_comPos(mm, d)
            mujoco.mj_tendon(mm, d)
            m_ma.append(float(tendon_jacobian(mm, d, t)[dofadr] @ J))
        ref = np.array(report["fig6"][key]["charles_m"]) / ratio_c
        o_ma, m_ma = np.array(o_ma), np.array(m_ma)
        out[key] = {"opensim_m": o_ma.tolist(), "mujoco_m": m_ma.tolist(),
                    "rms_opensim": float(np.sqrt(np.mean((o_ma / ratio_m - ref) ** 2))),
                    "rms_mujoco": float(np.sqrt(np.mean((m_ma / ratio_m - ref) ** 2))),
                    "max_engine_difference_m": float(np.abs(o_ma - m_ma).max())}
    return out


def fig6_png(report: dict) -> bytes:
    plt = pyplot()
    ratio_c, ratio_m = report["thigh_length_m"]["reference"], report["thigh_length_m"]["model"]
    rms = fig6_rms(report)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    panels = {"Hip_flexion_r": 0, "Knee_extension_r": 1, "Ankle_flexion_r": 2}
    titles = ["(A) hip flexion-extension", "(B) knee flexion-extension", "(C) ankle flexion-extension"]
    for i, (key, c) in enumerate(report["fig6"].items()):
        name, dof = key.split("/")
        ax = axes[panels[dof]]
        color = f"C{i % 2}"
        ang = np.degrees(c["angle_rad"])
        ax.plot(ang, np.array(c["charles_m"]) / ratio_c, ":", color=color, lw=2, label=f"{name} Charles")
        ax.plot(ang, np.array(c["model_m"]) / ratio_m, "-", color=color, label=f"{name} this model (RMS {rms[key]:.3f})")
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=10)
        ax.set_xlabel("Charles coordinate (deg)")
        ax.axhline(0, color="0.7", lw=0.8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("moment arm dl/dq / thigh length")
    fig.suptitle("Fig. 6 reproduced: moment arms normalised by thigh length "
                 f"({ratio_c * 1e3:.2f} mm Charles, {ratio_m * 1e3:.1f} mm this model)", fontsize=10)
    fig.tight_layout()
    return png_bytes(fig)


def forelimb_slack_comparison(estimates: list[dict]) -> dict:
    """Appendix C's l_slack beside Table 2's, and whether Table 2's lies in the interval of l_slack
    values that the non-identifiable problem admits."""
    t2 = table2()["forelimb"]
    rows = []
    for e in estimates:
        paper = t2.get(e["muscle"][2:])
        iv = e["identifiable_interval_m"]
        paper_m = paper["l_slack_mm"] * 1e-3 if paper else None
        rows.append({"muscle": e["muscle"], "l_slack_m": e["l_slack_m"], "table2_m": paper_m, "interval_m": iv,
                     "rel_error": (e["l_slack_m"] - paper_m) / paper_m if paper_m else None,
                     "table2_inside": bool(iv and paper_m and iv[0] <= paper_m <= iv[1]) if paper_m else None})
    errs = [abs(r["rel_error"]) for r in rows if r["rel_error"] is not None]
    return {"rows": rows, "median_abs_rel_error": float(np.median(errs)) if errs else None,
            "table2_inside": sum(1 for r in rows if r["table2_inside"]),
            "compared": sum(1 for r in rows if r["table2_m"] is not None)}


def fig6_all_png(report: dict) -> bytes:
    """Every hindlimb muscle's moment arm over its main coordinate, this model against Charles's."""
    plt = pyplot()
    ratio_c, ratio_m = report["thigh_length_m"]["reference"], report["thigh_length_m"]["model"]
    rms = fig6_rms(report, "fig6_all")
    items = list(report["fig6_all"].items())
    cols = 7
    rows = -(-len(items) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 1.9 * rows), squeeze=False)
    for ax, (key, c) in zip(axes.ravel(), items):
        name, dof = key.split("/")
        ang = np.degrees(c["angle_rad"])
        ax.plot(ang, np.array(c["charles_m"]) / ratio_c, ":", color="C0", lw=1.8)
        ax.plot(ang, np.array(c["model_m"]) / ratio_m, "-", color="C1", lw=1.2)
        ax.axhline(0, color="0.7", lw=0.6)
        # the side suffix only ("Hip_rotation_r" -> "Hip rotation"; replace('_r', '') gave "Hipotation")
        ax.set_title(f"{name} / {dof.removesuffix('_r').replace('_', ' ')}\nRMS {rms[key]:.3f}", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.locator_params(nbins=4)  # fewer tick labels: drawing the 42 panels' text is most of the time
    for ax in axes.ravel()[len(items):]:
        ax.axis("off")
    fig.suptitle("Moment arm / thigh length over each muscle's main coordinate (deg): Charles et al. in OpenSim "
                 "(dotted) and this model (solid)", fontsize=9)
    # fixed margins: tight_layout measured every one of the 42 panels' labels (a third of the figure's time)
    fig.subplots_adjust(left=0.03, right=0.995, bottom=0.03, top=0.935, wspace=0.32, hspace=0.62)
    return png_bytes(fig)
