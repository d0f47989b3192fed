"""Inertia stage: mass, centre of mass and inertia tensor per bone from a solid around its mesh at a
uniform density (paper §II-B5).

Methods: `convex_hull` (the paper's text), `bounding_box` (the axis-aligned box in the mesh frame, which
the paper's released model used), `mesh` (exact volume integrals; needs a watertight mesh).

Soft tissue: the bare bones are much lighter than the animal, so each bone's solid may be expanded
about its centroid by a linear factor s (volume x s^3, inertia about the centroid x s^5). `expansion`
sets s per group; `target_mass` then solves one common factor k for all groups in closed form,
M = rho * sum(V_i (k s_i)^3), so that the bones total the animal's mass.
"""

from __future__ import annotations

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core import meshes
from mbuild.core.model import Inertial, Model


def unit_solid(mesh, method: str, name: str, hull=None) -> tuple[float, np.ndarray, np.ndarray]:
    """(volume, centroid, inertia per unit density about the centroid) of the chosen solid (`hull`:
    the mesh's convex hull, if already at hand)."""
    if method == "bounding_box":
        lo, hi = mesh.bounds
        ext = hi - lo
        vol = float(np.prod(ext))
        a2 = ext**2
        inertia = vol / 12.0 * np.diag([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])
        return vol, (lo + hi) / 2.0, inertia
    if method == "convex_hull":
        solid = mesh.convex_hull if hull is None else hull
    elif method == "mesh":
        if not mesh.is_watertight:
            raise MbuildError(
                "inertia method 'mesh' needs a watertight mesh; use convex_hull or bounding_box", key=name
            )
        solid = mesh
    else:
        raise MbuildError(f"unknown inertia method {method!r}", key="inertia.method")
    solid = solid.copy()
    solid.density = 1.0
    vol = float(solid.volume)
    if vol <= 0:
        raise MbuildError(f"{method} of the mesh has no volume", key=name)
    return vol, np.asarray(solid.center_mass, float), np.asarray(solid.moment_inertia, float)


def compute(model: Model, settings: dict, progress=None) -> dict:
    """Fill each bone's Inertial in place; return a summary for the report."""
    method = settings["method"]
    rho = float(settings.get("density", 1000.0))
    expansion = settings.get("expansion", {})
    solids = {}
    bones = model.bones()
    for i, body in enumerate(bones):
        mesh = meshes.load(body.mesh.path, body.mesh.scale)
        hull = meshes.convex_hull(body.mesh.path, body.mesh.scale) if method == "convex_hull" else None
        solids[body.name] = unit_solid(mesh, method, f"body {body.name} ({body.mesh.key})", hull)
        if progress:
            progress(i + 1, len(bones), body.name)
    s = {b.name: float(expansion.get(b.group, 1.0)) for b in bones}
    base_mass = sum(rho * solids[b.name][0] * s[b.name] ** 3 for b in bones)
    k = 1.0
    if settings.get("target_mass"):
        k = (settings["target_mass"] / base_mass) ** (1.0 / 3.0)
    for b in bones:
        vol, com, unit_inertia = solids[b.name]
        f = k * s[b.name]
        b.inertial = Inertial(mass=rho * vol * f**3, com=com, inertia=rho * unit_inertia * f**5)
    total = sum(b.inertial.mass for b in bones)
    return {
        "method": method,
        "density_kg_m3": rho,
        "unexpanded_mass_kg": float(sum(rho * solids[b.name][0] for b in bones)),
        "calibration_factor": float(k),
        "volume_factor": float(k**3),
        "total_mass_kg": float(total),
    }
