"""A reference model's geometry as one STL per body: every mesh attached to the body (or to a frame on
it) read (.vtp through lxml, .stl / .obj through trimesh), scaled by its own scale_factors, moved into
the body frame and joined. Back ends then see one mesh per body in the body frame, at scale 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from mbuild.core.errors import MbuildError
from mbuild.core import meshes
from mbuild.core.model import UNIT_SPHERE, MeshRef, Model
from mbuild.core.files import write_bytes


def body_mesh(parts: list[dict]) -> trimesh.Trimesh:
    out = []
    for part in parts:
        m = meshes.load(Path(part["file"]))
        v = np.asarray(m.vertices, float) * np.asarray(part["scale"], float)
        out.append(trimesh.Trimesh(v @ np.asarray(part["R"]).T + np.asarray(part["p"]), m.faces, process=False))
    return trimesh.util.concatenate(out) if len(out) > 1 else out[0]


def write_meshes(model: Model, parts: dict[str, list[dict]], mesh_dir: Path, warn=print) -> dict[str, dict]:
    """Writes `mesh_dir/<body>.stl` for each body with geometry and points the IR's bodies at them;
    a mesh that cannot be read is a warning (as in OpenSim), and its body keeps the others."""
    report = {}
    for body, items in sorted(parts.items()):
        if body not in model.bodies:
            continue
        good = []
        for part in items:
            try:
                meshes.load(Path(part["file"]))
                good.append(part)
            except MbuildError as e:
                warn(f"warning: {e}; body {body} is drawn without it")
        if not good:
            continue
        mesh = body_mesh(good)
        path = mesh_dir / f"{body}.stl"
        write_bytes(path, trimesh.exchange.stl.export_stl(mesh))
        model.bodies[body].mesh = MeshRef(f"meshes/{body}.stl", path, 1.0)
        report[body] = {"files": [Path(p["file"]).name for p in good], "faces": int(len(mesh.faces))}
    if any(v.kind == "ellipsoid" for v in model.visual_shapes):
        # URDF has no ellipsoid: its visual is this sphere scaled by the semi-axes (backends.urdf)
        write_bytes(mesh_dir / UNIT_SPHERE, trimesh.exchange.stl.export_stl(trimesh.creation.icosphere(3, 1.0)))
    for g in model.contact_geoms.values():  # contact meshes, as MuJoCo reads them (its collider: their hull)
        if g.kind == "mesh" and g.mesh is not None:
            write_bytes(mesh_dir / f"contact_{g.name}.stl", trimesh.exchange.stl.export_stl(meshes.load(g.mesh)))
    return report
