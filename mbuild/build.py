"""`mbuild build`: recipe -> IR -> stages -> back ends -> validation, into one output folder.

Outputs are assembled in a staging folder beside the output folder and moved in file by file with
atomic renames only once every stage has succeeded, so a failed build leaves the previous outputs
as they were. A stamp of the inputs (recipe, manifest, mbuild's code, options) lets a rebuild with
nothing changed return at once."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from . import recipe as recipe_mod
from .atomic import write_text
from .io import mjcf, osim, sidecar, urdf
from .model import Model
from .stages import inertia
from .validate import crosssim, report, skeleton
from .validate import muscles as muscle_check

OUTPUTS = ("urdf", "mjcf", "osim")
SUFFIX = {"urdf": ".urdf", "mjcf": ".xml", "osim": ".osim"}
PACKAGE = Path(__file__).resolve().parent


def output_files(model_name: str, out: Path) -> dict[str, Path]:
    return {fmt: out / f"{model_name}{SUFFIX[fmt]}" for fmt in OUTPUTS}


def _stamp(recipe_path: Path, doc: dict, manifest_path: Path, options: dict) -> str:
    h = hashlib.sha256()
    h.update(json.dumps(doc, sort_keys=True).encode())
    h.update(Path(manifest_path).read_bytes())
    for tables in sorted((PACKAGE.parent / "sources" / "tables").glob("*.yaml")):
        h.update(tables.read_bytes())
    for src in sorted(PACKAGE.rglob("*")):
        if src.suffix in (".py", ".json"):
            h.update(src.relative_to(PACKAGE).as_posix().encode())
            h.update(src.read_bytes())
    h.update(json.dumps(options, sort_keys=True).encode())
    return h.hexdigest()


def skeleton_artefact(model: Model) -> dict:
    return {
        "model": model.name,
        "root": model.root,
        "floating": model.floating,
        "bodies": [
            {"name": b, "group": model.bodies[b].group,
             "mesh": model.bodies[b].mesh.key if model.bodies[b].mesh else None,
             **({"parent": model.joints[b].parent, "joint": model.joints[b].name,
                 "position_m": model.joints[b].position.tolist(),
                 "dofs": [{"name": d.name, "axis": d.axis.tolist(), "range_rad": [d.lower, d.upper]}
                          for d in model.joints[b].dofs]} if b in model.joints else {})}
            for b in model.order()
        ],
    }


def inertia_artefact(model: Model, summary: dict) -> dict:
    return {
        **summary,
        "bodies": {b.name: {"mass_kg": b.inertial.mass, "com_m": b.inertial.com.tolist(),
                            "inertia_kg_m2": b.inertial.inertia.tolist()} for b in model.bones()},
    }


def _dump(obj) -> str:
    return json.dumps(obj, indent=1, sort_keys=False) + "\n"


def export_all(model: Model, folder: Path) -> dict[str, Path]:
    files = output_files(model.name, folder)
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    for b in model.bones():
        shutil.copyfile(b.mesh.path, meshes / b.mesh.filename)
    urdf.export(model, files["urdf"])
    # the sidecar carries what URDF cannot say: the muscles and the limit springs
    sidecar.export(model, folder / f"{model.name}.muscles.yaml")
    mjcf.export(model, files["mjcf"])
    osim.export(model, files["osim"])
    return files


def validate(model: Model, files: dict[str, Path] | None, n_poses: int = 50, log=print,
             compare_paper: bool = False) -> dict:
    facts = skeleton.paper_facts()
    rest = model.pose_vector(model.poses.get("rest", {}))
    results = {
        "model": model.name,
        "compare_paper": compare_paper,
        "paper": facts,
        "counts": skeleton.counts(model),
        "ranges": skeleton.ranges_vs_table1(model),
        "collinear_dofs": skeleton.collinear_dofs(model),
        "inertia_checks": skeleton.inertia_checks(model),
        "masses": {b.name: b.inertial.mass for b in model.bones()},
        "length": skeleton.nose_to_tail(model, rest),
    }
    if "reduce" in model.stage_reports:
        results["reduce"] = model.stage_reports["reduce"]
    log("validate: meshes")
    results["meshes"] = skeleton.mesh_report(model)
    if files:
        log(f"validate: cross-simulator check, {n_poses} random poses (pybullet, MuJoCo, OpenSim)")
        results["crosssim"] = crosssim.compare(model, files, n_poses=n_poses)
    if model.muscles:
        from .stages.muscles import length_ranges, span

        ranges = length_ranges(model)
        results["muscles"] = [
            {"name": m.name, "f_max_N": m.f_max, "l_opt_m": m.l_opt, "l_slack_m": m.l_slack,
             "pennation_deg": float(np.degrees(m.pennation)), "v_max_m_s": m.v_max,
             "waypoints": len(m.waypoints), "dofs": span(model, m), "length_range_m": list(ranges[m.name]),
             "provisional": m.provisional}
            for m in model.muscles.values()]
        from .stages import rest_stretch

        results["fibre_lengths"] = {**rest_stretch.distribution(model),
                                    "rest_stretch": model.stage_reports.get("rest_stretch")}
        from .validate import hindlimb as hl

        if "l_slack" in model.stage_reports:
            results["forelimb_l_slack"] = hl.forelimb_slack_comparison(model.stage_reports["l_slack"])
        if "hindlimb" in model.stage_reports:
            rep = model.stage_reports["hindlimb"]
            results["hindlimb"] = {k: rep[k] for k in ("registration", "via_points", "scaling", "thigh_length_m", "fig6")}
            results["hindlimb"]["table2"] = hl.table2_comparison(model)
            results["hindlimb"]["fig6_rms"] = hl.fig6_rms(rep)
        if files:
            log(f"validate: muscle paths, {len(model.muscles)} muscles x spanned DoFs x 11 poses (OpenSim, MuJoCo)")
            results["muscle_crosssim"] = muscle_check.compare(model, files)
    return results


def build(recipe_path: Path, out: Path | None = None, data: str | None = None, fix_root: bool = False,
          n_poses: int = 50, force: bool = False, log=print) -> tuple[int, Path]:
    """Run every stage; return (exit code, output folder). Raises MbuildError on bad input."""
    recipe_path = Path(recipe_path)
    model, doc, manifest = recipe_mod.load(recipe_path, data, log=log)
    if fix_root:
        model.floating = False
    out = Path(out) if out else Path("build") / model.name
    stamp = _stamp(recipe_path, doc, manifest.path, {"fix_root": fix_root, "poses": n_poses, "data": str(manifest.root)})
    stamp_file = out / ".mbuild-stamp"
    files = output_files(model.name, out)
    if not force and stamp_file.is_file() and stamp_file.read_text().strip() == stamp and all(
        f.is_file() for f in files.values()
    ):
        log(f"{out}: up to date")
        for line in report.summary_lines(json.loads((out / "report" / "validation.json").read_text())):
            log("  " + line)
        return 0, out

    log(f"inertia: {doc['inertia']['method']} at {doc['inertia'].get('density', 1000.0)} kg/m^3")
    summary = inertia.compute(model, doc["inertia"], progress=_progress(log, "inertia"))
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-", dir=out.parent))
    try:
        write_text(staging / "stages" / "skeleton.json", _dump(skeleton_artefact(model)))
        write_text(staging / "stages" / "inertia.json", _dump(inertia_artefact(model, summary)))
        log("export: URDF, MJCF, OpenSim")
        staged = export_all(model, staging)
        results = validate(model, staged, n_poses=n_poses, log=log,
                           compare_paper=doc.get("validate", {}).get("paper", False))
        results["inertia"] = summary
        report.write(results, staging / "report")
        _move_into(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    write_text(stamp_file, stamp + "\n")
    log(f"built {out}/")
    for line in report.summary_lines(results):
        log("  " + line)
    return (0 if all(report.passed(results).values()) else 1), out


def _move_into(staging: Path, out: Path) -> None:
    for src in sorted(p for p in staging.rglob("*") if p.is_file()):
        dst = out / src.relative_to(staging)
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src, dst)


def _progress(log, stage: str):
    def report_progress(i: int, n: int, name: str) -> None:
        if i == n or i % 20 == 0:
            log(f"{stage}: {i}/{n} bones")

    return report_progress
