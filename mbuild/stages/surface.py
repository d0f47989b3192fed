"""Bone surfaces for the registration: the target bone's mesh (merged vertices, the region the
reference bone corresponds to), fast closest points on it, and projection of points onto it.

This model's pelvis is one mesh of both hemipelves and the sacral vertebrae; Charles et al.'s is a
right hemipelvis. The region used is the part of the mesh on the right of the mid-sagittal plane
(through the midpoint of the two hip joints, normal to the line between them: the skeleton's own
symmetry), without the pieces not connected to the hemipelvis (the sacral vertebrae are separate
shells in this mesh)."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from mbuild.core import meshes
from mbuild.core.kinematics import frame_in
from mbuild.core.model import Model

# pieces of a mesh under this share of its largest connected piece's vertices are not the bone
# proper (the sacral vertebrae in the pelvis mesh: 12-14 % each)
SMALL_PIECE = 0.5


def union(model: Model, bodies: list[str], frames, ref: str) -> trimesh.Trimesh:
    """The bodies' meshes in `ref`'s frame at the zero pose, as one mesh with merged vertices."""
    vs, fs, n = [], [], 0
    for b in bodies:
        mesh = meshes.load(model.bodies[b].mesh.path, model.bodies[b].mesh.scale)
        R, p = frame_in(frames, b, ref)
        vs.append(mesh.vertices @ R.T + p)
        fs.append(mesh.faces + n)
        n += len(mesh.vertices)
    out = trimesh.Trimesh(np.concatenate(vs), np.concatenate(fs), process=False)
    out.merge_vertices()
    return out


def pieces(mesh: trimesh.Trimesh) -> np.ndarray:
    """A label per face: its connected piece (faces sharing vertices)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = mesh.faces
    n = len(mesh.vertices)
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]]])
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    return label[f[:, 0]]


def main_pieces(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh without the connected pieces much smaller than its largest one (by vertices)."""
    label = pieces(mesh)
    verts = np.array([len(np.unique(mesh.faces[label == k])) for k in range(label.max() + 1)])
    keep = np.flatnonzero(np.isin(label, np.flatnonzero(verts >= SMALL_PIECE * verts.max())))
    out = mesh.submesh([keep], append=True)
    out.remove_unreferenced_vertices()
    return out


def half(mesh: trimesh.Trimesh, origin: np.ndarray, normal: np.ndarray) -> trimesh.Trimesh:
    """The faces whose centroids lie on the positive side of the plane (origin, normal)."""
    keep = (mesh.triangles_center - origin) @ normal > 0
    out = mesh.submesh([np.flatnonzero(keep)], append=True)
    out.remove_unreferenced_vertices()
    return out


class Surface:
    """Closest points on a mesh: approximate and fast (a k-d tree over a dense sample of the
    surface, for the registration's iterations) or exact (trimesh, for the final placement)."""

    def __init__(self, mesh: trimesh.Trimesh, spacing: float):
        self.mesh = mesh
        # a sample about `spacing` apart: the vertices, and points spread over the larger faces
        per_face = np.ceil(mesh.area_faces / spacing ** 2).astype(int)
        tri = mesh.triangles
        pts = [mesh.vertices, mesh.triangles_center]
        rng = np.random.default_rng(0)
        for k in np.unique(per_face[per_face > 1]):
            T = tri[per_face == k]
            r = rng.random((len(T), k, 2))
            flip = r.sum(2) > 1
            r[flip] = 1 - r[flip]
            pts.append((T[:, None, 0] + r[..., :1] * (T[:, None, 1] - T[:, None, 0])
                        + r[..., 1:] * (T[:, None, 2] - T[:, None, 0])).reshape(-1, 3))
        self.samples = np.concatenate(pts)
        self.tree = cKDTree(self.samples)
        self._query = None

    def nearest(self, X: np.ndarray, workers: int = 2) -> tuple[np.ndarray, np.ndarray]:
        # exact either way; the second core halves the ICP's time, and costs a thread start per call
        # (more than the query itself for a few points)
        d, i = self.tree.query(X, workers=workers)
        return self.samples[i], d

    def closest(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._query is None:
            self._query = trimesh.proximity.ProximityQuery(self.mesh)
        Y, d, _ = self._query.on_surface(np.atleast_2d(X))
        return Y, d
