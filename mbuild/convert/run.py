"""One conversion: read the .osim through OpenSim, write the chosen outputs into a staging folder
beside DIR, validate, and swap the folder in whole (nothing half-written on failure)."""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from .. import atomic
from ..errors import MbuildError
from . import reader

TARGETS = ("mjcf", "urdf", "osim", "recipe")
RECIPE_SCHEMA = "mbuild-osim-conversion/1"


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


def recipe(model, notes: reader.Notes, osim_path: Path) -> dict:
    """The conversion's choices and what it made of the model, as data (what `mbuild import osim` writes)."""
    return _plain({
        "schema": RECIPE_SCHEMA,
        "name": model.name,
        "source": {"osim": str(osim_path), "sha256": hashlib.sha256(osim_path.read_bytes()).hexdigest()},
        "gravity": model.gravity,
        "choices": {
            # engines refuse massless moving bodies; OpenSim allows them
            "min_mass": reader.MIN_MASS, "min_inertia": reader.MIN_INERTIA,
            # MJCF armature raises each DoF's own inertia to this (massless kinematic chains)
            "min_dof_inertia": reader.MIN_DOF_INERTIA,
            # MuJoCo's joint equality is a polynomial of degree 4 at most
            "coupling_degree": reader.POLY_DEGREE,
            "moving_path_points": "a site on a massless carrier body (named <muscle>_<point>) whose three "
                                  "slides follow the point's coordinate by fitted polynomials (joint "
                                  "equalities): the point moves as in OpenSim, to the fit's error",
            "conditional_path_points": "a point active over its coordinate's whole range is a fixed site "
                                       "(exact); any other is a site on a massless carrier body whose "
                                       "slides follow the coordinate by polynomials fitted to OpenSim's "
                                       "moment arms (a wrapped muscle's stays fixed)",
            "limits": "MJCF joint limits from CoordinateLimitForce limits, else the range of clamped "
                      "coordinates; unclamped coordinates are not limited (OpenSim does not enforce the "
                      "range); limit solref MuJoCo's default (0.02 s, 1) as the model has no limit stiffness",
            "locked": "held by a MuJoCo joint equality at the coordinate's default value",
        },
        "massless_bodies": notes.massless,
        "unphysical_inertia": notes.unphysical_inertia,
        "couplings": [{"dof": c.dof, "driver": c.driver, "polycoef": c.coefs, "source": c.source,
                       "fit_rms": c.fit_rms, "fit_max": c.fit_max} for c in model.couplings.values()],
        "dependent_coordinates": notes.dependent,
        "limits": notes.limits,
        "moving_path_points": notes.moving_points,
        "conditional_path_points": notes.conditional_points,
        "skipped_forces": notes.skipped_forces,
        "missing_meshes": notes.missing_meshes,
    })


def _validate(osim_path, mjcf_path, report_dir, elapsed, notes: reader.Notes, progress):
    """OpenSim against the MJCF (mbuild.convert.validate): report/ and its summary."""
    from . import validate as val

    why = {}
    for p in notes.moving_points:
        why.setdefault(p["muscle"], f"MovingPathPoint on a carrier body (fit error {p['fit_max_m']:.2g} m)")
    result = val.validate(osim_path, mjcf_path, report_dir, conversion_time=elapsed, notes=why,
                          progress=lambda i, n, coord: progress(f"validate: coordinate {i}/{n} {coord}"))
    return {"counts": result["counts"], "max_dp_m": result["frames"]["max_dp_m"],
            "max_dR_rad": result["frames"]["max_dR_rad"], "missing_bodies": result["frames"]["missing_bodies"],
            "missing_tendons": result["missing_tendons"], "unmapped_mujoco_joints": result["unmapped_mujoco_joints"],
            "outside_bar": [f"{p['muscle']} x {p['coordinate']}: {p['reason']}" for p in result["pairs"]
                            if not p["within_bar"]]}


def convert(osim_path, out_dir, to=TARGETS, progress=None, validate: bool = True, warn=None) -> dict:
    """Converts `osim_path` into `out_dir` (replaced as a whole); returns the summary with timings."""
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    log = progress or (lambda s: None)
    warnings: list[str] = []

    def warn_(msg):
        warnings.append(msg)
        (warn or log)(msg)

    osim_path = Path(osim_path).resolve()
    out = Path(out_dir).resolve()
    to = _targets(to)
    timings = {}
    t = time.perf_counter()
    model, notes = reader.read(osim_path, warn=warn_)
    timings["read"] = time.perf_counter() - t
    stem = osim_path.stem
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic.locked(out):
        atomic.clean_litter(out)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=out.parent))
        try:
            os.chmod(staging, 0o755)
            files = {}
            if {"mjcf", "urdf", "osim"} & set(to):
                from .geometry import write_meshes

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
                    importlib.import_module(f"..io.{fmt}", __package__).export(model, files[fmt])
                    timings[fmt] = time.perf_counter() - t
            rec = recipe(model, notes, osim_path)
            if "recipe" in to:
                files["recipe"] = staging / "recipe.yaml"
                atomic.write_text(files["recipe"], yaml.safe_dump(rec, sort_keys=False))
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
                "meshes": mesh_report, "massless_bodies": notes.massless,
                "moving_path_points": len(notes.moving_points),
                "conditional_path_points": len(notes.conditional_points),
                "warnings": warnings, "timings_s": timings,
                "validation": validation,
            })
            atomic.write_text(staging / "report" / "conversion.json", json.dumps(summary, indent=1))
            atomic.swap_in(staging, out)
        except BaseException:
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
            raise
    return summary


def import_recipe(osim_path, out_path, warn=print) -> dict:
    """`mbuild import osim`: the conversion recipe alone."""
    osim_path = Path(osim_path).resolve()
    model, notes = reader.read(osim_path, warn=warn)
    rec = recipe(model, notes, osim_path)
    atomic.write_text(Path(out_path), yaml.safe_dump(rec, sort_keys=False))
    return rec
