"""`mbuild track BUILD KEYPOINTS --out DIR`: fit the built mouse to tracked 3-D keypoints.

Steps: read the keypoints and the map; the lab frame (floor and vertical) from the paws; NaN gaps
filled or left out; the marker offsets fitted once over a subset of frames (STAC's alternation),
then fixed; per-frame IK over the clip (apps/track_ik.py), optionally as overlapping clips fitted in
parallel on Dask (apps/track_dask.py). Outputs, all into a fresh folder swapped in whole:
track.npz, track.json, residuals.csv (+ residuals_frames.csv), residuals.png, coordinates.mot
(OpenSim), keypoints.trc (the data in the world frame, m -> mm) and model_markers.trc (the fit)."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from mbuild.core import files as atomic
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.engines.mujoco_markers import MarkerModel, body_names
from mbuild.core.errors import MbuildError
from mbuild.backends.osim import is_companion
from mbuild.inputs import keypoints as kpio
from mbuild.inputs.sources import CHECKOUT, MANIFEST, PACKAGE_DATA, Manifest, data_root
from mbuild.apps import track_dask, track_pictures
from mbuild.apps import track_ik as ik
from mbuild.apps import track_scale

STAMP = ".mbuild-stamp"
STAMP_SCHEMA = "mbuild-track/1"
DEFAULT_MAP = PACKAGE_DATA / "mocap" / "mouse_keypoints.yaml"
TIMING = ("seconds", "offset_fit_seconds", "frames_per_second")
DEFAULT_RATE = 100.0  # frames/s when the file does not say (the shared .h5 does not): an assumption, said in the outputs


def parse_frames(spec: str | None, n: int) -> tuple[int, int]:
    if not spec:
        return 0, n
    try:
        a, b = spec.split(":")
        a = int(a) if a.strip() else 0
        b = int(b) if b.strip() else n
    except ValueError:
        raise MbuildError(f"expected A:B (frame indices, B excluded), got {spec!r}", key="--frames") from None
    if a < 0 or b > n or a >= b:
        raise MbuildError(f"frames {a}:{b} not inside the {n} frames of the data", key="--frames")
    return a, b


def find_model(build: Path) -> Path:
    build = Path(build)
    if build.is_file() and build.suffix == ".xml":
        return build.resolve()
    if not build.is_dir():
        raise MbuildError("not a build folder (the output of `mbuild build`) nor an MJCF file", file=build)
    xmls = sorted(p for p in build.glob("*.xml") if not is_companion(p))  # not the OpenSim setup file
    if len(xmls) != 1:
        raise MbuildError(f"expected one MJCF (*.xml) in the build folder, found {len(xmls)}", file=build)
    return xmls[0].resolve()


def resolve_keypoints(spec: str, data: str | None) -> Path:
    """A path, else a file listed in sources/manifest.yaml (checked against its sha256)."""
    p = Path(spec)
    if p.is_file():
        return p
    manifest = MANIFEST
    man = Manifest(manifest, data_root(data))
    if spec in man.sources:
        return man.resolve(spec)
    raise MbuildError("keypoint file not found (neither a path nor a file of the sources manifest)", file=spec)


def check_out(out: Path) -> None:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise MbuildError("the output folder is a file", file=out)
    if out.is_dir() and any(out.iterdir()):
        if not (out / STAMP).is_file():
            raise MbuildError("the output folder exists and was not written by mbuild (no .mbuild-stamp): "
                              "name a new or empty folder", file=out)
        try:
            schema = json.loads((out / STAMP).read_text()).get("schema")
        except (OSError, ValueError, AttributeError):
            schema = None
        if schema != STAMP_SCHEMA:  # e.g. a build folder: never replaced by a track
            raise MbuildError(f"the output folder holds other mbuild outputs ({schema or 'unreadable stamp'}), "
                              "not an earlier track: name a new or empty folder", file=out)


def prepare(build: Path, keypoints: Path, map_path: Path | None, frames: str | None, log=print):
    model = find_model(build)
    kmap = kpio.read_map(map_path or DEFAULT_MAP)
    kp = kpio.read(keypoints)
    kpio.check_against(kmap, kp, body_names(model))
    mm = MarkerModel(model, [m.body for m in kmap.markers], np.array([m.offset for m in kmap.markers]))
    names = kmap.names()
    X = kp.xyz[:, [kp.index(n) for n in names]]
    a, b = parse_frames(frames, len(X))
    for lst in ("floor", "trunk"):
        if not getattr(kmap, lst):
            raise MbuildError(f"the map names no {lst} keypoints", file=kmap.path, key=lst)
    T, lab = ik.lab_frame(X, [names.index(n) for n in kmap.floor], [names.index(n) for n in kmap.trunk])
    X = X[a:b]
    Xf, W, gaps = ik.fill_gaps(X)
    for k, (n_int, n_out) in gaps.items():
        log(f"warning: keypoint {names[k]}: {n_int} missing frames interpolated (fitted at half weight), "
            f"{n_out} left out of the fit (gaps longer than 10 frames or at the clip's ends)")
    Y = ik.to_world(T, Xf)
    return model, kmap, kp, mm, names, (a, b), T, lab, Y, W, gaps


def run(build: Path, keypoints: str, out: Path, map_path: Path | None = None, frames: str | None = None,
        rate: float | None = None, data: str | None = None, clip: int | None = None, scheduler: str | None = None,
        workers: int = 2, recipe: Path | None = None, pictures: bool = True, log=print) -> dict:
    out = Path(out)
    check_out(out)
    t0 = time.perf_counter()
    path = resolve_keypoints(keypoints, data)
    model, kmap, kp, mm, names, (a, b), T, lab, Y, W, gaps = prepare(Path(build), path, map_path, frames, log)
    rate_note = "from the file"
    if rate is None:
        rate = kp.rate or DEFAULT_RATE
        if kp.rate is None:
            rate_note = f"not stated in the file: {DEFAULT_RATE:g} assumed (--rate)"
    else:
        rate_note = "--rate"
    weights = np.array([m.weight for m in kmap.markers])
    log(f"track: {len(Y)} frames ({a}:{b}) of {len(names)} keypoints ({int((weights > 0).sum())} used) "
        f"on {model.name}; floor tilted {lab['vertical_vs_rig_z_deg']:.1f} deg from the rig's z")
    tr = ik.Tracker(mm, weights, [names.index(n) for n in kmap.trunk])
    initial = mm.offsets.copy()
    scales = track_scale.factors(mm, initial, names, Y, W)
    log("segment scales (data / model): " + ", ".join(f"{g} {v['factor']:.3f}" for g, v in scales.items()))
    with threadpool_limits(1):  # small matrices: BLAS threads only contend
        log(f"offset fit: {tr.s.offset_frames} frames, {tr.s.offset_rounds} rounds")
        offsets, off_frames = tr.fit_offsets(Y, W, log=log)
        t1 = time.perf_counter()
        if clip and len(Y) > clip:
            Q = track_dask.track_parallel(model, [m.body for m in kmap.markers], offsets, weights,
                                          tr.trunk, tr.s, Y, W, clip, scheduler, workers, log)
        else:
            Q = tr.track(Y, W, log=log)
        t2 = time.perf_counter()
        R = tr.residuals(Q, Y)
    R[W == 0] = np.nan  # frames a keypoint was left out of (long gaps)
    Ru = R[:, weights > 0]  # the statistics are those of the keypoints fitted (weight 0: reported, not fitted)
    beyond = mm.beyond_limits(Q)
    fps = len(Y) / (t2 - t0)
    log(f"fitted in {t2 - t0:.1f} s ({fps:.0f} frames/s, offset fit {t1 - t0:.1f} s): "
        f"median residual {np.nanmedian(Ru):.2f} mm, p95 {np.nanpercentile(Ru, 95):.2f} mm, "
        f"largest joint-limit excursion {beyond:.2g}")
    summary = {
        "model": str(model), "keypoints": str(path), "map": kmap.path, "frames": [a, b], "rate_hz": rate,
        "rate_source": rate_note, "keypoints_used": int((weights > 0).sum()), "keypoints_total": len(names),
        "median_residual_mm": float(np.nanmedian(Ru)), "p95_residual_mm": float(np.nanpercentile(Ru, 95)),
        "max_limit_excursion": beyond, "seconds": t2 - t0, "offset_fit_seconds": t1 - t0,
        "frames_per_second": fps, "offset_fit_frames": [int(f) + a for f in off_frames], "lab_frame": lab,
        "gaps": {names[k]: {"interpolated": v[0], "left_out": v[1]} for k, v in gaps.items()},
        "settings": tr.s.__dict__, "scale": scales,
    }
    base = Path(recipe) if recipe else ((CHECKOUT or Path.cwd()) / kmap.model if kmap.model else None)  # the map names a recipe of the checkout
    subject = None
    if base is not None and base.is_file():
        subject, predicted = track_scale.subject_recipe(base, out, scales, mm)
        summary["subject"] = {"recipe": "subject.yaml", "extends": str(base), **predicted}
        log(f"subject recipe: subject.yaml (extends {base}): mass {predicted['mass_g']:.2f} g "
            f"(model {predicted['model_mass_g']:.2f} g), thigh {predicted['thigh_mm']:.1f} mm "
            f"(model {predicted['model_thigh_mm']:.1f} mm)")
    else:
        log("no subject recipe: the map names no recipe it was made for (--recipe)")
    write_outputs(out, mm, Q, R, Y, T, names, kmap, offsets, rate, a, summary, subject, pictures)
    return summary


def mot_text(mm: MarkerModel, Q: np.ndarray, rate: float) -> str:
    """OpenSim motion (.mot) of the coordinates: the free root as the FreeJoint's rx ry rz (body-fixed
    X-Y-Z, degrees) and tx ty tz (m), every other joint by its own name (degrees)."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415

    m = mm.m
    cols, data = [], []
    for j in range(m.njnt):
        a = m.jnt_qposadr[j]
        name = m.joint(j).name
        if j == mm.free_jnt:
            root = m.body(m.jnt_bodyid[j]).name
            quat = Q[:, a + 3:a + 7]
            eul = Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_euler("XYZ", degrees=True)
            eul = np.unwrap(eul, period=360.0, axis=0)
            cols += [f"{root}_rx", f"{root}_ry", f"{root}_rz", f"{root}_tx", f"{root}_ty", f"{root}_tz"]
            data += [eul[:, 0], eul[:, 1], eul[:, 2], Q[:, a], Q[:, a + 1], Q[:, a + 2]]
        else:
            cols.append(name)
            data.append(np.degrees(Q[:, a]))
    t = np.arange(len(Q)) / rate
    lines = ["coordinates", "version=1", f"nRows={len(Q)}", f"nColumns={len(cols) + 1}", "inDegrees=yes", "endheader",
             "time\t" + "\t".join(cols)]
    M = np.column_stack([t] + data)
    lines += ["\t".join(f"{v:.10g}" for v in row) for row in M]
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, mm, Q, R, Y, T, names, kmap, offsets, rate, first, summary, subject=None,
                  pictures: bool = True) -> None:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=out.parent))
    os.chmod(staging, 0o755)
    try:
        np.savez_compressed(staging / "track.npz", model=np.array(str(mm.path)), qpos=Q,
                            keypoint_names=np.array(names), marker_body=np.array([m.body for m in kmap.markers]),
                            marker_offset=offsets, world_from_mocap=T, keypoints_world=Y, residual_mm=R,
                            frames=np.arange(first, first + len(Q)), rate_hz=np.array(rate))
        rows = []
        for k, n in enumerate(names):
            r = R[:, k]
            ok = np.isfinite(r)
            rows.append({"keypoint": n, "body": kmap.markers[k].body, "weight": float(kmap.markers[k].weight),
                         "frames": int(ok.sum()),
                         "median_mm": float(np.median(r[ok])) if ok.any() else float("nan"),
                         "p95_mm": float(np.percentile(r[ok], 95)) if ok.any() else float("nan"),
                         "max_mm": float(r[ok].max()) if ok.any() else float("nan"),
                         "offset_x_mm": float(offsets[k, 0] * 1e3), "offset_y_mm": float(offsets[k, 1] * 1e3),
                         "offset_z_mm": float(offsets[k, 2] * 1e3)})
        write_csv(rows, staging / "residuals.csv", digits=4)
        frame_rows = [{"frame": int(first + f), **{n: float(R[f, k]) for k, n in enumerate(names)}} for f in range(len(R))]
        write_csv(frame_rows, staging / "residuals_frames.csv", digits=4)
        plot_residuals(R, names, first, staging / "residuals.png")
        atomic.write_text(staging / "coordinates.mot", mot_text(mm, Q, rate))
        atomic.write_text(staging / "keypoints.trc", kpio.trc_text(names, Y * 1e3, rate, "keypoints.trc"))
        P = np.stack([mm.forward(q) for q in Q])
        atomic.write_text(staging / "model_markers.trc", kpio.trc_text(names, P * 1e3, rate, "model_markers.trc"))
        if pictures:
            at = sorted({int(round(x)) for x in np.linspace(0, len(Q) - 1, 4)})
            track_pictures.strip(Path(mm.path), Q, Y, P, at, [str(first + f) for f in at], staging / "track_strip.png")
        if subject:
            atomic.write_text(staging / "subject.yaml", subject)
        atomic.write_text(staging / "track.md", page(summary, names, R, pictures))
        # timings are left out of the files: the same inputs give byte-identical outputs (the speed is
        # the log's and benchmarks/track.py's)
        kept = {k: v for k, v in summary.items() if k not in TIMING}
        atomic.write_text(staging / "track.json", json.dumps(kept, indent=1, default=float) + "\n")
        stamp = {"schema": STAMP_SCHEMA, "files": atomic.manifest(staging)}
        atomic.write_text(staging / STAMP, json.dumps(stamp, indent=1) + "\n")
        check_out(out)  # again, just before replacing: nothing but an mbuild output is ever replaced
        atomic.swap_in(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def page(s: dict, names: list[str], R: np.ndarray, pictures: bool) -> str:
    """The track's report page (Markdown): what was fitted, how well, and the lab frame."""
    worst = np.argsort(-np.nanmedian(R, axis=0))[:5]
    lines = [
        "# Tracking", "",
        f"Model `{s['model']}` fitted to `{s['keypoints']}` frames {s['frames'][0]}:{s['frames'][1]} "
        f"({s['rate_hz']:g} frames/s, {s['rate_source']}) with the map `{s['map']}`.", "",
        f"- keypoints used: {s['keypoints_used']} of {s['keypoints_total']}",
        f"- residual: median {s['median_residual_mm']:.2f} mm, p95 {s['p95_residual_mm']:.2f} mm "
        f"(worst medians: " + ", ".join(f"{names[k]} {np.nanmedian(R[:, k]):.2f}" for k in worst) + ")",
        f"- largest excursion beyond a joint limit: {s['max_limit_excursion']:.3g}",
        f"- marker offsets fitted once over {len(s['offset_fit_frames'])} frames, then fixed",
        f"- lab frame: floor normal {np.round(s['lab_frame']['floor_normal_rig'], 4).tolist()} in the rig's "
        f"frame, {s['lab_frame']['vertical_vs_rig_z_deg']:.1f} deg from the rig's z",
        "", "| segment group | factor (data / model) | data mm | model mm |", "|---|---|---|---|",
        *[f"| {g} | {v['factor']:.3f} | {v['data_mm']:.1f} | {v['model_mm']:.1f} |" for g, v in s["scale"].items()],
    ]
    if "subject" in s:
        sub = s["subject"]
        lines += ["", f"Subject recipe `subject.yaml` (extends `{sub['extends']}`): mass {sub['mass_g']:.2f} g "
                      f"(this model {sub['model_mass_g']:.2f} g), thigh {sub['thigh_mm']:.1f} mm "
                      f"(this model {sub['model_thigh_mm']:.1f} mm)."]
    lines += ["", "![residuals](residuals.png)"]
    if pictures:
        lines += ["", "The model over its keypoints (red: tracked, green: the model's markers):", "",
                  "![strip](track_strip.png)"]
    return "\n".join(lines) + "\n"


def plot_residuals(R: np.ndarray, names: list[str], first: int, path: Path) -> None:
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 7), gridspec_kw={"height_ratios": [3, 2]})
    data = [R[np.isfinite(R[:, k]), k] for k in range(len(names))]
    a1.boxplot(data, whis=(5, 95), showfliers=False)
    a1.set_xticks(range(1, len(names) + 1), names, rotation=70, fontsize=8)
    a1.set_ylabel("residual (mm)")
    a1.set_title(f"keypoint residuals over {len(R)} frames (box: quartiles, whiskers: 5-95 %); "
                 f"median {np.nanmedian(R):.2f} mm, p95 {np.nanpercentile(R, 95):.2f} mm", fontsize=9)
    a1.axhline(2.5, color="tab:green", lw=0.8, ls="--")
    f = np.arange(first, first + len(R))
    a2.plot(f, np.nanmedian(R, axis=1), lw=0.8, label="median over keypoints")
    a2.plot(f, np.nanmax(R, axis=1), lw=0.6, alpha=0.6, label="largest")
    a2.set_xlabel("frame")
    a2.set_ylabel("mm")
    a2.legend(fontsize=8)
    fig.tight_layout()
    write_png(fig, path)
