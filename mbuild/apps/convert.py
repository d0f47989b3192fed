"""One conversion: read the .osim through OpenSim, write the chosen outputs into a staging folder
beside DIR, validate, and swap the folder in whole (nothing half-written on failure)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from mbuild.core import files as atomic
from mbuild.core import outfolder
from mbuild.core.stamp import STAMP, STAMP_SCHEMA
from mbuild.core.errors import MbuildError
from mbuild.backends import mjcf, osim, urdf
from mbuild.backends.geometry import write_meshes
from mbuild.report import conversion as val
from mbuild.inputs import osim as reader
from mbuild.stages import pipeline
from mbuild.inputs import conversion as recipe_file
from mbuild.inputs.choices import DEFAULT, Choices

TARGETS = ("mjcf", "urdf", "osim", "recipe")
WRITERS = {"urdf": urdf, "osim": osim}


def _targets(to) -> tuple[str, ...]:
    if isinstance(to, str):
        to = [t.strip() for t in to.split(",") if t.strip()]
    to = tuple(to)
    bad = [t for t in to if t not in TARGETS]
    if bad or not to:
        raise MbuildError(f"unknown output {', '.join(bad) or '(none)'}; supported: {', '.join(TARGETS)}",
                          key="--to")
    return to


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


def found(model, notes: reader.Notes) -> dict:
    """What the conversion made of the model, for the recipe's `found` (a report, never read)."""
    return _plain({
        "massless_bodies": notes.massless,
        "unphysical_inertia": notes.unphysical_inertia,
        "couplings": [{"dof": c.dof, "driver": c.driver, "polycoef": c.coefs, "source": c.source,
                       "fit_rms": c.fit_rms, "fit_max": c.fit_max} for c in model.couplings.values()],
        "dependent_coordinates": notes.dependent,
        "limits": notes.limits,
        **({"ranges": notes.ranges} if notes.ranges else {}),
        **({"violated_by_default_state": notes.default_violations} if notes.default_violations else {}),
        "moving_path_points": notes.moving_points,
        "conditional_path_points": notes.conditional_points,
        "skipped_forces": notes.skipped_forces,
        "missing_meshes": notes.missing_meshes,
        # display geometry not drawn (only when some is: the key is new)
        **({"skipped_geometry": notes.skipped_geometry} if notes.skipped_geometry else {}),
    })


def recipe_text(model, notes: reader.Notes, source: dict, choices: Choices) -> str:
    return recipe_file.dump(model.name, source, model.gravity, choices, found(model, notes))


def _read(osim_path: Path, warn, choices: Choices, name: str | None, gravity):
    """The model with the recipe's choices and its overrides of the model's name and gravity."""
    model, notes = pipeline.read_osim(osim_path, warn=warn, choices=choices)
    if name is not None:
        model.name = name
    if gravity is not None:
        model.gravity = np.asarray(gravity, float)
    return model, notes


def _validate(osim_path, mjcf_path, report_dir, elapsed, notes: reader.Notes, progress):
    """OpenSim against the MJCF (mbuild.validate.conversion): report/ and its summary."""
    why = {}
    for p in notes.moving_points:
        why.setdefault(p["muscle"], f"MovingPathPoint on a carrier body (fit error {p['fit_max_m']:.2g} m)")
    result = val.validate(osim_path, mjcf_path, report_dir, conversion_time=elapsed, notes=why,
                          progress=lambda i, n, coord: progress(f"validate: coordinate {i}/{n} {coord}"),
                          progress_combined=lambda i, n: progress(f"validate: combined pose {i}/{n}"))
    return {"counts": result["counts"], "max_dp_m": result["frames"]["max_dp_m"],
            "max_dR_rad": result["frames"]["max_dR_rad"], "missing_bodies": result["frames"]["missing_bodies"],
            "missing_tendons": result["missing_tendons"], "unmapped_mujoco_joints": result["unmapped_mujoco_joints"],
            "outside_bar": [f"{p['muscle']} x {p['coordinate']}: {p['reason']}" for p in result["pairs"]
                            if not p["within_bar"]]}


def convert(osim_path, out_dir, to=TARGETS, progress=None, validate: bool = True, warn=None,
            choices: Choices = DEFAULT, name: str | None = None, gravity=None, source_root: str | None = None,
            data: str | None = None, force_into: bool = False, recipe_path=None) -> dict:
    """Converts `osim_path` into `out_dir` (replaced as a whole) with `choices` (and, from a recipe,
    its model name and gravity); returns the summary with timings. The recipe written names the
    source under the data root (`data`) or relative to `out_dir` (see recipe.py); `source_root`
    ("data" or "recipe") keeps the way a rebuilt recipe named it."""
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    log = progress or (lambda s: None)
    warnings: list[str] = []

    def warn_(msg):
        warnings.append(msg)
        (warn or log)(msg)

    osim_path = outfolder.regular_input(Path(osim_path), ".osim model").resolve()
    out_given = Path(out_dir)
    # the model, its folder's meshes (Geometry/) and a rebuilt recipe are this command's inputs
    if recipe_path is not None and _own_recipe(Path(recipe_path), out_given):
        recipe_path = None  # the folder's own recipe.yaml: rewritten by design ("edit a choice and rebuild")
    inputs = [osim_path, osim_path.parent / "Geometry", recipe_path, data]
    outfolder.claim_folder(out_given, inputs=inputs, protect=[data], force_into=force_into, command="convert")
    out = out_given.resolve()
    to = _targets(to)
    outfolder.probe_writable(out.parent)
    timings = {}
    t = time.perf_counter()
    log(f"read: {osim_path.name} through OpenSim")
    model, notes = _read(osim_path, warn_, choices, name, gravity)
    log(f"read: {len(model.bodies)} bodies, {len(model.dof_names())} DoFs, {len(model.muscles)} muscles "
        f"and path actuators ({sum(not m.hill for m in model.muscles.values())} path actuators), "
        f"{len(model.contact_pairs)} contact pairs, {len(model.motors)} motors")
    source = recipe_file.source_entry(osim_path, out, data, source_root)
    timings["read"] = time.perf_counter() - t
    stem = osim_path.stem
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic.locked(out):
        atomic.clean_litter(out)
        claim = outfolder.claim_folder(out, inputs=inputs, protect=[data], force_into=force_into,
                                       command="convert")
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=out.parent))
        try:
            os.chmod(staging, 0o755)
            files = {}
            if {"mjcf", "urdf", "osim"} & set(to):
                t = time.perf_counter()
                log("meshes")
                mesh_report = write_meshes(model, notes.meshes, staging / "meshes", warn_)
                timings["meshes"] = time.perf_counter() - t
            else:
                mesh_report = {}
            for fmt, suffix in (("mjcf", ".xml"), ("urdf", ".urdf"), ("osim", ".osim")):
                if fmt in to:
                    t = time.perf_counter()
                    log(fmt)
                    files[fmt] = staging / f"{stem}{suffix}"
                    if fmt == "mjcf":
                        log("mjcf: MuJoCo wrap plan of the wrapped muscles")
                        plan = pipeline.finish_conversion(model, say=lambda s: log(f"mjcf: {s}"))
                        for mname, rep in plan.report.items():
                            if mname != "summary" and rep["mujoco_step_m"] > 0:
                                warn_(f"warning: mjcf: muscle {mname}: MuJoCo's wrapped path steps by "
                                      f"{rep['mujoco_step_m'] * 1e3:.1f} mm between neighbouring poses "
                                      "where OpenSim's does not, with every wrap candidate tried "
                                      "(report/conversion.json: wrapping)")
                        log("mjcf: writing")
                        mjcf.export(model, files[fmt], wrap_plan=plan)
                    else:
                        WRITERS[fmt].export(model, files[fmt])
                    left = [m.name for m in model.muscles.values() if not m.hill]
                    if fmt == "urdf" and left:
                        warn_(f"warning: urdf: {len(left)} path actuators ({', '.join(left[:3])}"
                              f"{', ...' if len(left) > 3 else ''}) are not in the URDF: URDF has no "
                              "actuators, and its joint efforts bound the Hill muscles' moments only")
                    timings[fmt] = time.perf_counter() - t
            if "recipe" in to:
                files["recipe"] = staging / "recipe.yaml"
                atomic.write_text(files["recipe"], recipe_text(model, notes, source, choices))
            validation = None
            if validate and "mjcf" in to:
                t = time.perf_counter()
                log("validate")
                validation = _validate(osim_path, files["mjcf"], staging / "report",
                                       time.perf_counter() - t0, notes, log)
                timings["validate"] = time.perf_counter() - t
            timings["total"] = time.perf_counter() - t0
            timings["total_cpu"] = time.process_time() - cpu0  # this process alone (the cores are shared)
            summary = _plain({
                "model": model.name, "source": str(osim_path), "out": str(out),
                "files": {k: str(out / v.relative_to(staging)) for k, v in files.items()},
                "bodies": sum(b.group == "osim" for b in model.bodies.values()),
                "path_point_carriers": sum(b.group in ("moving_point", "conditional_point")
                                           for b in model.bodies.values()),
                "dofs": len(model.dof_names()),
                "coordinates_free": [n for n in model.dof_names() if n not in model.couplings],
                "couplings": len(model.couplings),
                "coupling_fit_max": max((c.fit_max for c in model.couplings.values()), default=0.0),
                "muscles": len(model.muscles), "wrap_objects": len(model.wrap_objects),
                "path_actuators": sum(not m.hill for m in model.muscles.values()),
                "meshes": mesh_report, "massless_bodies": notes.massless,
                "moving_path_points": len(notes.moving_points),
                "conditional_path_points": len(notes.conditional_points),
                "warnings": warnings, "timings_s": timings,
                # per wrapped muscle the MuJoCo wrap plan's choices, fit and pairs (stages.wrapfit)
                "wrapping": plan.report if "mjcf" in to else {},
                "validation": validation,
            })
            atomic.write_text(staging / "report" / "conversion.json", json.dumps(summary, indent=1))
            # the stamp: what this conversion wrote (simulate and a rebuild check it), then what
            # other commands and the user had put into the folder, carried over
            stamp = {"schema": STAMP_SCHEMA, "command": "convert", "inputs": atomic.sha256(osim_path),
                     "passed": True, "validated": validation is not None, "files": atomic.manifest(staging)}
            stamp.update(outfolder.carry_over(claim, staging, outfolder.model_changed(claim.stamp, stamp["files"])))
            atomic.write_text(staging / STAMP, json.dumps(stamp, indent=1) + "\n")
            outfolder.write_stale_note(staging, stamp["stale"], "the command that wrote them")
            atomic.swap_in(staging, out)
        except OSError as e:
            shutil.rmtree(staging, ignore_errors=True)
            raise MbuildError(f"cannot write the outputs ({e.strerror}); {outfolder.advice(e)}; the previous "
                              "outputs are unchanged", file=out) from e
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    return summary


def import_recipe(osim_path, out_path, warn=print) -> dict:
    """`mbuild import osim`: the conversion recipe alone (its source relative to the recipe's folder
    unless under the data root)."""
    osim_path = outfolder.regular_input(Path(osim_path), ".osim model").resolve()
    out_path = outfolder.claim_file(Path(out_path), "--out", ours=_is_recipe,
                                    inputs=[osim_path, osim_path.parent / "Geometry"])
    model, notes = pipeline.read_osim(osim_path, warn=warn)
    text = recipe_text(model, notes, recipe_file.source_entry(osim_path, out_path.parent), DEFAULT)
    atomic.write_text(out_path, text)
    return yaml.safe_load(text)


def _own_recipe(recipe: Path, out: Path) -> bool:
    """Whether `recipe` is the recipe.yaml a conversion wrote into `out` (which holds that conversion)."""
    doc = outfolder.stamp_doc(out)
    return (recipe.name == "recipe.yaml" and os.path.realpath(recipe.parent) == os.path.realpath(out)
            and doc is not None and doc.get("command") == "convert" and "recipe.yaml" in (doc.get("files") or {}))


def _is_recipe(path: Path) -> bool:
    """A conversion recipe mbuild wrote (its header), which `import osim` may replace."""
    return outfolder.head(path).startswith(recipe_file.HEADER[:60])


def build(recipe_path, out_dir=None, data: str | None = None, validate: bool = True, progress=None,
          warn=None, force_into: bool = False) -> dict:
    """`mbuild build` of a conversion recipe: its source model converted again with its choices, the
    same outputs as `mbuild convert` (default folder: build/convert/<name> beside the repository)."""
    rec = recipe_file.load(Path(recipe_path), data)
    out = Path(out_dir) if out_dir else Path("build") / "convert" / rec.name
    return convert(rec.osim, out, progress=progress, validate=validate, warn=warn, choices=rec.choices,
                   name=rec.name, gravity=rec.gravity, source_root=rec.source_root, data=data,
                   force_into=force_into, recipe_path=Path(recipe_path))
