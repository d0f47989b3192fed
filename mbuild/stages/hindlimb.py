"""The hindlimb from Charles et al.'s model (paper §II-C2a, §II-C3a, Appendix B): register the bones,
carry the 42 muscles over, replace wrapping by fitted via points (or keep Charles's wrap objects,
carried onto the bones: `paths: wrapping`), scale l_opt and l_slack, mirror onto the left. The
result is cached by the content of everything it depends on."""

from __future__ import annotations

import numpy as np
import yaml

from mbuild.inputs import cache
from mbuild.inputs import osim_read
from mbuild.core.kinematics import Kinematics, MusclePaths, zero_pose_frames
from mbuild.core.model import Model, Muscle, PathWrap, Waypoint
from mbuild.core.errors import MbuildError
from mbuild.inputs.sources import Manifest
from mbuild.stages import register, scale, transfer, viapoints, wraps
from mbuild.stages.muscles import mirror

# paper Fig. 6: two muscles per joint, moment arms about the joint's flexion
FIG6 = [("PECT", "Hip_flexion_r"), ("BFA", "Hip_flexion_r"), ("SM", "Knee_extension_r"),
        ("VI", "Knee_extension_r"), ("MG", "Ankle_flexion_r"), ("TA", "Ankle_flexion_r")]


CODE = ("stages/register.py", "stages/surface.py", "stages/transfer.py", "stages/viapoints.py", "stages/scale.py",
        "stages/hindlimb.py", "stages/muscles.py", "stages/wraps.py", "core/kinematics.py", "core/muscle.py", "inputs/osim_read.py", "core/meshes.py")


def muscle_to_json(m: Muscle) -> dict:
    return {"name": m.name, "f_max": m.f_max, "l_opt": m.l_opt, "l_slack": m.l_slack, "pennation": m.pennation,
            "v_max": m.v_max, "group": m.group, "provisional": m.provisional,
            "waypoints": [[w.body, [float(x) for x in w.point]] for w in m.waypoints],
            "wraps": list(m.wraps), "path_wraps": {w: [p.method, list(p.range)] for w, p in m.path_wraps.items()}}


def muscle_from_json(d: dict) -> Muscle:
    return Muscle(d["name"], d["f_max"], d["l_opt"], d["l_slack"], d["pennation"], d["v_max"],
                  [Waypoint(b, np.array(p)) for b, p in d["waypoints"]], d["provisional"], d["group"],
                  wraps=d.get("wraps", []),
                  path_wraps={w: PathWrap(m, tuple(r)) for w, (m, r) in d.get("path_wraps", {}).items()})


def check_extra(extra: dict, muscles: list[Muscle], file: str | None) -> None:
    """`via_point_fit.extra` names transferred muscles, and bodies one of their ends is on."""
    ends = {m.name[2:]: {m.waypoints[0].body, m.waypoints[-1].body} for m in muscles}
    for name, bodies in extra.items():
        key = f"hindlimb.via_point_fit.extra.{name}"
        if name not in ends:
            raise MbuildError(f"no hindlimb muscle {name!r} (expected one of {', '.join(sorted(ends))})", file=file, key=key)
        for b in bodies:
            if b not in ends[name]:
                raise MbuildError(f"{b!r} carries neither end of {name} (its origin and insertion are on "
                                  f"{', '.join(sorted(ends[name]))})", file=file, key=key)


def fig6_poses(sweeps, charles: Model, model: Model, dof: str) -> dict:
    """The mapped poses of one Charles coordinate's sweep and d(mouse DoFs)/d(that coordinate),
    over the mouse DoFs that move: what an engine needs to give Fig. 6 for an exported model."""
    rows = sweeps.rows([dof])
    col = charles.dof_names().index(dof)
    Qm, J = sweeps.Qm[rows], sweeps.J[rows][:, :, col]
    used = np.flatnonzero((np.abs(Qm) > 0).any(0) | (np.abs(J) > 1e-12).any(0))
    names = model.dof_names()
    return {"dofs": [names[i] for i in used], "q": Qm[:, used].tolist(), "dq_dcharles": J[:, used].tolist()}


def build(model: Model, settings: dict, manifest: Manifest, bodies_doc: list, log=None,
          file: str | None = None) -> tuple[list[Muscle], dict]:
    k = cache.key(settings, bodies_doc, {s: src.sha256 for s, src in sorted(manifest.sources.items())},
                  register.LANDMARKS.read_text(), code=CODE)
    doc = cache.load("hindlimb", k)
    if doc is not None:
        model.wrap_objects.update({d["name"]: wraps.from_json(d) for d in doc.get("wrap_objects", [])})
        return [muscle_from_json(d) for d in doc["muscles"]], doc["report"]
    say = log or (lambda s: None)
    ref_path = manifest.resolve(settings["reference"])
    charles = osim_read.read(ref_path, warn=lambda s: None)
    cfg = yaml.safe_load(register.LANDMARKS.read_text())
    refine, warp = settings.get("refine") == "icp", settings.get("warp") == "thin_plate_spline"
    say("hindlimb: registering the Charles bones (landmarks" + (", ICP" if refine else "") + (", TPS" if warp else "") + ")")
    regs = register.register(model, charles, manifest, cfg, refine=refine, warp=warp)
    muscles, attachments = transfer.transfer_muscles(model, charles, regs, cfg,
                                                     on_surface=settings.get("attachments") == "on_surface")
    pose_map = transfer.PoseMap(model, charles, regs, cfg)
    thigh = settings["thigh_length"]
    native = settings.get("paths", "via_points") == "wrapping"
    ratio = thigh["model"] / thigh["reference"]
    say("hindlimb: mapping Charles poses, OpenSim reference moment arms")
    sweeps = viapoints.Sweeps(charles, pose_map)
    ref = viapoints.OpenSimReference(ref_path)
    # the transferred paths before any via point: what native wrapping starts from
    polylines = {m.name: list(m.waypoints) for m in muscles}
    via, vf = [], settings.get("via_point_fit", {})
    check_extra(vf.get("extra", {}), muscles, file)
    off_bone = viapoints.OffBone(model, vf["off_bone"]) if vf.get("off_bone") else None
    for i, m in enumerate(muscles):
        via.append(viapoints.fit(model, charles, m, ref, sweeps, regs, cfg, ratio, bound=vf.get("bound", 0.002),
                                 path_points=vf.get("path_points", False), extra=vf.get("extra", {}).get(m.name[2:], []),
                                 off_bone=off_bone)
                   if settings.get("via_points") == "fit" else {"muscle": m.name})
        if (i + 1) % 14 == 0:
            say(f"hindlimb: via points {i + 1}/{len(muscles)}")
    scaled, grid_cache = [], {}
    for i, m in enumerate(muscles):
        dofs = [d for d in charles.spanned_dofs([w.body for w in charles.muscles[m.name[2:]].waypoints])
                if d in sweeps.dofs]
        r = scale.modenese(model, charles, m, ref, pose_map, dofs, settings.get("grid", 5), grid_cache)
        r["modenese_l_opt_m"], r["modenese_l_slack_m"] = r["l_opt_m"], r["l_slack_m"]
        # far from the thigh-ratio scaling of Charles's value: the grid barely varies the fibre length
        # or this path's length, and the least squares is ill-determined. Such a muscle is scaled
        # uniformly instead, by its own l_mt ratio, keeping Charles's l_slack / l_opt; flagged
        factor = r["l_opt_m"] / (ratio * r["charles_l_opt_m"])
        if settings.get("scaling", "modenese") == "l_mt_ratio":
            r["method"] = "l_mt_ratio"
            r["l_opt_m"] = r["l_mt_ratio"] * r["charles_l_opt_m"]
            r["l_slack_m"] = r["l_mt_ratio"] * r["charles_l_slack_m"]
        elif not 1 / 3 < factor < 3:
            r["flag"] = (f"least squares ill-determined (l_opt {factor:.2f} x the thigh-ratio scaling); "
                         f"scaled uniformly by the l_mt ratio {r['l_mt_ratio']:.3f}")
            r["l_opt_m"] = r["l_mt_ratio"] * r["charles_l_opt_m"]
            r["l_slack_m"] = r["l_mt_ratio"] * r["charles_l_slack_m"]
            m.provisional["l_opt"] = m.provisional["l_slack"] = r["flag"]
        m.l_opt, m.l_slack = r["l_opt_m"], r["l_slack_m"]
        m.v_max = 10.0 * m.l_opt
        scaled.append(r)
        if (i + 1) % 14 == 0:
            say(f"hindlimb: scaling {i + 1}/{len(muscles)}")
    def curve(m, dof):
        rows = sweeps.rows([dof])
        Qc, Qm, J = sweeps.Qc[rows], sweeps.Qm[rows], sweeps.J[rows]
        col = charles.dof_names().index(dof)
        _, dLc = ref.length_and_dl(m.name[2:], charles.dof_names(), Qc, [dof])
        kin = Kinematics(model, only=sorted({w.body for w in m.waypoints}))
        _, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Qm)
        mine = np.einsum("pd,pd->p", dL[:, 0, :], J[:, :, col])
        return {"angle_rad": Qc[:, col].tolist(), "charles_m": dLc[:, 0].tolist(), "model_m": mine.tolist()}

    by_name = {m.name: m for m in muscles}
    fig6 = {f"{name}/{dof}": curve(by_name[f"R_{name}"], dof) for name, dof in FIG6}
    # every muscle over its main DoF: the spanned coordinate with the largest Charles moment arms
    fig6_all = {}
    for m in muscles:
        spanned = [d for d in charles.spanned_dofs([w.body for w in charles.muscles[m.name[2:]].waypoints])
                   if d in sweeps.dofs]
        curves = {d: curve(m, d) for d in spanned}
        main = max(curves, key=lambda d: float(np.sqrt(np.mean(np.square(curves[d]["charles_m"])))))
        fig6_all[f"{m.name[2:]}/{main}"] = curves[main]
    poses = pose_map.check(sweeps.Qc)
    # Fig. 6 above is the via-point polylines'; with native wrapping the engines give it (validate)
    for m in muscles:
        if native and m.wraps:
            # Charles's path points and wraps; l_opt and l_slack stay those of the via-point path,
            # whose length the fit holds near the wrapped one
            m.waypoints = polylines[m.name]
            wraps.wrapped(m)
        else:
            m.wraps, m.path_wraps = [], {}
    objects = wraps.carry(model, charles, regs, cfg, sorted({w[2:] for m in muscles for w in m.wraps}))
    if settings.get("mirror", True):
        frames = zero_pose_frames(model)
        left = [mirror(m, "L", model, frames) for m in muscles]
        for m in left:
            m.wraps = ["L" + w[1:] for w in m.wraps]
            m.path_wraps = {"L" + w[1:]: p for w, p in m.path_wraps.items()}
        muscles = muscles + left
        objects.update(wraps.mirrored(model, objects))
    model.wrap_objects.update(objects)
    report = {
        "registration": {b: {"method": r.method, "charles_body": r.charles_body, "body": r.frame_body,
                             "rms_landmark_residual_m": r.rms_residual, "surface_distance": r.surface_distance,
                             "steps": r.stages,
                             "singular_values": [float(x) for x in np.linalg.svd(r.A, compute_uv=False)],
                             "landmarks": {n: {"charles": a.tolist(), "model": b.tolist()} for n, (a, b) in r.landmarks.items()}}
                         for b, r in regs.items()},
        "attachments": attachments,
        "via_points": via,
        "scaling": scaled,
        "thigh_ratio": ratio,
        "thigh_length_m": thigh,
        "fig6": fig6,
        "fig6_all": fig6_all,
        "pose_map": poses,
        "paths": "wrapping" if native else "via_points",
        "fig6_poses": {f"{name}/{dof}": fig6_poses(sweeps, charles, model, dof) for name, dof in FIG6},
    }
    cache.store("hindlimb", k, {"muscles": [muscle_to_json(m) for m in muscles], "report": report,
                                "wrap_objects": [wraps.to_json(w) for w in objects.values()]})
    return muscles, report
