"""Contact spheres on the paws, placed from the bone meshes, for every engine that wants them.

The recipe's `simulation.contacts` says which bodies carry a sphere and how large it is:

    contacts:
      spheres:
        - bodies: "^[LR][FB]Phalange[1-5]$"   # a regular expression over body names
          radius: 0.0005                      # m
          at: distal                          # where on the bone: distal | centroid

`distal`: the mesh vertex farthest from the joint centre (the body frame's origin, which is the joint
frame in the mouse) is the bone's tip; the sphere's centre is pulled back from it towards the joint
by the radius, so that the sphere's surface touches the tip. `centroid`: the centre of the bone's
convex hull, for the trunk (a sphere inscribed in the body, so that it cannot sink through the floor
when it lies down)."""

from __future__ import annotations

import re

import numpy as np

from mbuild.core import meshes
from mbuild.core.errors import MbuildError
from mbuild.core.model import ContactSphere, Model

DEFAULT_SPHERES = [{"bodies": r"^[LR][FB]Phalange[0-9]+$", "radius": 0.0005, "at": "distal"}]


def _origin_in_body(model: Model, body: str) -> np.ndarray:
    """The joint centre in the body frame (the child offset of its joint; zero in the mouse)."""
    j = model.joints.get(body)
    if j is None:
        return np.zeros(3)
    return np.asarray(j.child_position, float)


def paw_spheres(model: Model, settings: dict | None = None) -> list[ContactSphere]:
    """[(body, centre in the body frame (m), radius (m))] in model order."""
    if settings is None:
        settings = (model.simulation or {}).get("contacts", {})
    # the default (the mouse's digits) applies quietly where it matches; a recipe's own list must match
    explicit = "spheres" in settings
    specs = settings.get("spheres", DEFAULT_SPHERES)
    out = []
    for k, spec in enumerate(specs):
        pattern = re.compile(spec["bodies"])
        radius = float(spec["radius"])
        at = spec.get("at", "distal")
        if at not in ("distal", "centroid"):
            raise MbuildError(f"unknown sphere placement {at!r}: expected 'distal' or 'centroid'",
                              key=f"simulation.contacts.spheres[{k}].at")
        found = [b for b in model.order() if pattern.search(b)]
        if not found and not explicit:
            continue
        if not found:
            raise MbuildError(f"no body matches {spec['bodies']!r}", key=f"simulation.contacts.spheres[{k}].bodies")
        for name in found:
            b = model.bodies[name]
            if b.mesh is None:
                raise MbuildError(f"body {name!r} has no mesh to place a contact sphere on",
                                  key=f"simulation.contacts.spheres[{k}].bodies")
            mesh = meshes.load(b.mesh.path, b.mesh.scale)
            if at == "centroid":
                out.append(ContactSphere(name, np.asarray(mesh.convex_hull.centroid, float), radius))
                continue
            v = np.asarray(mesh.vertices, float)
            origin = _origin_in_body(model, name)
            d = np.linalg.norm(v - origin, axis=1)
            tip = v[int(np.argmax(d))]
            direction = (tip - origin) / max(d.max(), 1e-12)
            centre = tip - radius * direction if d.max() > radius else origin.copy()
            out.append(ContactSphere(name, centre, radius))
    return out


def place(model: Model) -> None:
    """The pass: a floating model's contact spheres into the IR (`model.contacts`) for the writers."""
    model.contacts = paw_spheres(model) if model.floating else []
