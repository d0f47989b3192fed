"""`mbuild build`: recipe -> IR -> stages -> back ends -> validation, into one output folder.

The outputs are one set: everything, the stamp included, is written into a staging folder beside
the output folder, which then replaces the old folder whole (mbuild.core.files.swap_in), and only if
validation passed (unless --keep-failed). Files in the old folder that no build wrote (analysis/)
are carried over. The stamp holds a hash of the inputs (recipe, manifest, mbuild's code, options),
whether validation passed and the size and sha256 of every output file; a rebuild returns at once
only if all of that still holds. Builds into one folder take turns (a lock file beside it)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from mbuild.core import files as atomic
from mbuild.core import outfolder
from mbuild.core.files import write_text
from mbuild.engines.worker import Background
from mbuild.core.errors import MbuildError
from mbuild.backends import mjcf, osim, sidecar, urdf
from mbuild.core.model import Model
from mbuild.inputs.sources import TABLES
from mbuild.core.stamp import STAMP, STAMP_SCHEMA, read_stamp, recipe_digest
from mbuild.core.kinematics import length_ranges, span
from mbuild.core.wrapplan import Plan
from mbuild.stages import pipeline, rest_stretch
from mbuild.validate import hindlimb as hl
from mbuild.validate import crosssim, skeleton
from mbuild.report import validation as report
from mbuild.validate import muscles as muscle_check

OUTPUTS = ("urdf", "mjcf", "osim")
SUFFIX = {"urdf": ".urdf", "mjcf": ".xml", "osim": ".osim"}
PACKAGE = Path(__file__).resolve().parents[1]  # the mbuild package


def output_files(model_name: str, out: Path) -> dict[str, Path]:
    return {fmt: out / f"{model_name}{SUFFIX[fmt]}" for fmt in OUTPUTS}


def _stamp(recipe_path: Path, doc: dict, manifest_path: Path, options: dict) -> str:
    h = hashlib.sha256()
    h.update(json.dumps(doc, sort_keys=True).encode())
    h.update(Path(manifest_path).read_bytes())
    for tables in sorted(TABLES.glob("*.yaml")):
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


def export_all(model: Model, folder: Path, wrap_plan: Plan | None = None) -> dict[str, Path]:
    """Every file of the model into `folder`; without `wrap_plan`, the pipeline's writer passes run
    here first (as for a model loaded and given its inertias by hand)."""
    if wrap_plan is None:
        wrap_plan = pipeline.writer_passes(model)
    files = output_files(model.name, folder)
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    for b in model.bones():
        shutil.copyfile(b.mesh.path, meshes / b.mesh.filename)
    urdf.export(model, files["urdf"])
    # the sidecar carries what URDF cannot say: the muscles and the limit springs
    sidecar.export(model, folder / f"{model.name}.muscles.yaml")
    mjcf.export(model, files["mjcf"], wrap_plan=wrap_plan)
    # the simulation settings in an OpenSim setup file beside the .osim (osim.write_setup)
    osim.export(model, files["osim"], setup=True)
    if osim.settings(model)["y_up_variant"]:
        osim.export(model, osim.y_up_file(files["osim"]), setup=True, up="y")
    return files


def validate(model: Model, files: dict[str, Path] | None, n_poses: int = 50, log=print,
             compare_paper: bool = False, background: Background | None = None, meanwhile=None) -> dict:
    """The validation results. The muscle-path check of the files runs in `background`'s worker
    process (an own one if not given) while the rest is computed here; `meanwhile(results)` is
    called with everything else before waiting for it."""
    if background is None:
        with Background() as bg:
            return validate(model, files, n_poses, log, compare_paper, bg, meanwhile)
    muscle_paths = background.submit(muscle_check.compare, model, files) if files and model.muscles else None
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
    if model.reports.reduce is not None:
        results["reduce"] = model.reports.reduce
    log("validate: meshes")
    results["meshes"] = skeleton.mesh_report(model)
    if files:
        log(f"validate: cross-simulator check, {n_poses} random poses (pybullet, MuJoCo, OpenSim)")
        results["crosssim"] = crosssim.compare(model, files, n_poses=n_poses)
    if model.muscles:
        ranges = length_ranges(model)
        results["muscles"] = [
            {"name": m.name, "f_max_N": m.f_max, "l_opt_m": m.l_opt, "l_slack_m": m.l_slack,
             "pennation_deg": float(np.degrees(m.pennation)), "v_max_m_s": m.v_max,
             "waypoints": len(m.waypoints), "dofs": span(model, m), "length_range_m": list(ranges[m.name]),
             "provisional": m.provisional}
            for m in model.muscles.values()]
        results["fibre_lengths"] = {**rest_stretch.distribution(model),
                                    "rest_stretch": model.reports.rest_stretch}
        if model.reports.l_slack is not None:
            results["forelimb_l_slack"] = hl.forelimb_slack_comparison(model.reports.l_slack)
        if model.reports.hindlimb is not None:
            rep = model.reports.hindlimb
            results["hindlimb"] = {k: rep[k] for k in ("registration", "via_points", "scaling", "thigh_length_m", "fig6",
                                                        "fig6_all", "attachments", "pose_map", "thigh_ratio") if k in rep}
            results["hindlimb"]["table2"] = hl.table2_comparison(model)
            results["hindlimb"]["fig6_rms"] = hl.fig6_rms(rep)
            results["hindlimb"]["attachment_distances"] = hl.attachment_distances(model, rep)
            results["hindlimb"]["table2_beyond_half"] = hl.beyond_half(model, results["hindlimb"]["table2"], rep["scaling"])
            results["hindlimb"]["paths"] = rep.get("paths", "via_points")
            if files and rep.get("fig6_poses"):
                dofs = {d.name for d in model.dofs()}
                welded = sorted({n for fp in rep["fig6_poses"].values() for n in fp["dofs"]} - dofs)
                if welded:  # a reduced variant: its files cannot take the mapped poses
                    log(f"validate: Fig. 6 in the engines skipped: {', '.join(welded)} welded in this variant")
                    results["hindlimb"]["fig6_engines_skipped"] = f"welded in this variant: {', '.join(welded)}"
                else:
                    log("validate: Fig. 6 in OpenSim and MuJoCo on the exported files")
                    results["hindlimb"]["fig6_engines"] = hl.fig6_engines(files, rep)
    if meanwhile is not None:
        meanwhile(results)
    if muscle_paths is not None:
        log(f"validate: muscle paths, {len(model.muscles)} muscles x spanned DoFs x 11 poses (OpenSim, MuJoCo)")
        results["muscle_crosssim"] = muscle_paths.result()
    return results


# what a build writes at the top of its folder besides <name>.*; anything else found in an old
# folder (e.g. analysis/ from `mbuild analyse`) is carried over into the new one
_BUILT_DIRS = ("meshes", "report", "stages")


def up_to_date(out: Path, inputs: str) -> bool:
    """The stamp says these inputs, a passing validation, and every output file it lists is there unchanged."""
    doc = read_stamp(out)
    return bool(doc and doc.get("inputs") == inputs and doc.get("passed") is True and doc["files"]
                and atomic.matches(out, doc["files"]))


def _legacy_built(claim: outfolder.Claim, model_name: str) -> tuple[str, ...]:
    """What a build of an older mbuild wrote, recognised by name (its stamp lists no files); for a
    folder with a current stamp, or none, nothing is recognised by name."""
    if claim.stamp is None or isinstance(claim.stamp.get("files"), dict) or not claim.path.is_dir():
        return ()
    return tuple(p.name for p in claim.path.iterdir() if p.name in _BUILT_DIRS or p.name.startswith(f"{model_name}."))


def _check_writable(out: Path) -> None:
    """Fail early and cleanly (naming the path) if the output folder cannot be written."""
    parent = out.parent
    existing = next(p for p in [parent, *parent.parents] if p.exists() or p == Path(p.anchor) or p == Path("."))
    if not existing.is_dir():
        raise MbuildError("cannot write the outputs: this is a file, not a folder", file=existing)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise MbuildError("cannot write the outputs: the folder is read-only", file=existing)
    outfolder.probe_writable(existing)  # a read-only file system or a full disk, found before the work
    if out.exists() and not out.is_dir():
        raise MbuildError("cannot write the outputs: the output folder is a file", file=out)
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise MbuildError("cannot replace the outputs: the output folder is read-only", file=out)
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise MbuildError(f"cannot create the output folder's parent: {e.strerror}", file=e.filename or parent) from e


def build(recipe_path: Path, out: Path | None = None, data: str | None = None, fix_root: bool = False,
          n_poses: int = 50, force: bool = False, log=print, keep_failed: Path | None = None,
          force_into: bool = False) -> tuple[int, Path]:
    """Run every stage; return (exit code, output folder). Raises MbuildError on bad input.

    The outputs replace the folder `out` as one set, and only if validation passed (else they are
    discarded, or written to `keep_failed` if given)."""
    recipe_path = outfolder.regular_input(Path(recipe_path), "recipe")
    if out is not None:  # before the stages run
        outfolder.claim_folder(out, inputs=[recipe_path, data], protect=[data], force_into=force_into,
                               command="build")
        _check_writable(Path(out))
    model, doc, manifest = pipeline.load(recipe_path, data, log=log)
    if fix_root:
        model.floating = False
    out = Path(out) if out else Path("build") / model.name
    inputs_used = [recipe_path, manifest.path, manifest.root]
    doc_digest = recipe_digest(doc)  # as read, before the passes (analyse compares it with its own reading)
    claim = outfolder.claim_folder(out, inputs=inputs_used, protect=[manifest.root], force_into=force_into,
                                   command="build")
    if claim.forced:  # --force-into: what the build writes must not be there already (found before the work)
        for name in [*(f"{model.name}{s}" for s in (*SUFFIX.values(), ".muscles.yaml")), *_BUILT_DIRS]:
            if (out / name).exists() or (out / name).is_symlink():
                raise MbuildError(f"--force-into: {name} is in the folder and was not written by mbuild; the build "
                                  "would replace it: move it away first", file=out / name)
    _check_writable(out)
    if keep_failed is not None:
        keep_failed = Path(keep_failed)
        if _real(keep_failed) != _real(out):
            outfolder.claim_folder(keep_failed, "--keep-failed", inputs=inputs_used, protect=[manifest.root],
                                   command="build")
        _check_writable(keep_failed)
    inputs = _stamp(recipe_path, doc, manifest.path, {"fix_root": fix_root, "poses": n_poses, "data": str(manifest.root)})
    with atomic.locked(out, log=log):
        atomic.clean_litter(out, log=log)
        # again, with the lock held: the folder may have changed while this build waited
        claim = outfolder.claim_folder(out, inputs=inputs_used, protect=[manifest.root], force_into=force_into,
                                       command="build")
        if not force and up_to_date(out, inputs):
            try:
                lines = report.summary_lines(json.loads((out / "report" / "validation.json").read_text()))
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                lines = None  # a damaged report: build again
            if lines is not None:
                log(f"{out}: up to date")
                for line in lines:
                    log("  " + line)
                return 0, out
        return _build_into(model, doc, claim, (inputs, doc_digest), n_poses, log, keep_failed)


def _real(p: Path) -> Path:
    return Path(os.path.realpath(p))


def _build_into(model: Model, doc: dict, claim: outfolder.Claim, inputs: tuple[str, str], n_poses: int, log,
                keep_failed) -> tuple[int, Path]:
    with Background() as bg:  # started now, its worker imports the engines while inertia and export run
        return _build_staged(model, doc, claim, inputs, n_poses, log, keep_failed, bg)


def _carry(claim: outfolder.Claim, staging: Path, stamp: dict, model_name: str) -> None:
    """Carry over into `staging` what the old folder held that the old build did not write (others'
    files, marked stale if the model changed); rewrite the stamp with them."""
    changed = outfolder.model_changed(claim.stamp, stamp["files"])
    kept = outfolder.carry_over(claim, staging, changed, _legacy_built(claim, model_name))
    stamp.update(kept)
    write_text(staging / STAMP, json.dumps(stamp, indent=1) + "\n")
    outfolder.write_stale_note(staging, kept["stale"], "mbuild analyse all")


def _build_staged(model: Model, doc: dict, claim: outfolder.Claim, inputs: tuple[str, str], n_poses: int, log,
                  keep_failed, bg: Background) -> tuple[int, Path]:
    out = claim.path
    inputs, doc_digest = inputs
    finished = pipeline.finish(model, doc, log=log, progress=_progress(log, "inertia"))
    summary = finished.inertia
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=out.parent))
    except OSError as e:
        raise MbuildError(f"cannot write the outputs: {e.strerror}", file=out.parent) from e
    try:
        os.chmod(staging, 0o755)  # mkdtemp makes it private; it becomes the output folder
        write_text(staging / "stages" / "skeleton.json", _dump(skeleton_artefact(model)))
        write_text(staging / "stages" / "inertia.json", _dump(inertia_artefact(model, summary)))
        log("export: URDF, MJCF, OpenSim")
        staged = export_all(model, staging, finished.wrap_plan)
        pngs = {}

        def draw(partial: dict) -> None:  # while the worker checks the muscle paths
            log("report: figures")
            pngs.update(report.figures(partial))

        results = validate(model, staged, n_poses=n_poses, log=log,
                           compare_paper=doc.get("validate", {}).get("paper", False), background=bg, meanwhile=draw)
        bg.finish()  # the worker exits while the report is written
        results["inertia"] = summary
        report.write(results, staging / "report", pngs)
        ok = all(report.passed(results).values())
        # the stamp lists every file the build wrote; "up to date" needs them all, unchanged
        stamp = {"schema": STAMP_SCHEMA, "command": "build", "inputs": inputs, "passed": ok, "recipe": doc_digest,
                 "files": atomic.manifest(staging)}
        write_text(staging / STAMP, json.dumps(stamp, indent=1) + "\n")
        if not ok and keep_failed is None:
            log(f"validation failed: the new outputs are discarded (they would have gone to {out}/); "
                f"{'the previous outputs there are unchanged' if out.exists() else 'nothing was written'}. "
                "Use --keep-failed DIR to keep a failed build.")
            for line in report.summary_lines(results):
                log("  " + line)
            return 1, out
        dest = out if ok or keep_failed.resolve() == out.resolve() else keep_failed
        if dest != out:
            _place_elsewhere(staging, dest, stamp, model.name)
        else:
            _test_hook("before-carry-over")
            _carry(claim, staging, stamp, model.name)
            try:
                atomic.swap_in(staging, out)
            except OSError as e:
                raise MbuildError(f"cannot replace the output folder: {e.strerror}", file=e.filename or out) from e
    except OSError as e:  # the staging folder's name means nothing to the user: name the output folder
        raise MbuildError(f"cannot write the outputs ({e.strerror}); {outfolder.advice(e)}; the previous "
                          "outputs are unchanged", file=out) from e
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if ok:
        log(f"built {dest}/")
    else:
        log(f"validation failed: the failed build was written to {dest}/ (--keep-failed)")
    for line in report.summary_lines(results):
        log("  " + line)
    return (0 if ok else 1), dest


def _place_elsewhere(staging: Path, dest: Path, stamp: dict, model_name: str) -> None:
    """--keep-failed DIR: put the failed build at DIR, replacing only an earlier build or an empty
    folder (what other commands wrote there is carried over)."""
    claim = outfolder.claim_folder(dest, "--keep-failed", command="build")
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.staging-{os.getpid()}-", dir=dest.parent))
        try:
            shutil.copytree(staging, tmp, dirs_exist_ok=True)
            os.chmod(tmp, 0o755)
            _carry(claim, tmp, dict(stamp), model_name)
            if dest.exists() and not any(dest.iterdir()):
                dest.rmdir()
            atomic.swap_in(tmp, dest)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    except OSError as e:
        raise MbuildError(f"--keep-failed: cannot write the failed build: {e.strerror}", file=e.filename or dest) from e


def _test_hook(point: str) -> None:
    """Test hook only: MBUILD_TEST_INTERNAL_ERROR=POINT raises an unforeseen error at POINT."""
    if os.environ.get("MBUILD_TEST_INTERNAL_ERROR") == point:
        raise RuntimeError(f"test hook: unforeseen failure at {point}")


def _progress(log, stage: str):
    def report_progress(i: int, n: int, name: str) -> None:
        if i == n or i % 20 == 0:
            log(f"{stage}: {i}/{n} bones")

    return report_progress
