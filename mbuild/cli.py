"""The `mbuild` command line."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click
import numpy as np

from mbuild.core.version import __version__
from mbuild.core.errors import MbuildError

HELP = """Compile the whole-body mouse musculoskeletal model into URDF (pybullet), MJCF (MuJoCo)
and OpenSim (.osim), and check each against the paper and the simulators.

\b
Start here:
  mbuild build recipes/mouse.yaml        build/mouse/: mouse.urdf, mouse.xml, mouse.osim,
                                         meshes/, report/validation.md
  mbuild build recipes/mouse-paper.yaml  the paper's released variant (bounding-box inertias)
  mbuild build recipes/mouse-pybullet.yaml  a whole-body URDF that stock pybullet simulates
  mbuild simulate build/mouse --engine mujoco --seconds 2
                                         drop the built mouse onto a floor (mujoco|pybullet|opensim)

The input data (bone meshes, skeleton) is read from the data root: --data DIR, else
$MBUILD_DATA, else `data = "DIR"` in ~/.config/mbuild/config.toml, else ../shared/data beside
the checkout; every file is checked against the sources manifest (sources/manifest.yaml). Bad input stops with a message naming the file and key (exit code 2).
A failed validation check is exit code 1 (the previous outputs stay); an internal error is exit
code 3, its traceback in $XDG_CACHE_HOME/mbuild/last-error.log (default ~/.cache/mbuild/).
"""


@click.group(help=HELP, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="mbuild")
def cli():
    pass


class Number(click.ParamType):
    """A finite number in [lo, hi] (open at lo if lo_open): click's FloatRange lets nan and inf through."""

    name = "number"

    def __init__(self, lo=None, hi=None, lo_open=False, integer=False):
        self.lo, self.hi, self.lo_open, self.integer = lo, hi, lo_open, integer

    def convert(self, value, param, ctx):
        import math

        if isinstance(value, (int, float)) and not isinstance(value, bool):
            v = value
        else:
            try:
                v = int(str(value), 10) if self.integer else float(str(value))
            except ValueError:
                self.fail(f"{str(value)[:60]!r} is not a {'whole number' if self.integer else 'number'}", param, ctx)
        if not math.isfinite(v):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        lo = "" if self.lo is None else (f"> {self.lo:g}" if self.lo_open else f">= {self.lo:g}")
        hi = "" if self.hi is None else f"<= {self.hi:g}"
        if (self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo))) or \
                (self.hi is not None and v > self.hi):
            self.fail(f"{value!r} is out of range: expected a number {' and '.join(x for x in (lo, hi) if x)}",
                      param, ctx)
        return v


force_into_option = click.option(
    "--force-into", is_flag=True,
    help="Write into a folder that is not empty and was not written by mbuild: its files are kept (a "
         "name clash with an output is refused, nothing of yours is replaced).")

data_option = click.option("--data", type=click.Path(file_okay=False), default=None,
                           help="Data root (default: $MBUILD_DATA, else `data` in ~/.config/mbuild/config.toml, else "
                           "../shared/data beside the checkout).")


def _log(msg: str) -> None:
    click.echo(msg)


@cli.command()
@click.argument("recipe", type=click.Path())
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Output folder (default build/<name>).")
@data_option
@click.option("--fixed-root", is_flag=True, help="Weld the root (Pelvis) to the world instead of letting it float.")
@click.option("--poses", type=click.IntRange(min=1), default=50, show_default=True,
              help="Random poses for the cross-simulator check (at least 1).")
@click.option("--force", is_flag=True, help="Rebuild even if nothing changed.")
@click.option("--keep-failed", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="If validation fails, write the failed build to DIR (DIR may be the output folder "
                   "itself). By default a failed build is discarded and the previous outputs stay.")
@click.option("--no-validate", is_flag=True,
              help="A conversion recipe only: skip the comparison with OpenSim (report/).")
@force_into_option
def build(recipe, out, data, fixed_root, poses, force, keep_failed, no_validate, force_into):
    """Run every stage on RECIPE and write the URDF, MJCF, .osim, meshes and validation report.

    The output folder is replaced as a whole, only by a build that passed validation; files in it
    that the build does not write (e.g. analysis/) are kept. A second build into the same folder
    waits for the first.

    A conversion recipe (the recipe.yaml of `mbuild convert`, schema mbuild-osim-conversion/1)
    converts its OpenSim model again with the recipe's choices: the same files as `mbuild convert`,
    validated against OpenSim unless --no-validate (default folder build/convert/<name>)."""
    from mbuild.inputs.conversion import is_conversion

    if is_conversion(Path(recipe)):
        from mbuild.apps.convert import build as convert_recipe

        ctx = click.get_current_context()
        given = [f"--{p.replace('_', '-')}" for p in ("fixed_root", "poses", "keep_failed")
                 if ctx.get_parameter_source(p) == click.core.ParameterSource.COMMANDLINE]
        if given:
            raise MbuildError(f"{', '.join(given)}: not an option of a conversion recipe's build (the "
                              "mouse's); the converted model keeps its own root, and its validation "
                              "samples each coordinate's range", file=recipe)
        summary = convert_recipe(Path(recipe), Path(out) if out else None, data, validate=not no_validate,
                                 warn=lambda s: click.echo(s, err=True), force_into=force_into)
        _converted(summary, out)
        sys.exit(0)
    if no_validate:
        raise MbuildError("--no-validate is for conversion recipes; a mouse build always validates",
                          file=recipe)
    from mbuild.apps.build import build as run

    code, _ = run(Path(recipe), Path(out) if out else None, data, fixed_root, poses, force, log=_log,
                  keep_failed=Path(keep_failed) if keep_failed else None, force_into=force_into)
    sys.exit(code)


@cli.group("import")
def import_():
    """Turn a source model into a recipe."""


@import_.command("osim")
@click.argument("osim", type=click.Path())
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None,
              help="Recipe file to write (default <stem>.recipe.yaml beside the model).")
def import_osim(osim, out):
    """Write the conversion recipe of an OpenSim model (what `mbuild convert` would make of it)."""
    from mbuild.apps.convert import import_recipe

    out = out or str(Path(osim).with_suffix(".recipe.yaml"))
    rec = import_recipe(Path(osim), Path(out), warn=lambda s: click.echo(s, err=True))
    found = rec["found"]
    click.echo(f"wrote {out}: {len(found['couplings'])} couplings, {len(found['massless_bodies'])} massless bodies")


@cli.command("convert")
@click.argument("osim", type=click.Path())
@click.option("--to", "to", default="mjcf,urdf,osim,recipe", show_default=True,
              help="Comma-separated outputs: mjcf, urdf, osim, recipe.")
@click.option("--out", "out", type=click.Path(file_okay=False), required=True,
              help="Output folder (replaced as a whole): <stem>.xml, .urdf, .osim, recipe.yaml, meshes/, report/.")
@click.option("--no-validate", is_flag=True, help="Skip the comparison with OpenSim (report/).")
@force_into_option
def convert_cmd(osim, to, out, no_validate, force_into):
    """Convert an OpenSim model (.osim, read by OpenSim itself) into MJCF, URDF, .osim and a recipe."""
    from mbuild.apps.convert import convert

    import time

    t0 = time.perf_counter()
    summary = convert(Path(osim), Path(out), to=to, validate=not no_validate,
                      progress=lambda s: click.echo(f"[{time.perf_counter() - t0:6.1f} s] {s}", err=True),
                      warn=lambda s: click.echo(s, err=True), force_into=force_into)
    _converted(summary, out)


def _converted(summary: dict, out=None) -> None:
    out = out or summary["out"]
    t = summary["timings_s"]
    v = summary.get("validation") or {}
    within = ""
    if v.get("counts"):
        c = v["counts"]
        within = f"; moment arms within the bar: {c['pairs_within_bar']}/{c['pairs']} (report/validation.md)"
    click.echo(f"wrote {out}: {summary['bodies']} bodies, {summary['dofs']} MuJoCo joints "
               f"({summary['couplings']} coupled), {summary['muscles']} muscles in {t['total']:.1f} s{within}")


@import_.command("sdf")
@click.argument("sdf", type=click.Path())
@click.option("--out", "out", type=click.Path(dir_okay=False), required=True, help="Recipe file to write.")
@click.option("--name", default="mouse", show_default=True)
@click.option("--pose", type=click.Path(dir_okay=False), default=None, help="Rest pose YAML (joint -> degrees).")
@click.option("--sources", default=None, help="Sources manifest, relative to the recipe (default ../sources/manifest.yaml).")
@data_option
def import_sdf(sdf, out, name, pose, sources, data):
    """Write a recipe from an SDF skeleton (links + revolute/fixed joints, multi-DoF chains merged)."""
    from mbuild.core import outfolder
    from mbuild.core.files import write_text
    from mbuild.inputs import sdf as sdf_mod
    from mbuild.inputs.recipe import dump
    from mbuild.inputs.sources import data_root

    root = data_root(data)
    outfolder.claim_file(out, "--out", ours=lambda p: outfolder.head(p).startswith("# Generated by `mbuild import sdf"),
                         inputs=[sdf, pose], protect=[root])
    skel = sdf_mod.read_sdf(outfolder.regular_input(Path(sdf), "SDF skeleton"), root)
    doc = {
        "schema": "mbuild-recipe/1",
        "name": name,
        "description": f"Imported from {Path(sdf).name} by `mbuild import sdf`.",
        "sources": sources or "../sources/manifest.yaml",
        "root": {"body": skel["root"], "floating": True},
        "inertia": {"method": "convex_hull", "density": 1000.0},
        "limits": {"stiffness": 0.01, "damping": 0.0001, "transition": 5.0},
    }
    if pose:
        ranges = {d["name"]: tuple(d["range"]) for b in skel["bodies"] for d in b.get("joint", {}).get("dofs", [])}
        raw = sdf_mod.read_pose(Path(pose))
        rest, notes = sdf_mod.rest_pose(raw, ranges)
        old = sdf_mod.OLD_FORELIMB_NAMES
        named = {k[0] + old[k[1:]] if k[1:] in old else k for k in raw}
        for k in sorted(named - set(ranges)):
            skel["warnings"].append(f"pose {pose}: joint {k} is not in the skeleton; left out")
        for k, why in notes.items():
            skel["warnings"].append(f"pose {pose}: {k}: {why}")
        doc["poses"] = {"rest": rest}
    used = {b["group"] for b in skel["bodies"]}
    doc["groups"] = [g for g in ("pelvis", "spine", "head", "tail", "hindlimb", "forelimb") if g in used]
    doc["bodies"] = skel["bodies"]
    write_text(Path(out), dump(doc, f"# Generated by `mbuild import sdf {Path(sdf).name}`; now the source of truth.\n"))
    for w in skel["warnings"]:
        click.echo(f"warning: {sdf}: {w}", err=True)
    click.echo(f"wrote {out}: {len(skel['bodies'])} bodies")


@cli.group()
def sources():
    """The sources manifest: check or pin the external data files."""


@sources.command("check")
@click.option("--manifest", default=None, type=click.Path(dir_okay=False), help="Default: the package's own (sources/manifest.yaml in a checkout).")
@data_option
def sources_check(manifest, data):
    """Verify that every file in the manifest exists under the data root and is unchanged."""
    from mbuild.inputs.sources import MANIFEST, Manifest, data_root

    m = Manifest(Path(manifest) if manifest else MANIFEST, data_root(data))
    for key in m.sources:
        m.resolve(key)
    click.echo(f"{len(m.sources)} sources verified under {m.root}")


@sources.command("lock")
@click.argument("recipes", nargs=-1, type=click.Path())
@click.option("--extra", multiple=True, help="Further files under the data root to pin.")
@click.option("--manifest", default=None, type=click.Path(dir_okay=False))
@data_option
def sources_lock(recipes, extra, manifest, data):
    """Pin the meshes of RECIPES and the --extra files into the manifest (sha256, units m)."""
    from mbuild.core import outfolder
    from mbuild.inputs.check import data_path
    from mbuild.inputs.recipe import read
    from mbuild.inputs.sources import CHECKOUT, MANIFEST, MANIFEST_HEADER, data_root, write_manifest

    root = data_root(data)
    if not manifest and not CHECKOUT:
        raise click.UsageError("this mbuild is installed, not a checkout: name the manifest to write with --manifest")
    path = Path(manifest) if manifest else MANIFEST.resolve()  # the checkout's file (sources/ links to it)
    outfolder.claim_file(path, "--manifest", ours=lambda p: outfolder.head(p).startswith(MANIFEST_HEADER[:40]),
                         inputs=list(recipes), protect=[root])
    keys = set(extra)
    for r in recipes:
        doc = read(Path(r))  # the same safe reading and schema as a build: a bad recipe is a clean error
        for i, b in enumerate(doc["bodies"]):
            if "mesh" in b:
                data_path(b["mesh"], root, r, f"bodies[{i}].mesh", "mesh")
                keys.add(b["mesh"])
    units = {k: "m" for k in keys if Path(k).suffix.lower() in (".stl", ".obj", ".ply", ".vtp")}
    units.update({k: "cm" for k in keys if k.endswith(".xyz")})
    write_manifest(path, root, sorted(keys), units)
    click.echo(f"pinned {len(keys)} files in {path}")


@cli.command()
@click.argument("recipe", type=click.Path())
@data_option
def inertia(recipe, data):
    """Compute the bones' masses and inertias and print them (kg, kg m^2)."""
    from mbuild.stages import pipeline
    from mbuild.stages import inertia as stage

    model, doc, _ = pipeline.load(Path(recipe), data)
    s = stage.compute(model, doc["inertia"])
    for b in model.bones():
        I = b.inertial.inertia
        click.echo(f"{b.name:<16} {b.inertial.mass * 1e6:10.3f} mg   Ixx {I[0, 0]:.3e} Iyy {I[1, 1]:.3e} Izz {I[2, 2]:.3e}")
    click.echo(json.dumps(s, indent=1))


@cli.command()
@click.argument("recipe", type=click.Path())
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Folder with the built files (default build/<name>).")
@click.option("--poses", type=click.IntRange(min=1), default=50, show_default=True, help="Random poses (at least 1).")
@data_option
def validate(recipe, out, poses, data):
    """Check the built folder whole, then against the paper and across pybullet, MuJoCo and OpenSim.

    First the folder against its build stamp: every file the build wrote is there unchanged, and
    every meshes/*.stl is its body's source mesh; then every model file loads (URDF, MJCF, .osim,
    the muscle sidecar) and says something physical (masses > 0, inertias positive definite and
    obeying the triangle inequality, the recipe's muscles with positive parameters). A file that
    differs or makes no physical sense is a FAIL line (exit code 1, the simulator comparison is
    skipped); no stamp, or a model file that cannot be loaded, is an error (exit code 2)."""
    from mbuild.stages import pipeline
    from mbuild.apps.build import output_files
    from mbuild.apps.build import validate as run
    from mbuild.stages import inertia as stage
    from mbuild.validate import folder as folder_check
    from mbuild.report import validation as report

    stamp = folder_check.read_stamp(Path(out), recipe) if out else None  # before anything else
    model, doc, manifest = pipeline.load(Path(recipe), data)
    folder = Path(out) if out else Path("build") / model.name
    if stamp is None:
        stamp = folder_check.read_stamp(folder, recipe)
    if stamp.get("passed") is not True:
        click.echo(f"note: {folder}: the build stamp says this build failed validation (--keep-failed)")
    files = output_files(model.name, folder)
    failures = folder_check.check(model, manifest, folder, files, recipe, stamp, log=lambda line: click.echo("  " + line))
    if failures:
        click.echo(f"validation failed: {len(failures)} problem(s) in {folder}/ (listed above); the cross-simulator "
                   f"check is skipped. Rebuild with `mbuild build {recipe} --out {folder} --force`.")
        sys.exit(1)
    click.echo(f"  {'PASS':<17}{folder}/ is the build's: {len(stamp['files'])} files as stamped, meshes, "
               "masses, inertias and muscles")
    summary = stage.compute(model, doc["inertia"])
    results = run(model, files, n_poses=poses, log=_log, compare_paper=doc.get("validate", {}).get("paper", False))
    results["inertia"] = summary
    for line in report.summary_lines(results):
        click.echo("  " + line)
    sys.exit(0 if all(report.passed(results).values()) else 1)


def _hindlimb_report(recipe, data):
    from mbuild.stages import pipeline

    model, _, _ = pipeline.load(Path(recipe), data, log=_log)
    if model.reports.hindlimb is None:
        raise MbuildError("the recipe has no hindlimb section", file=recipe, key="hindlimb")
    return model, model.reports.hindlimb


@cli.command("register")
@click.argument("recipe", type=click.Path())
@data_option
def register_cmd(recipe, data):
    """Register the reference hindlimb's bones onto this model's; print the residuals."""
    _, rep = _hindlimb_report(recipe, data)
    for bone, r in rep["registration"].items():
        for st in r.get("steps") or [{"step": r["method"], "rms_landmark_residual_m": r["rms_landmark_residual_m"],
                                      "surface_distance": r["surface_distance"]}]:
            sd = st["surface_distance"]
            click.echo(f"{bone:<7} {st['step']:<10} {len(r['landmarks'])} landmarks, RMS {st['rms_landmark_residual_m'] * 1e3:.2f} mm; "
                       f"surface distance median {sd['median_m'] * 1e3:.3f} mm, p95 {sd['p95_m'] * 1e3:.3f} mm")
    att = list((rep.get("attachments") or {}).values())
    if att:
        d = np.array([[a["origin_m"], a["insertion_m"]] for a in att]).ravel()
        click.echo(f"origins/insertions as registered (before projection): median {np.median(d) * 1e3:.3f} mm, "
                   f"p95 {np.percentile(d, 95) * 1e3:.3f} mm")
    for j, r in (rep.get("pose_map") or {}).items():
        click.echo(f"pose map {j:<12} {r['charles']:<18} off by median {r['median_deg']:.2f} deg, max {r['max_deg']:.2f} deg")
    for v in rep["via_points"]:
        if "rms_before_m" in v:
            click.echo(f"{v['muscle']:<14} via points {v['via_points']}: moment-arm residual "
                       f"{v['rms_before_m'] * 1e3:.3f} -> {v['rms_after_m'] * 1e3:.3f} mm (target RMS {v['target_rms_m'] * 1e3:.3f})")


@cli.command("scale")
@click.argument("recipe", type=click.Path())
@data_option
def scale_cmd(recipe, data):
    """Scale the hindlimb muscles' l_opt and l_slack (Modenese); print them beside Table 2."""
    from mbuild.validate.hindlimb import table2_comparison

    model, rep = _hindlimb_report(recipe, data)
    t2 = table2_comparison(model)
    for r in t2["rows"]:
        mo, pa = r["model"], r["paper"]
        click.echo(f"{r['muscle']:<12} l_opt {mo['l_opt']:6.2f} mm (Table 2 {pa['l_opt']:6.2f})  "
                   f"l_slack {mo['l_slack']:6.2f} mm (Table 2 {pa['l_slack']:6.2f})")
    click.echo("median |relative error|: " + ", ".join(f"{k} {v:.1%}" for k, v in t2["median_abs_rel_error"].items()))


@cli.group()
def analyse():
    """Analyses of a built model (CSV and PNG under build/<name>/analysis/)."""


@analyse.command("moment-arms")
@click.argument("recipe", type=click.Path())
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Default build/<name>/analysis/moment_arms.")
@click.option("--poses", type=click.IntRange(min=2), default=25, show_default=True,
              help="Poses across each DoF's range (at least 2).")
@data_option
def moment_arms(recipe, out, poses, data):
    """Moment arm and isometric moment (a = 1) of every muscle over each DoF it spans."""
    from mbuild.stages import pipeline
    from mbuild.analysis import moment_arms as ma

    model, _, _ = pipeline.load(Path(recipe), data)
    if not model.muscles:
        raise MbuildError("the recipe has no muscles", file=recipe, key="muscles")
    folder = Path(out) if out else Path("build") / model.name / "analysis" / "moment_arms"
    with _writing_part(folder, recipe, "analyse moment-arms"):
        rows = ma.compute(model, poses)
        files = ma.write(rows, folder, progress=lambda i, n, name: click.echo(f"plots: {i}/{n} {name}") if i % 6 == 0 or i == n else None)
    click.echo(f"wrote {len(files) - 1} plots and {files[0]} ({len(rows)} rows)")


@analyse.command("fibre-lengths")
@click.argument("recipe", type=click.Path())
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Default build/<name>/analysis/fibre_lengths.")
@data_option
def fibre_lengths(recipe, out, data):
    """Range of each muscle's normalised fibre length over the DoFs it spans (paper Fig. 8)."""
    from mbuild.stages import pipeline
    from mbuild.analysis import fibre_lengths as fl

    model, _, _ = pipeline.load(Path(recipe), data)
    if not model.muscles:
        raise MbuildError("the recipe has no muscles", file=recipe, key="muscles")
    folder = Path(out) if out else Path("build") / model.name / "analysis" / "fibre_lengths"
    with _writing_part(folder, recipe, "analyse fibre-lengths"):
        rows = fl.compute(model)
        fl.write(rows, folder)
    counts = {}
    for r in rows:
        counts[r["region"]] = counts.get(r["region"], 0) + 1
    click.echo(f"wrote {folder}/fibre_lengths.csv and .png: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))


@analyse.command("sensitivity")
@click.argument("recipe", type=click.Path())
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Default build/<name>/analysis/sensitivity.")
@click.option("--muscle", "muscles", multiple=True, help="Only these muscles (repeatable); default all right-side ones.")
@click.option("--samples", type=click.IntRange(min=1), default=None,
              help="Sobol base samples N (N (k + 2) evaluations), fixed; default: from 1024 up until every "
                   "first-order index's 95 % interval is narrower than --ci-width.")
@click.option("--ci-width", type=Number(0.0, 1.0, lo_open=True), default=0.05, show_default=True,
              help="Target width of every first-order index's 95 % interval (ignored with --samples).")
@data_option
def sensitivity(recipe, out, muscles, samples, ci_width, data):
    """Sobol indices of moment arms (attachment points) and moments (parameters), as paper Fig. 9."""
    from mbuild.stages import pipeline
    from mbuild.analysis import sensitivity as sa

    model, _, _ = pipeline.load(Path(recipe), data)
    chosen = list(muscles) or [n for n in model.muscles if n.startswith("R_")]
    unknown = sorted(set(chosen) - set(model.muscles))
    if unknown:
        raise MbuildError(f"unknown muscle {unknown[0]!r}", key="--muscle")
    folder = Path(out) if out else Path("build") / model.name / "analysis" / "sensitivity"
    kw = {"n_base": samples, "ci_width": None} if samples else {"ci_width": ci_width}
    with _writing_part(folder, recipe, "analyse sensitivity"):
        rows = sa.analyse(model, muscles=chosen, **kw,
                          progress=lambda i, n, what: click.echo(f"sensitivity: {i}/{n} {what}") if i % 25 == 0 or i == n else None)
        sa.write(rows, folder)
    widest = max(r["max_ci_width"] for r in rows)
    n = sorted({r[k] for r in rows for k in ("n_geometry", "n_parameters")})
    click.echo(f"wrote {folder}/sensitivity.csv and .png ({len(rows)} muscle-DoF pairs, N {n[0]}-{n[-1]}, "
               f"widest 95 % interval {widest:.3f})")


class _writing_part:
    """An analysis writing into FOLDER: refused unless FOLDER lies in an mbuild folder or is absent or
    empty (checked before the work, with the folder's writability); what it wrote is recorded."""

    def __init__(self, folder, recipe, by):
        from mbuild.core import outfolder

        self.outfolder, self.by = outfolder, by
        self.owner = outfolder.claim_part(folder, "--out", inputs=[recipe])
        outfolder.probe_writable(folder, "--out")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.owner[0].is_dir():
            self.outfolder.finish_part(*self.owner, self.by)


build_option = click.option("--build", "build_dir", type=click.Path(file_okay=False), default=None, metavar="DIR",
                            help="The built model's folder (default build/<name>); writes DIR/analysis/.")


def _summary_lines(summary: dict, width: int = 100) -> list[str]:
    """A figure's summary for a person: one line per key, numbers rounded, long lists cut short."""
    from mbuild.apps.simulate import plain

    out = []
    for k, v in summary.items():
        if isinstance(v, (list, dict)) and len(v) > 6:
            text = f"{len(v)} entries (--json for all)"
        else:
            text = plain(v)
        out.append(f"{k.replace('_', ' '):<16s} {text}"[:width])
    return out


def _figure(recipe, build_dir, data, name, as_json=False, **kw):
    """Run mbuild.analysis.<name>.make into DIR/analysis/ and print its summary (JSON with --json)."""
    import importlib


    from mbuild.stages import pipeline

    model, _, _ = pipeline.load(Path(recipe), data)
    if not model.muscles:
        raise MbuildError("the recipe has no muscles", file=recipe, key="muscles")
    folder = (Path(build_dir) if build_dir else Path("build") / model.name) / "analysis"
    with _writing_part(folder, recipe, f"analyse {name}"):
        summary = importlib.import_module(f".analysis.{name}", __package__).make(
            model, folder, progress=lambda i, n, what: click.echo(f"{name}: {i}/{n} {what}") if i % 25 == 0 or i == n else None, **kw)
    if as_json:
        click.echo(json.dumps(summary, indent=1))
    else:
        for line in _summary_lines(summary):
            click.echo(line)


def _figure_command(name: str, doc: str):
    @analyse.command(name, help=doc)
    @click.argument("recipe", type=click.Path())
    @build_option
    @data_option
    @click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON (default: rounded, for reading).")
    def command(recipe, build_dir, data, as_json):
        _figure(recipe, build_dir, data, name, as_json=as_json)
    return command


for _name, _doc in {
    "fig7": "Figure 7 of the paper: each muscle's maximum moment arm and moment per joint function (fig7.png, .csv).",
    "fig8": "Figure 8 of the paper: the operating range of each muscle's normalised fibre length (fig8.png, .csv).",
    "fig9": "Figure 9 of the paper: converged Sobol indices over the paper's joints (fig9.png, .csv).",
    "fig11": "Figure 11 of the paper: hip flexors' and elbow muscles' moments and moment arms, zero crossings listed.",
}.items():
    _figure_command(_name, _doc)


@analyse.command("fig10")
@click.argument("recipe", type=click.Path())
@build_option
@click.option("--muscle", default="R_GA", show_default=True, help="The muscle (gracilis anterior in the paper).")
@data_option
def fig10_cmd(recipe, build_dir, muscle, data):
    """Figure 10 of the paper: a muscle's moment arms and moments under the sensitivity analysis' variations."""
    _figure(recipe, build_dir, data, "fig10", muscle=muscle)


@analyse.command("claims")
@click.argument("recipe", type=click.Path())
@build_option
@data_option
def claims_cmd(recipe, build_dir, data):
    """The paper's claims beside the model's values (DIR/analysis/claims.json): the default build, Table 2's
    parameters, Appendix B's scaling and Charles's posture side by side; refreshes DIR/report/index.html.
    Reads DIR/analysis/fig9.csv if `mbuild analyse fig9` made it. Same as `analyse all --only claims --only report`."""
    from mbuild.apps import analyse as steps

    t = steps.run(Path(recipe), Path(build_dir) if build_dir else None, data, log=_log, steps={"claims", "report"})
    click.echo(t["claims"][0])


@analyse.command("all")
@click.argument("recipe", type=click.Path())
@click.option("--build", "build_dir", type=click.Path(file_okay=False), default=None, metavar="DIR",
              help="The built model's folder (default build/<name>).")
@click.option("--only", "only", multiple=True, metavar="STEP",
              help="Run only these steps (repeatable; the report is refreshed only if 'report' is one).")
@data_option
@click.option("--trust-edits", is_flag=True,
              help="Analyse the folder even if its files changed since the build, the build failed or was "
                   "made from another recipe.")
@click.option("--quick", is_flag=True,
              help="What `make` runs: Fig. 9 at one Sobol N (1024, not converged: its title and fig9.json say "
                   "the widest interval) and the renders skipped where MuJoCo cannot render offscreen.")
def analyse_all(recipe, build_dir, only, data, trust_edits, quick):
    """Every analysis of the model built from RECIPE: figures into DIR/analysis/ (fig7.png ... fig11.png,
    the moment-arm plots, the MuJoCo drop), the renders and the registration sheet into DIR/report/,
    and DIR/report/index.html refreshed last. DIR must be a folder written by `mbuild build`."""
    from mbuild.apps import analyse as steps

    names = [n for n, _ in steps.STEPS]
    unknown = [s for s in only if s not in names]
    if unknown:
        raise MbuildError(f"unknown step {unknown[0]!r}; the steps are: {', '.join(names)}", key="--only")
    t = steps.run(Path(recipe), Path(build_dir) if build_dir else None, data, log=_log, steps=set(only) or None,
                  trust_edits=trust_edits, quick=quick)
    click.echo(f"done: {len(t)} steps in {sum(dt for _, dt in t.values()):.0f} s")


@analyse.command("motion")
@click.argument("folder", type=click.Path(file_okay=False))
@click.option("--rate", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Frames per second (default: the track's, which is 100 when the data does not say).")
@click.option("--smooth", "window", type=click.IntRange(min=3), default=9, show_default=True,
              help="Savitzky-Golay window (frames) before differentiating.")
def analyse_motion(folder, rate, window):
    """Along a motion fitted by `mbuild track` (FOLDER): inverse dynamics (root residual as a fraction
    of body weight), muscle states (MTU and normalised fibre length and velocity, passive force) and
    static optimisation of the limb muscles. Writes FOLDER/motion/."""
    from mbuild.apps.motion import run

    run(Path(folder), rate, window, log=_log)


def _is_trajectory(p: Path) -> bool:
    """A .npz `simulate --trajectory` wrote: its arrays are the replay's."""
    import numpy as np

    try:
        with np.load(p) as z:
            return {"qpos0", "qvel0", "ctrl"} <= set(z.files)
    except Exception:
        return False


trust_edits_option = click.option(
    "--trust-edits", is_flag=True,
    help="Use the folder even if its files changed since mbuild wrote them, its build failed validation "
         "or it has no stamp (the results then describe your edits, not a build).")


@cli.command()
@click.argument("folder", type=click.Path())
@click.option("--engine", type=click.Choice(["mujoco", "pybullet", "opensim"]), default="mujoco", show_default=True)
@click.option("--seconds", type=Number(0.0, 3600.0, lo_open=True), default=2.0, show_default=True,
              help="Simulated time, s (at most 3600; progress is printed every tenth).")
@click.option("--excite", default=None, metavar="SPEC",
              help="Muscle excitations: random:HI:PERIOD (uniform in [0, HI], resampled every PERIOD s), "
                   "or NAME=VALUE,... (the others at the default activation). Default: all at the default.")
@click.option("--drop", type=Number(0.0, 10.0), default=0.02, show_default=True,
              help="Height of the lowest bone (or paw) point above the floor at the start, m.")
@click.option("--seed", type=Number(0, 2**63 - 1, integer=True), default=0, show_default=True,
              help="Seed of random excitations (a whole number >= 0).")
@click.option("--frames", type=click.Path(file_okay=False), default=None,
              help="MuJoCo only: write PNG frames (every 0.1 s) into this folder (offscreen EGL rendering).")
@click.option("--json", "as_json", type=click.Path(dir_okay=False), default=None, help="Also write the results as JSON.")
@click.option("--controller", type=click.Choice(["stand"]), default=None,
              help="Drive the muscles by a controller instead of --excite (MuJoCo): `stand` holds the rest "
                   "posture (static optimisation plus joint-angle feedback through the moment arms), starting "
                   "from the rest keyframe as it is (no --drop).")
@click.option("--trajectory", type=click.Path(dir_okay=False), default=None,
              help="Write the run's initial state and controls (qpos0, qvel0, act0, ctrl per step) as .npz, "
                   "to replay on the MJCF (MuJoCo).")
@trust_edits_option
def simulate(folder, engine, seconds, excite, drop, seed, frames, as_json, controller, trajectory, trust_edits):
    """Drop the model built in FOLDER (e.g. build/mouse) from its rest pose onto a floor and report
    what to check before trusting a run: engine warnings, NaN, the worst excursion beyond a joint
    range, contacts, kinetic energy at the end, realtime factor. Exit code 1 if it was unstable or
    failed: fell (the root below half its standing height, or turned over 45 deg), no contact at the
    end, limits exceeded by over 5 deg, or a controller's criteria unmet.
    FOLDER must be as `mbuild build` (or convert) wrote it, unless --trust-edits."""
    from mbuild.apps.simulate import Excitation, check_trusted, run
    from mbuild.core import outfolder

    Excitation.check(excite)
    options = {"drop": drop, "seed": seed}
    inputs = [p for p in sorted(Path(folder).iterdir()) if p.is_file()] if Path(folder).is_dir() else [folder]
    if as_json:  # refused before the run: an input, a file not ours, a read-only folder
        outfolder.claim_file(as_json, "--json", ours=lambda p: outfolder.json_with(p, "engine", "model", "stable"),
                             inputs=inputs)
    if controller or trajectory:
        if engine != "mujoco":
            raise MbuildError("--controller and --trajectory: MuJoCo only", key="--controller")
        if controller and excite:
            raise MbuildError("--controller drives the muscles: give it or --excite, not both", key="--excite")
        if trajectory:  # the same contract as --json: never onto an input or a file mbuild did not write
            outfolder.claim_file(trajectory, "--trajectory", ours=_is_trajectory, inputs=inputs)
        options.update(controller=controller, trajectory=Path(trajectory) if trajectory else None)
    frames_owner = None
    if frames:
        if engine != "mujoco":
            raise MbuildError("--frames: only the MuJoCo engine renders offscreen", key="--frames")
        frames_owner = outfolder.claim_part(frames, "--frames", inputs=inputs)
        outfolder.probe_writable(frames, "--frames")
        options["frames"] = Path(frames)
    if Path(folder).is_dir() and not trust_edits:
        check_trusted(Path(folder))
    try:
        res = run(Path(folder), engine, seconds, excite, log=_log, trust_edits=True, **options)
    finally:
        if frames_owner is not None and Path(frames).is_dir():
            outfolder.finish_part(*frames_owner, "simulate --frames")
    for line in res.lines():
        click.echo(line)
    if as_json:
        from mbuild.core.files import write_text

        write_text(Path(as_json), json.dumps(res.as_dict(), indent=1) + "\n")
    sys.exit(0 if res.passed else 1)


@cli.command("track")
@click.argument("build", type=click.Path())
@click.argument("keypoints")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Output folder (new, empty or an earlier track).")
@click.option("--map", "map_path", type=click.Path(dir_okay=False), default=None,
              help="Keypoint -> body map (default sources/mocap/mouse_keypoints.yaml).")
@click.option("--frames", default=None, metavar="A:B", help="Only frames A to B-1 (default all).")
@click.option("--rate", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="Frames per second (default: the file's, else 100, said in track.json).")
@click.option("--clip", type=click.IntRange(min=20), default=None,
              help="Split into overlapping clips of this many frames fitted in parallel on Dask.")
@click.option("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler (default: a local cluster).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True, help="Local Dask workers.")
@click.option("--recipe", type=click.Path(dir_okay=False), default=None,
              help="The recipe BUILD was built from, extended by the subject recipe (default: the map's `model`).")
@click.option("--no-pictures", is_flag=True, help="Skip the picture strip (MuJoCo offscreen rendering).")
@data_option
def track_cmd(build, keypoints, out, map_path, frames, rate, clip, scheduler, workers, recipe, no_pictures, data):
    """Fit the model built in BUILD (folder or .xml) to the 3-D keypoints in KEYPOINTS (.h5, .csv,
    .trc, or a file of the sources manifest): lab frame, marker offsets, per-frame IK. Writes
    track.npz, residuals, an OpenSim .mot of the coordinates and the markers as .trc into --out."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # the picture strip renders offscreen: chosen before mujoco loads
    from mbuild.apps.track import run

    run(Path(build), keypoints, Path(out), Path(map_path) if map_path else None, frames, rate, data, clip,
        scheduler, workers, Path(recipe) if recipe else None, not no_pictures, log=_log)


@cli.command()
@click.argument("build_dir", metavar="BUILD", type=click.Path())
@click.option("--png", type=click.Path(dir_okay=False), default=None,
              help="Where the picture goes when there is no display (default ./<name>-view.png).")
@click.option("--run", is_flag=True, help="Step the physics in real time (default: hold the rest pose).")
def view(build_dir, png, run):
    """Open BUILD's MJCF in MuJoCo's viewer, muscles coloured by group (forelimb orange, hindlimb
    blue). With no display, say so and render the same view to a PNG."""
    from mbuild.apps.view import view as run_view

    run_view(Path(build_dir), Path(png) if png else None, run=run, log=_log)


@cli.command("check")
@click.argument("recipe", type=click.Path())
@data_option
def check_cmd(recipe, data):
    """Check RECIPE without building: safe YAML (no duplicate keys), the schema, finite and sensible
    numbers, names and the joint graph, the sources (inside the data root, unchanged, unique file
    names) and that every mesh is readable. Exit 0 if all is well, 2 with the first problem."""
    from mbuild.inputs.recipe import check_only as run

    counts = run(Path(recipe), data)
    click.echo(f"ok: {recipe} ({counts['bodies']} bodies, {counts['dofs']} DoFs, {counts['sources']} sources verified)")


@cli.command()
def schema():
    """Print the recipe JSON Schema (for editors and other tools)."""
    from mbuild.inputs.recipe import schema as get

    click.echo(json.dumps(get(), indent=2))


def error_log_path() -> Path:
    """Where an internal error's traceback goes: $XDG_CACHE_HOME/mbuild/last-error.log
    (default ~/.cache/mbuild/last-error.log)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "mbuild" / "last-error.log"


def _write_log(path: Path, text: str) -> None:
    """Replace `path` by a new file (written beside it, then renamed over it: a symlink at `path` is
    replaced, never followed)."""
    from mbuild.core.files import write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, text)
    os.chmod(path, 0o600)


def _write_private_log(text: str) -> Path:
    """The fallback: a new file (O_EXCL | O_NOFOLLOW, one per run) in a private 0700 folder of the
    temporary directory that this user owns; a planted link or someone else's folder is refused."""
    import stat
    import tempfile
    import time

    folder = Path(tempfile.gettempdir()) / f"mbuild-{os.getuid()}"
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise OSError(f"{folder} is not a private folder of this user")
    path = folder / f"last-error-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.log"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    return path


def _internal_error(e: BaseException) -> None:
    """The last guard: one line on the terminal, the traceback in a log file, exit code 3."""
    import traceback

    text = f"mbuild {__version__}: {' '.join(map(str, sys.argv))}\n" + "".join(
        traceback.format_exception(type(e), e, e.__traceback__))
    where = None
    try:
        _write_log(error_log_path(), text)
        where = error_log_path()
    except OSError:
        try:
            where = _write_private_log(text)
        except OSError:
            pass
    msg = " ".join(str(e).split()) or "(no message)"
    tail = f"the traceback is in {where}" if where else "the traceback could not be saved"
    click.echo(f"error: internal error: {type(e).__name__}: {msg} \u2014 please report it; {tail}", err=True)
    sys.exit(3)


def _os_error(e: OSError) -> str:
    """An OSError as mbuild's one-line answer: what failed, on which path, what to do."""
    from mbuild.core.outfolder import advice

    where = e.filename if e.filename is not None else None
    if e.filename2 is not None:
        where = f"{e.filename} -> {e.filename2}"
    what = e.strerror or type(e).__name__
    return f"{where}: {what}; {advice(e)}" if where else f"{what}; {advice(e)}"


# what an engine's bindings say when memory runs out (C++ std::bad_alloc; a shared library that
# cannot be mapped under ulimit -v)
OUT_OF_MEMORY = ("bad_alloc", "failed to map segment", "Cannot allocate memory", "out of memory")


def _memory_error() -> str:
    return ("out of memory (a memory limit such as ulimit -v, or the machine's RAM); close other programs, "
            "raise the limit or use a smaller model")


def main(argv=None) -> None:
    try:
        if os.environ.get("MBUILD_TEST_INTERNAL_ERROR") == "cli":  # test hook only
            raise RuntimeError("test hook: unforeseen failure")
        cli.main(args=argv, prog_name="mbuild", standalone_mode=False)
    except MbuildError as e:
        click.echo(f"error: {e.format()}", err=True)
        sys.exit(2)
    except click.ClickException as e:
        e.show()
        sys.exit(e.exit_code)
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo("aborted", err=True)
        _exit_now(130)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except OSError as e:  # a fault of the machine (disk full, limits, permissions): named, exit 2
        click.echo(f"error: {_os_error(e)}", err=True)
        sys.exit(2)
    except MemoryError:
        click.echo(f"error: {_memory_error()}", err=True)
        sys.exit(2)
    except Exception as e:  # noqa: BLE001 - the last guard: nothing unforeseen prints a traceback
        if any(w in str(e) for w in OUT_OF_MEMORY):  # an engine's allocation failure, through its bindings
            click.echo(f"error: {_memory_error()}", err=True)
            sys.exit(2)
        _internal_error(e)
    sys.exit(0)


def _exit_now(code: int) -> None:
    """Leave at once after Ctrl-C: every cleanup (staging folders, the worker) has run while the
    interrupt unwound the stack; what is left are pool threads computing for nobody, which a
    normal exit would wait for."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


if __name__ == "__main__":
    main()
