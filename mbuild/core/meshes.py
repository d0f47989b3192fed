"""Mesh loading (STL/OBJ/PLY through trimesh, VTK PolyData .vtp as OpenSim models use) in metres,
and a sanity report per mesh."""

from __future__ import annotations

import base64
import struct
import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from lxml import etree

from mbuild.core.errors import MbuildError

TRIMESH_FORMATS = {".stl", ".obj", ".ply", ".off", ".glb", ".gltf"}


@lru_cache(maxsize=512)
def _load_cached(path: str, scale: float) -> trimesh.Trimesh:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".vtp":
        vertices, faces = read_vtp(p)
        mesh = trimesh.Trimesh(vertices, faces, process=False)
    elif suffix in TRIMESH_FORMATS:
        try:
            mesh = trimesh.load(p, force="mesh", process=False)
        except Exception as e:  # trimesh raises many types on a bad file
            raise MbuildError(f"not a readable {suffix} mesh: {e}", file=p) from None
    else:
        raise MbuildError(
            f"unknown mesh format {suffix!r}: expected one of {sorted(TRIMESH_FORMATS | {'.vtp'})}", file=p
        )
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MbuildError("not a mesh: no triangles found", file=p)
    if not np.all(np.isfinite(mesh.vertices)):
        raise MbuildError("mesh has non-finite vertex coordinates", file=p)
    if scale != 1.0:
        mesh.apply_scale(scale)
    return mesh


def load(path: Path, scale: float = 1.0) -> trimesh.Trimesh:
    """The mesh in metres (a copy: callers may modify it)."""
    return _load_cached(str(Path(path).resolve()), float(scale)).copy()


@lru_cache(maxsize=512)
def _hull_cached(path: str, scale: float) -> trimesh.Trimesh:
    return _load_cached(path, scale).convex_hull


def convex_hull(path: Path, scale: float = 1.0) -> trimesh.Trimesh:
    """The mesh's convex hull in metres, computed once per file and scale (inertia, the mesh report
    and the standing height all need it); a copy."""
    return _hull_cached(str(Path(path).resolve()), float(scale)).copy()


def sanity(mesh: trimesh.Trimesh, hull: trimesh.Trimesh | None = None) -> dict:
    """Counts, watertightness and volumes of `mesh` (`hull`: its convex hull, if already at hand)."""
    areas = mesh.area_faces
    return {
        "vertices": int(len(mesh.vertices)),
        "faces": int(len(mesh.faces)),
        "watertight": bool(mesh.is_watertight),
        "degenerate_faces": int(np.count_nonzero(areas <= 1e-18)),
        "volume_m3": float(mesh.volume) if mesh.is_watertight else None,
        "hull_volume_m3": float((mesh.convex_hull if hull is None else hull).volume),
        "extent_m": [float(v) for v in mesh.extents],
    }


def _vtp_array(da, appended: bytes | None, header_type: str, compressed: bool) -> np.ndarray:
    dtype = np.dtype(da.get("type", "Float32").lower().replace("uint", "uint").replace("float", "float"))
    fmt = da.get("format", "ascii")
    if fmt == "ascii":
        return np.array((da.text or "").split(), dtype=dtype)
    hdr = np.dtype(header_type.lower())
    if fmt == "binary":
        raw = base64.b64decode("".join((da.text or "").split()))
    elif fmt == "appended" and appended is not None:
        raw = appended[int(da.get("offset", 0)):]
    else:
        raise ValueError(f"unsupported DataArray format {fmt!r}")
    if not compressed:
        n = int(np.frombuffer(raw[: hdr.itemsize], hdr)[0])
        return np.frombuffer(raw[hdr.itemsize: hdr.itemsize + n], dtype)
    nblocks = int(np.frombuffer(raw[: hdr.itemsize], hdr)[0])
    sizes = np.frombuffer(raw[: hdr.itemsize * (3 + nblocks)], hdr)[3:]
    pos, out = hdr.itemsize * (3 + nblocks), b""
    for size in sizes:
        out += zlib.decompress(raw[pos: pos + int(size)])
        pos += int(size)
    return np.frombuffer(out, dtype)


def read_vtp(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a VTK XML PolyData file (ascii, binary or zlib-compressed binary);
    polygons with more than three corners are fanned into triangles."""
    try:
        root = etree.parse(str(path)).getroot()
        if root.get("type") != "PolyData":
            raise ValueError("not a VTK PolyData file")
        header_type = root.get("header_type", "UInt32")
        compressed = root.get("compressor") is not None
        appended_el = root.find("AppendedData")
        appended = None
        if appended_el is not None:
            text = (appended_el.text or "").strip()
            appended = base64.b64decode(text[1:] if text.startswith("_") else text)
        piece = root.find("PolyData/Piece")
        pts = _vtp_array(piece.find("Points/DataArray"), appended, header_type, compressed).reshape(-1, 3)
        polys = piece.find("Polys")
        arrays = {da.get("Name"): da for da in polys.findall("DataArray")}
        conn = _vtp_array(arrays["connectivity"], appended, header_type, compressed).astype(np.int64)
        offs = _vtp_array(arrays["offsets"], appended, header_type, compressed).astype(np.int64)
    except (OSError, etree.XMLSyntaxError, ValueError, AttributeError, KeyError, struct.error, zlib.error) as e:
        raise MbuildError(f"not a readable VTK .vtp mesh: {e}", file=path) from None
    faces, start = [], 0
    for end in offs:
        poly = conn[start:end]
        faces.extend((poly[0], poly[k], poly[k + 1]) for k in range(1, len(poly) - 1))
        start = end
    return pts.astype(float), np.array(faces, dtype=np.int64).reshape(-1, 3)
