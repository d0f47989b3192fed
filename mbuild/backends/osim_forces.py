"""The .osim back end's contact, actuators, passive springs and body constraints: the IR's
contact_geoms / contact_pairs, motors, dof_springs and equalities (a converted model's; the mouse
has none), written back as OpenSim states them (inputs/osim_forces.py reads them: each mapping here
is its inverse). Before, the .osim output left them all out without a word, and a contact model
converted to .osim fell through its floor.

- A contact geometry is its OpenSim kind again (a half-space's solid side, -z of the IR's frame, is
  OpenSim's +x: the reader's turn undone); a contact mesh is the STL the geometry writer puts in
  meshes/.
- Each contact force is written once, with the parameters it was read with (ContactPair.opensim) and
  the geometries of the pairs that were converted (a pair left out stays out).
- A motor on a DoF is a CoordinateActuator (optimal force = gear); one at a point, a PointActuator
  (gear: force direction times optimal force; global when it is stated in the root's frame) or a
  TorqueActuator (gear: minus the axis times optimal force, in the frame of `ref_body`).
- A DoF spring is a SpringGeneralizedForce (a BushingForce or linear expression read as one is
  written as what it does on the DoF).
- weld / connect / distance equalities are Weld / Point / ConstantDistance constraints; a
  PointOnLineConstraint was read as a point constraint on a carrier that slides along the line, and
  is written as that (the carrier body and its slider come with the bodies)."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from mbuild.core.model import Model
from mbuild.backends.xmlfmt import SCOPE, num, sub, vec

# the reader turned OpenSim's half-space (solid side +x) so that its solid side is -z
_HALFSPACE = Rotation.from_rotvec([0.0, -math.pi / 2, 0.0]).as_matrix()
KINDS = {"sphere": "ContactSphere", "ellipsoid": "ContactEllipsoid", "halfspace": "ContactHalfSpace",
         "mesh": "ContactMesh"}
PARAMETERS = ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction")


def _euler(R: np.ndarray) -> str:
    return vec(Rotation.from_matrix(R).as_euler("XYZ"))


def control(el, ctrlrange) -> None:
    """An actuator's min/max_control (None: OpenSim's unlimited default, written as such)."""
    lo, hi = ctrlrange if ctrlrange is not None else (-math.inf, math.inf)
    sub(el, "min_control", "-Inf" if lo == -math.inf else num(lo))
    sub(el, "max_control", "Inf" if hi == math.inf else num(hi))


def contact(m, forceset, model: Model, body_path, geometry_objects=None) -> None:
    """The contact geometries into `geometry_objects` (the ContactGeometrySet's objects, made here if
    None) and one force per contact force the pairs came from."""
    if not model.contact_pairs and not model.contact_geoms:
        return
    if geometry_objects is None:
        geometry_objects = sub(sub(m, "ContactGeometrySet", name="contactgeometryset"), "objects")
    for g in model.contact_geoms.values():
        el = sub(geometry_objects, KINDS[g.kind], name=g.name)
        sub(el, "socket_frame", body_path(g.body))
        sub(el, "location", vec(g.position))
        R = g.rotation @ _HALFSPACE.T if g.kind == "halfspace" else g.rotation
        sub(el, "orientation", _euler(R))
        if g.kind == "sphere":
            sub(el, "radius", num(g.size[0]))
        elif g.kind == "ellipsoid":
            sub(el, "radii", vec(g.size))
        elif g.kind == "mesh":
            sub(el, "filename", f"meshes/contact_{g.name}.stl")  # backends.geometry writes it there
    forces: dict[str, dict] = {}
    for p in model.contact_pairs:
        if not p.opensim:
            continue
        f = forces.setdefault(p.opensim["name"], {"stated": p.opensim, "geoms": []})
        for g in (p.geom1, p.geom2):
            if g not in f["geoms"]:
                f["geoms"].append(g)
    for name, f in forces.items():
        stated, kind = f["stated"], f["stated"]["force"]
        el = sub(forceset, kind, name=name)
        props = stated.get("properties", {})
        if kind == "SmoothSphereHalfSpaceForce":
            sphere, half = f["geoms"][:2] if model.contact_geoms[f["geoms"][0]].kind != "halfspace" \
                else f["geoms"][1::-1]
            sub(el, "socket_sphere", f"/contactgeometryset/{sphere}")
            sub(el, "socket_half_space", f"/contactgeometryset/{half}")
            for k, v in props.items():
                sub(el, k, num(v))
            continue
        sets = sub(el, f"{kind}{SCOPE}ContactParametersSet", name="contact_parameters")
        objs = sub(sets, "objects")
        # one parameter set per geometry: Simbody combines a pair's two sets as when they were read
        for g in f["geoms"]:
            ps = sub(objs, f"{kind}{SCOPE}ContactParameters")
            sub(ps, "geometry", g)
            for k in PARAMETERS:
                if k in stated["geometry"].get(g, {}):
                    sub(ps, k, num(stated["geometry"][g][k]))
        for k, v in props.items():
            sub(el, k, num(v))


def actuators(forceset, model: Model) -> None:
    for mo in model.motors:
        if mo.dof is not None:
            el = sub(forceset, "CoordinateActuator", name=mo.name)
            sub(el, "coordinate", mo.dof)
            sub(el, "optimal_force", num(mo.gear[0]))
        elif np.any(mo.gear[:3]):
            force = np.asarray(mo.gear[:3], float)
            el = sub(forceset, "PointActuator", name=mo.name)
            sub(el, "body", mo.body)
            sub(el, "point", vec(mo.point))
            sub(el, "point_is_global", "false")
            sub(el, "direction", vec(force / np.linalg.norm(force)))
            sub(el, "force_is_global", "true" if mo.ref_body is not None else "false")
            sub(el, "optimal_force", num(np.linalg.norm(force)))
        else:
            torque = np.asarray(mo.gear[3:], float)
            el = sub(forceset, "TorqueActuator", name=mo.name)
            sub(el, "bodyA", mo.ref_body or mo.body)  # the reader's bodyA: the torque's frame
            sub(el, "bodyB", mo.body)
            sub(el, "torque_is_global", "false")
            sub(el, "axis", vec(-torque / np.linalg.norm(torque)))
            sub(el, "optimal_force", num(np.linalg.norm(torque)))
        control(el, mo.ctrlrange)


def springs(forceset, model: Model) -> None:
    for dof, s in model.dof_springs.items():
        el = sub(forceset, "SpringGeneralizedForce", name=f"{dof}_passive")
        sub(el, "coordinate", dof)
        sub(el, "stiffness", num(s.stiffness))
        sub(el, "rest_length", num(s.springref))
        sub(el, "viscosity", num(s.damping))


def constraints(objects, model: Model, body_path) -> None:
    """The equalities into the ConstraintSet's `objects`."""
    for e in model.equalities:
        if e.kind == "weld":
            el = sub(objects, "WeldConstraint", name=e.name)
            frames = sub(el, "frames")
            for k, (b, p, R) in enumerate(((e.body1, e.point1, e.rotation1), (e.body2, e.point2, e.rotation2)), 1):
                fr = sub(frames, "PhysicalOffsetFrame", name=f"{e.name}_frame{k}")
                sub(fr, "socket_parent", body_path(b))
                sub(fr, "translation", vec(p))
                sub(fr, "orientation", _euler(R))
            sub(el, "socket_frame1", f"{e.name}_frame1")
            sub(el, "socket_frame2", f"{e.name}_frame2")
            continue
        el = sub(objects, "PointConstraint" if e.kind == "connect" else "ConstantDistanceConstraint", name=e.name)
        sub(el, "socket_body_1", body_path(e.body1))
        sub(el, "socket_body_2", body_path(e.body2))
        sub(el, "location_body_1", vec(e.point1))
        sub(el, "location_body_2", vec(e.point2))
        if e.kind == "distance":
            sub(el, "constant_distance", num(e.length))
