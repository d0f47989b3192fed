"""Tracked 3-D keypoints (motion capture, markerless pose estimation) and the map that puts each
keypoint on a body of the model. Readers for the three formats `mbuild track` takes (.h5 as written
by SLEAP/stac-mjx: dataset `tracks` + attribute `keypoint_names`; .csv with NAME_x/NAME_y/NAME_z
columns; OpenSim's .trc) and the .trc writer; every bad input is an MbuildError naming file and key."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from mbuild.core.errors import MbuildError

MM_PER_UNIT = {"m": 1000.0, "cm": 10.0, "mm": 1.0}


@dataclass
class Keypoints:
    """xyz: frames x K x 3 in millimetres (NaN where a keypoint was not seen); names: K names."""

    names: list[str]
    xyz: np.ndarray
    source: str
    rate: float | None = None  # frames per second when the file states it (.trc does; the .h5 does not)

    def index(self, name: str) -> int:
        return self.names.index(name)


def _check(names, xyz, path, key) -> Keypoints:
    xyz = np.asarray(xyz, dtype=float)
    if xyz.ndim != 3 or xyz.shape[2] != 3:
        raise MbuildError(f"expected frames x keypoints x 3 coordinates, got shape {xyz.shape}", file=path, key=key)
    if xyz.shape[0] == 0:
        raise MbuildError("no frames", file=path, key=key)
    if len(names) != xyz.shape[1]:
        raise MbuildError(f"{len(names)} keypoint names for {xyz.shape[1]} keypoints", file=path, key=key)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise MbuildError(f"keypoint names repeated: {', '.join(dup)}", file=path, key=key)
    if np.isinf(xyz).any():
        raise MbuildError("infinite coordinates (use NaN or an empty field for a keypoint not seen)", file=path,
                          key=key)
    return Keypoints(list(names), xyz, str(path))


def read_h5(path: Path) -> Keypoints:
    import h5py  # only this reader needs it

    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise MbuildError(f"not a readable HDF5 file ({e})", file=path) from None
    with f:
        if "tracks" not in f:
            raise MbuildError(f"no dataset 'tracks' (found: {', '.join(sorted(f.keys())) or 'none'})", file=path,
                              key="tracks")
        ds = f["tracks"]
        raw = ds.attrs.get("keypoint_names", f.attrs.get("keypoint_names"))
        if raw is None:
            raise MbuildError("no attribute 'keypoint_names' (on the file or on 'tracks')", file=path,
                              key="keypoint_names")
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in np.atleast_1d(raw)]
        data = np.asarray(ds[()], dtype=float)
        units = ds.attrs.get("units", "mm")
        units = units.decode() if isinstance(units, bytes) else str(units)
    if data.ndim == 4:  # frames x animals x keypoints x 3 (SLEAP's layout)
        if data.shape[1] != 1:
            raise MbuildError(f"{data.shape[1]} animals in the file; mbuild track fits one", file=path, key="tracks")
        data = data[:, 0]
    if units not in MM_PER_UNIT:
        raise MbuildError(f"unknown units {units!r}; expected one of {sorted(MM_PER_UNIT)}", file=path,
                          key="tracks.units")
    kp = _check(names, data, path, "tracks")
    kp.xyz = kp.xyz * MM_PER_UNIT[units]
    return kp


def read_csv(path: Path) -> Keypoints:
    """Columns NAME_x, NAME_y, NAME_z per keypoint (millimetres), optionally a `time` (s) or `frame`
    column; one row per frame; an empty field or NaN is a keypoint not seen."""
    text = _text(path)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if r and not r[0].startswith("#")]
    if len(rows) < 2:
        raise MbuildError("expected a header row and at least one frame", file=path)
    head = [h.strip() for h in rows[0]]
    extra = [h for h in head if h.lower() in ("time", "frame")]
    cols = [h for h in head if h.lower() not in ("time", "frame")]
    if len(cols) == 0 or len(cols) % 3:
        raise MbuildError("expected NAME_x, NAME_y, NAME_z columns per keypoint", file=path, key="header")
    names = []
    for k in range(0, len(cols), 3):
        trio = cols[k:k + 3]
        base = trio[0][:-2]
        if [c[-2:].lower() for c in trio] != ["_x", "_y", "_z"] or any(c[:-2] != base for c in trio):
            raise MbuildError(f"expected {base}_x, {base}_y, {base}_z, got {', '.join(trio)}", file=path,
                              key="header")
        names.append(base)
    idx = [head.index(c) for c in cols]
    data = np.full((len(rows) - 1, len(cols)), np.nan)
    for i, r in enumerate(rows[1:]):
        if len(r) != len(head):
            raise MbuildError(f"{len(r)} fields, the header has {len(head)}", file=path, key=f"row {i + 2}")
        for j, c in enumerate(idx):
            s = r[c].strip()
            if s and s.lower() != "nan":
                try:
                    data[i, j] = float(s)
                except ValueError:
                    raise MbuildError(f"not a number: {s[:40]!r}", file=path, key=f"row {i + 2}, column {cols[j]}") from None
    kp = _check(names, data.reshape(len(rows) - 1, -1, 3), path, "rows")
    if extra and extra[0].lower() == "time" and len(rows) > 2:
        t = np.array([float(r[head.index(extra[0])]) for r in rows[1:]])
        dt = np.diff(t)
        if (dt > 0).all():
            kp.rate = float(1.0 / np.median(dt))
    return kp


def read_trc(path: Path) -> Keypoints:
    """OpenSim's marker file: header lines (PathFileType; the DataRate... keys and their values; Frame#
    Time NAME...; X1 Y1 Z1...), then tab-separated rows; an empty field is a marker not seen."""
    lines = _text(path).splitlines()
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise MbuildError("not an OpenSim .trc file (its first line starts with PathFileType)", file=path)
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    meta = dict(zip([k.strip() for k in keys], [v.strip() for v in vals]))
    for k in ("DataRate", "NumMarkers", "Units"):
        if k not in meta:
            raise MbuildError(f"header line 2 has no {k}", file=path, key=k)
    units = meta["Units"]
    if units not in MM_PER_UNIT:
        raise MbuildError(f"unknown Units {units!r}; expected one of {sorted(MM_PER_UNIT)}", file=path, key="Units")
    head = lines[3].split("\t")
    names = [h.strip() for h in head[2:] if h.strip()]
    try:
        n_markers = int(meta["NumMarkers"])
        rate = float(meta["DataRate"])
    except ValueError:
        raise MbuildError("NumMarkers and DataRate must be numbers", file=path, key="NumMarkers") from None
    if len(names) != n_markers:
        raise MbuildError(f"NumMarkers is {n_markers} but line 4 names {len(names)} markers", file=path,
                          key="NumMarkers")
    body = [ln for ln in lines[5:] if ln.strip()]
    data = np.full((len(body), 3 * n_markers), np.nan)
    for i, ln in enumerate(body):
        fields = ln.split("\t")
        vals = fields[2:2 + 3 * n_markers]
        for j, s in enumerate(vals):
            s = s.strip()
            if s and s.lower() != "nan":
                try:
                    data[i, j] = float(s)
                except ValueError:
                    raise MbuildError(f"not a number: {s[:40]!r}", file=path, key=f"line {i + 6}") from None
    kp = _check(names, data.reshape(len(body), n_markers, 3), path, "rows")
    kp.xyz = kp.xyz * MM_PER_UNIT[units]
    kp.rate = rate if math.isfinite(rate) and rate > 0 else None
    return kp


READERS = {".h5": read_h5, ".hdf5": read_h5, ".csv": read_csv, ".trc": read_trc}


def read(path: Path) -> Keypoints:
    path = Path(path)
    if not path.is_file():
        raise MbuildError("keypoint file not found", file=path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise MbuildError(f"unknown keypoint format {path.suffix!r}; expected one of {', '.join(READERS)}", file=path)
    return reader(path)


def _text(path: Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MbuildError("not a UTF-8 text file", file=path) from None
    except OSError as e:
        raise MbuildError(f"cannot read: {e.strerror}", file=path) from None


def trc_text(names: list[str], xyz_mm: np.ndarray, rate: float, name: str = "markers.trc") -> str:
    """OpenSim .trc of markers (frames x K x 3, millimetres); NaN is written as an empty field."""
    n, k = xyz_mm.shape[:2]
    out = [f"PathFileType\t4\t(X/Y/Z)\t{name}",
           "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
           f"{rate:g}\t{rate:g}\t{n}\t{k}\tmm\t{rate:g}\t1\t{n}",
           "Frame#\tTime\t" + "\t".join(f"{m}\t\t" for m in names).rstrip("\t"),
           "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(k)),
           ""]
    for f in range(n):
        vals = "\t".join("" if not np.isfinite(v) else f"{v:.6f}" for v in xyz_mm[f].ravel())
        out.append(f"{f + 1}\t{f / rate:.6f}\t{vals}")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------------------------------- the map
@dataclass
class Marker:
    name: str
    body: str
    offset: np.ndarray  # m, in the body's frame
    weight: float = 1.0


@dataclass
class KeypointMap:
    path: str
    markers: list[Marker]
    trunk: list[str] = field(default_factory=list)  # keypoints that place the root first (a rigid fit)
    floor: list[str] = field(default_factory=list)  # keypoints that touch the floor (paws): the lab frame
    model: str | None = None  # the recipe the map was made for (relative to the repository)

    def names(self) -> list[str]:
        return [m.name for m in self.markers]


def read_map(path: Path) -> KeypointMap:
    path = Path(path)
    if not path.is_file():
        raise MbuildError("keypoint map not found", file=path)
    try:
        doc = yaml.safe_load(_text(path))
    except yaml.YAMLError as e:
        raise MbuildError(f"not valid YAML: {e}", file=path) from None
    if not isinstance(doc, dict) or doc.get("schema") != "mbuild-keypoint-map/1":
        raise MbuildError("expected a mapping with schema: mbuild-keypoint-map/1", file=path, key="schema")
    kps = doc.get("keypoints")
    if not isinstance(kps, dict) or not kps:
        raise MbuildError("expected a mapping of keypoint name -> {body, offset, weight}", file=path, key="keypoints")
    markers = []
    for name, e in kps.items():
        key = f"keypoints.{name}"
        if not isinstance(e, dict) or not isinstance(e.get("body"), str):
            raise MbuildError("expected {body: NAME, offset: [x, y, z] (m), weight: w}", file=path, key=key)
        off = e.get("offset", [0.0, 0.0, 0.0])
        if (not isinstance(off, list) or len(off) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                                  and math.isfinite(v) for v in off)):
            raise MbuildError("offset: expected three finite numbers (m, in the body's frame)", file=path,
                              key=f"{key}.offset")
        if max(abs(v) for v in off) > 0.05:
            raise MbuildError("offset larger than 5 cm: is it in metres?", file=path, key=f"{key}.offset")
        w = e.get("weight", 1.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0:
            raise MbuildError("weight: expected a finite number >= 0 (0 leaves the keypoint out)", file=path,
                              key=f"{key}.weight")
        markers.append(Marker(str(name), e["body"], np.array(off, float), float(w)))
    names = [m.name for m in markers]
    out = KeypointMap(str(path), markers, model=doc.get("model") if isinstance(doc.get("model"), str) else None)
    for lst in ("trunk", "floor"):
        val = doc.get(lst, [])
        if not isinstance(val, list) or any(v not in names for v in val):
            bad = [v for v in val if v not in names] if isinstance(val, list) else val
            raise MbuildError(f"expected a list of keypoints of this map; not in it: {bad}", file=path, key=lst)
        setattr(out, lst, list(val))
    return out


def check_against(kmap: KeypointMap, kp: Keypoints, bodies: list[str]) -> None:
    """Every keypoint of the map must be in the data and on a body of the model."""
    missing = [m.name for m in kmap.markers if m.name not in kp.names]
    if missing:
        raise MbuildError(f"keypoints of the map not in the data {kp.source}: {', '.join(missing)} "
                          f"(the data has: {', '.join(kp.names)})", file=kmap.path, key="keypoints")
    for m in kmap.markers:
        if m.body not in bodies:
            raise MbuildError(f"unknown body {m.body!r}: not a body of the model", file=kmap.path,
                              key=f"keypoints.{m.name}.body")
