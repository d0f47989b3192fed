"""OpenSim 4 back end: a Body per bone, a CustomJoint per bone joint (its SpatialTransform rotations
are body-fixed, applied in order, which is the DoF order of the IR), a WeldJoint per fixed joint, a
FreeJoint (or WeldJoint) for the root, and a CoordinateLimitForce per coordinate for the
ligament-like limits (the OpenSim mechanism the paper names, §II-B3).

OpenSim refuses a CustomJoint whose rotation axes are collinear, and the released mouse has such a
pair (ankle inversion and adduction both about y). Such a joint is split where the axes become
dependent, through a massless interim body named as in the paper's SDF."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core import muscle as hill
from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import axis_inertias
from mbuild.core.model import Dof, Model, PathWrap, is_world
from mbuild.core.placement import lowest_sphere_point
from mbuild.backends import osim_forces
from mbuild.backends.xmlfmt import INTERIM_INERTIA, INTERIM_MASS, interim_name, num, sub, vec, write

FREE_COORDS = ("rx", "ry", "rz", "tx", "ty", "tz")


def segments(dofs: list[Dof]) -> list[list[int]]:
    """Split DoF indices into runs whose axes are linearly independent (at most three each)."""
    runs, cur = [], []
    for i, d in enumerate(dofs):
        axes = [dofs[k].axis for k in cur] + [d.axis]
        if len(cur) == 3 or np.linalg.matrix_rank(np.array(axes), tol=1e-9) < len(axes):
            runs.append(cur)
            cur = []
        cur.append(i)
    runs.append(cur)
    return runs


def _complete(axes: list[np.ndarray]) -> list[np.ndarray]:
    """Unit axes that extend `axes` to three independent ones (for unused rotation slots)."""
    out = [np.asarray(a, float) for a in axes]
    for e in np.eye(3):
        if len(out) == 3:
            break
        if np.linalg.matrix_rank(np.array(out + [e]), tol=1e-9) == len(out) + 1:
            out.append(e)
    return out


def _body(bodyset, name, mass, com, inertia, mesh_file=None, scale=1.0):
    b = sub(bodyset, "Body", name=name)
    sub(b, "mass", num(mass))
    sub(b, "mass_center", vec(com))
    I = np.asarray(inertia)
    sub(b, "inertia", vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))
    if mesh_file:
        geo = sub(sub(b, "attached_geometry"), "Mesh", name=f"{name}_geom")
        sub(geo, "mesh_file", mesh_file)
        sub(geo, "scale_factors", vec([scale] * 3))
    return b


def _frames(joint, parent_path, child_path, translation, orientation, child_t=None, child_o=None):
    frames = sub(joint, "frames")
    child_t = np.zeros(3) if child_t is None else child_t
    child_o = np.zeros(3) if child_o is None else child_o
    for suffix, path, t, o in (("parent", parent_path, translation, orientation),
                               ("child", child_path, child_t, child_o)):
        f = sub(frames, "PhysicalOffsetFrame", name=f"{joint.get('name')}_{suffix}_offset")
        sub(f, "socket_parent", path)
        sub(f, "translation", vec(t))
        sub(f, "orientation", vec(o))
    sub_first = joint.find("frames")
    joint.insert(0, etree.Element("socket_child_frame"))
    joint.insert(0, etree.Element("socket_parent_frame"))
    joint[0].text = f"{joint.get('name')}_parent_offset"
    joint[1].text = f"{joint.get('name')}_child_offset"
    return sub_first


def _coordinate(coords, name, lower, upper, default=0.0):
    c = sub(coords, "Coordinate", name=name)
    sub(c, "default_value", num(default))
    sub(c, "range", f"{num(lower)} {num(upper)}")
    sub(c, "clamped", "false")
    sub(c, "locked", "false")
    return c


def _custom_joint(jointset, name, parent_path, child_path, translation, orientation, dofs, defaults=None,
                  child=None):
    """A CustomJoint: the IR's slides in the translation slots (OpenSim translates first, in the
    parent offset frame, as the IR's leading slides do), its hinges in the rotation slots."""
    j = sub(jointset, "CustomJoint", name=name)
    coords = sub(j, "coordinates")
    for d in dofs:
        _coordinate(coords, d.name, d.lower, d.upper, (defaults or {}).get(d.name, 0.0))
    _frames(j, parent_path, child_path, translation, orientation, *(child or ()))
    st = sub(j, "SpatialTransform")
    hinges = [d for d in dofs if d.kind != "slide"]
    slides = [d for d in dofs if d.kind == "slide"]
    for prefix, group in (("rotation", hinges), ("translation", slides)):
        axes = _complete([d.axis for d in group]) if group else list(np.eye(3))
        for k in range(3):
            ta = sub(st, "TransformAxis", name=f"{prefix}{k + 1}")
            if k < len(group):
                sub(ta, "coordinates", group[k].name)
                sub(ta, "axis", vec(axes[k]))
                sub(sub(ta, "LinearFunction"), "coefficients", "1 0")
            else:
                sub(ta, "coordinates", "")
                sub(ta, "axis", vec(axes[k]))
                sub(sub(ta, "Constant"), "value", "0")
    return j


def _runs(dofs: list[Dof]) -> list[list[int]]:
    """Joints a DoF list is split into: the leading slides (at most three, independent) go with the
    first run of rotations; a slide after a rotation cannot be said in one CustomJoint."""
    n = 0
    while n < len(dofs) and dofs[n].kind == "slide":
        n += 1
    if any(d.kind == "slide" for d in dofs[n:]) or n > 3 or (
            n and np.linalg.matrix_rank(np.array([d.axis for d in dofs[:n]]), tol=1e-9) < n):
        raise MbuildError("a slide after a rotation (or dependent slides) cannot be written as an OpenSim "
                          "CustomJoint", key=", ".join(d.name for d in dofs))
    if n == len(dofs):
        return [list(range(n))]
    runs = [[n + i for i in r] for r in segments(dofs[n:])]
    runs[0] = list(range(n)) + runs[0]
    return runs


def _couplings(m, model: Model):
    """The IR's couplings as CoordinateCouplerConstraints (a PolynomialFunction of the driver); a
    held DoF is a locked coordinate at the held value instead (see export). Returns the
    ConstraintSet's objects (None: no set written)."""
    driven = [c for c in model.couplings.values() if c.driver is not None]
    if not driven:
        return None
    objs = sub(sub(m, "ConstraintSet", name="constraintset"), "objects")
    for c in driven:
        el = sub(objs, "CoordinateCouplerConstraint", name=f"{c.dof}_coupling")
        sub(el, "isEnforced", "true")
        fn = sub(sub(el, "coupled_coordinates_function"), "PolynomialFunction")
        sub(fn, "coefficients", vec(list(reversed(list(c.coefs)))))  # OpenSim: highest degree first
        sub(el, "independent_coordinate_names", c.driver)
        sub(el, "dependent_coordinate_name", c.dof)
        sub(el, "scale_factor", "1")
    return objs


# OpenSim options read from the recipe's `simulation.opensim` (each value is documented there); these
# defaults apply when the recipe leaves one out
DEFAULTS = {
    "start_clearance": 0.002,  # m between the lowest contact sphere and the floor in the default state
    "coordinate_damping": 0.0,  # N m s/rad, a SpringGeneralizedForce (viscosity only) per coordinate
    "min_inertia": 0.0,  # kg m^2, floor on each bone's principal moments (0: none)
    "contact": {"stiffness": 1e6, "dissipation": 2.0, "static_friction": 0.8, "dynamic_friction": 0.6,
                "viscous_friction": 0.5, "transition_velocity": 0.05, "hertz_smoothing": 300.0,
                "hunt_crossley_smoothing": 50.0},
    "integrator": {"method": "RungeKuttaMerson", "accuracy": 1e-3, "min_step": 1e-8, "max_step": 1e-3},
    "y_up_variant": False,  # also write <name>-yup.osim (Y_UP: OpenSim's y-up, x-forward convention)
}
SETTINGS_TAG = "mbuild-simulation:"


def settings(model: Model) -> dict:
    """`simulation.opensim` over DEFAULTS (nested dicts merged), plus the shared `activation`."""
    given = (model.simulation or {}).get("opensim", {}) or {}
    out = {k: ({**v, **given.get(k, {})} if isinstance(v, dict) else given.get(k, v)) for k, v in DEFAULTS.items()}
    out["activation"] = float((model.simulation or {}).get("activation", 0.01))
    return out


SETUP_SUFFIX = "_setup_forward.xml"
Y_UP_SUFFIX = "-yup.osim"


def setup_file(path: Path) -> Path:
    """The forward-simulation setup file written beside the .osim at `path` (OpenSim's ForwardTool)."""
    return Path(path).with_name(f"{Path(path).stem}{SETUP_SUFFIX}")


def y_up_file(path: Path) -> Path:
    """The y-up variant of the .osim at `path` (simulation.opensim.y_up_variant)."""
    return Path(path).with_name(f"{Path(path).stem}{Y_UP_SUFFIX}")


def is_companion(path: Path) -> bool:
    """A file the OpenSim back end writes beside a model that is not the model itself (a setup file,
    the y-up variant): what a search for a folder's .xml or .osim model passes over."""
    return Path(path).name.endswith((SETUP_SUFFIX, Y_UP_SUFFIX))


def read_settings(path: Path) -> dict:
    """The settings export() recorded for the .osim at `path` (what mbuild.apps.simulate reads): from
    the setup file beside it, whose ForwardTool values (step sizes, tolerance) win over the recorded
    ones, so an edited setup file is what runs; else from the .osim's leading comment (a conversion,
    or a build of an older mbuild)."""
    setup = setup_file(path)
    node = None
    if setup.is_file():
        root = etree.parse(str(setup)).getroot()
        tool = root.find("ForwardTool")
        node = root.getprevious()
    else:
        tool = None
        node = etree.parse(str(path)).getroot().getprevious()
    out = {}
    while node is not None:
        if isinstance(node, etree._Comment) and SETTINGS_TAG in (node.text or ""):
            out = json.loads(node.text.split(SETTINGS_TAG, 1)[1])
            break
        node = node.getprevious()
    if tool is not None:
        integ = dict(out.get("integrator", {}))
        for key, tag in FORWARD_TOOL.items():
            el = tool.find(tag)
            if el is not None and el.text:
                integ[key] = float(el.text)
        out["integrator"] = integ
    return out


# the integrator settings as ForwardTool properties (its method is RungeKuttaMerson, mbuild's default)
FORWARD_TOOL = {"max_step": "maximum_integrator_step_size", "min_step": "minimum_integrator_step_size",
                "accuracy": "integrator_error_tolerance"}


def write_setup(model: Model, path: Path, final_time: float = 1.0) -> Path:
    """OpenSim's forward-simulation setup for the .osim at `path`, beside it (setup_file): a ForwardTool
    with the recipe's integrator settings, loadable as opensim.ForwardTool(setup) and run from its
    folder; the rest of `simulation.opensim` (what mbuild simulate also reads) in its leading comment.
    Nothing of this is in the .osim, so re-saving the model in OpenSim loses none of it."""
    opts = settings(model)
    spheres = list(model.contacts) if model.floating else []
    doc = etree.Element("OpenSimDocument", Version=OSIM_VERSION)
    tool = sub(doc, "ForwardTool", name=model.name)
    sub(tool, "model_file", Path(path).name)
    sub(tool, "results_directory", f"{model.name}_forward")
    sub(tool, "initial_time", "0")
    sub(tool, "final_time", num(final_time))
    for key, tag in FORWARD_TOOL.items():
        sub(tool, tag, num(float(opts["integrator"][key])))
    recorded = {**opts, "spheres": [b for b, _, _ in spheres]}
    setup = setup_file(path)
    write(doc, setup, comment=f"generated by mbuild from recipe '{model.name}' for {Path(path).name}\n"
                              f"{SETTINGS_TAG} {json.dumps(recorded)}")
    return setup


def _min_inertia(I: np.ndarray, floor: float) -> np.ndarray:
    """I with each principal moment raised to at least `floor` (same principal axes)."""
    if floor <= 0:
        return I
    w, V = np.linalg.eigh(np.asarray(I, float))
    return (V * np.maximum(w, floor)) @ V.T


def limit_damping(model: Model, min_inertia: float) -> dict[str, float]:
    """The recipe's limit damping B per coordinate, but never above critical damping 2 sqrt(K I) on the
    DoF's own inertia I (all it moves, about its axis, at rest; at least the inertia floor): on a
    digit B = 3e-4 would decay in microseconds, and the explicit integrator's step with it."""
    if not any(b.inertial is not None for b in model.bodies.values()):
        return {d.name: model.limits.damping for d in model.dofs()}
    inertias = axis_inertias(model, model.pose_vector(model.poses.get("rest", {})))
    K, B = model.limits.stiffness, model.limits.damping
    return {n: min(B, 2.0 * math.sqrt(K * max(I, min_inertia))) for n, I in inertias.items()}


# OpenSim 4.6's document version (opensim==4.6 is pinned): a file at an older version makes every
# load print "Updating Model file from 40000 to latest format" and convert it; nothing this writer
# writes differs between the two (the same file loads to the same model at either version)
OSIM_VERSION = "40600"


# OpenSim's convention, y up, x forward, z to the right, from mbuild's (z up, +y rostral, x to the
# right): mbuild's x -> z, y -> x, z -> y (a rotation, det +1)
Y_UP = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def export(model: Model, path: Path, mesh_dir: str = "meshes", setup: bool = False, up: str = "z") -> None:
    """The .osim at `path`. With `setup`, the simulation settings go to the setup file beside it
    (write_setup) instead of the .osim's leading comment. With up="y" the model is turned into
    OpenSim's y-up convention (Y_UP): gravity, the ground frame of the root's joint and the floor turn;
    every body, joint and coordinate is the same (the free joint's coordinates stay in mbuild's axes,
    in the turned frame)."""
    opts = settings(model)
    if up not in ("z", "y"):
        raise MbuildError(f"up axis {up!r}: expected 'z' or 'y'")
    turn = Y_UP if up == "y" else np.eye(3)
    if up == "y" and is_world(model):
        raise MbuildError("a y-up variant needs a model whose root joins the ground (not a reference model's ground)")
    # the massless links that split a joint get the inertia floor too: at the ankle, whose inversion
    # and adduction share an axis, their difference moves the interim link alone
    interim_inertia = max(INTERIM_INERTIA, float(opts["min_inertia"]))
    rest = model.poses.get("rest", {})
    spheres = list(model.contacts) if model.floating else []
    doc = etree.Element("OpenSimDocument", Version=OSIM_VERSION)
    m = sub(doc, "Model", name=model.name)
    gravity = np.array([0.0, 0.0, -9.81]) if model.gravity is None else np.asarray(model.gravity, float)
    sub(m, "gravity", vec(turn @ gravity))
    sub(m, "length_units", "meters")
    sub(m, "force_units", "N")
    bodyset = sub(sub(m, "BodySet", name="bodyset"), "objects")
    jointset = sub(sub(m, "JointSet", name="jointset"), "objects")
    forceset = sub(sub(m, "ForceSet", name="forceset"), "objects")

    world = is_world(model)  # a reference model's ground is OpenSim's ground again

    def body_path(n):
        return "/ground" if world and n == model.root else f"/bodyset/{n}"

    for name in model.order():
        b = model.bodies[name]
        if world and name == model.root:
            continue
        if b.inertial is not None:
            _body(bodyset, name, b.inertial.mass, b.inertial.com,
                  _min_inertia(b.inertial.inertia, float(opts["min_inertia"])),
                  f"{mesh_dir}/{b.mesh.filename}" if b.mesh else None, b.mesh.scale if b.mesh else 1.0)
        else:
            _body(bodyset, name, INTERIM_MASS, np.zeros(3), np.eye(3) * interim_inertia)
        if name == model.root:
            if model.floating:
                j = sub(jointset, "FreeJoint", name=f"{name}_free")
                coords = sub(j, "coordinates")
                # start above the floor: the lowest sphere `start_clearance` above z = 0
                height = (float(opts["start_clearance"]) - lowest_sphere_point(model, spheres)) if spheres else 0.0
                for c in FREE_COORDS:
                    big = math.pi if c.startswith("r") else 1.0
                    _coordinate(coords, f"{name}_{c}", -big, big, height if c == "tz" else 0.0)
            else:
                j = sub(jointset, "WeldJoint", name=f"{name}_fixed")
            ground_o = Rotation.from_matrix(turn).as_euler("XYZ") if up == "y" else np.zeros(3)
            _frames(j, "/ground", body_path(name), np.zeros(3), ground_o)
            continue
        joint = model.joints[name]
        orientation = Rotation.from_matrix(joint.rotation).as_euler("XYZ")
        child = None
        if np.any(joint.child_position) or not np.array_equal(joint.child_rotation, np.eye(3)):
            child = (joint.child_position, Rotation.from_matrix(joint.child_rotation).as_euler("XYZ"))
        if joint.fixed:
            j = sub(jointset, "WeldJoint", name=joint.name)
            _frames(j, body_path(joint.parent), body_path(name), joint.position, orientation, *(child or ()))
            continue
        offset = child
        runs = _runs(joint.dofs) if model.couplings or any(d.kind == "slide" for d in joint.dofs) \
            else segments(joint.dofs)
        parent = joint.parent
        for r, run in enumerate(runs):
            last = r == len(runs) - 1
            child = name if last else interim_name(name, run[-1])
            if not last:
                _body(bodyset, child, INTERIM_MASS, np.zeros(3), np.eye(3) * interim_inertia)
            jname = joint.name if len(runs) == 1 else f"{joint.name}_{r}"
            cj = _custom_joint(jointset, jname, body_path(parent), body_path(child),
                               joint.position if r == 0 else np.zeros(3),
                               orientation if r == 0 else np.zeros(3), [joint.dofs[k] for k in run], rest,
                               child=offset if last else None)
            for c in cj.iterfind("coordinates/Coordinate"):
                held = model.couplings.get(c.get("name"))
                if held is not None and held.driver is None:
                    c.find("default_value").text = num(held.coefs[0])
                    c.find("locked").text = "true"
            parent = child
    if model.wrap_objects:
        _wrap_objects(m, bodyset, model, world)
    if model.visual_shapes:
        _visual_shapes(m, bodyset, model, world, body_path)
    deg = math.pi / 180.0
    lim = model.limits
    damping = limit_damping(model, float(opts["min_inertia"]))
    # a reference model without limit springs gets none (its own limits are its coordinates' ranges)
    for d in (model.dofs() if lim.stiffness > 0 else []):
        f = sub(forceset, "CoordinateLimitForce", name=f"{d.name}_limit")
        sub(f, "coordinate", d.name)
        # OpenSim wants these per degree
        sub(f, "upper_stiffness", num(lim.stiffness * deg))
        sub(f, "upper_limit", num(math.degrees(d.upper)))
        sub(f, "lower_stiffness", num(lim.stiffness * deg))
        sub(f, "lower_limit", num(math.degrees(d.lower)))
        sub(f, "damping", num(damping[d.name] * deg))
        sub(f, "transition", num(math.degrees(lim.transition)))
        sub(f, "compute_dissipation_energy", "false")
    damping = float(opts["coordinate_damping"])
    for d in model.dofs():
        if d.name in model.springs:
            # a trunk spring (stages.springs): tau = -K (q - ref) - B qdot, as MuJoCo's joint
            # stiffness / springref / damping
            K, B, ref = model.springs[d.name]
            # simulation.opensim.spring_max_viscosity (not among DEFAULTS: files without trunk springs
            # record no such setting)
            cap = ((model.simulation or {}).get("opensim") or {}).get("spring_max_viscosity")
            f = sub(forceset, "SpringGeneralizedForce", name=f"{d.name}_spring")
            sub(f, "coordinate", d.name)
            sub(f, "stiffness", num(K))
            sub(f, "rest_length", num(ref))
            sub(f, "viscosity", num(max(B if cap is None else min(B, float(cap)), damping)))
        elif damping > 0:
            # OpenSim has no joint damping: a spring of zero stiffness with viscosity only
            f = sub(forceset, "SpringGeneralizedForce", name=f"{d.name}_damping")
            sub(f, "coordinate", d.name)
            sub(f, "stiffness", "0")
            sub(f, "rest_length", "0")
            sub(f, "viscosity", num(damping))
    geometry = _contacts(m, forceset, spheres, opts["contact"], turn) if spheres else None
    # a converted model's contact, actuators, passive springs and constraints (backends.osim_forces)
    osim_forces.contact(m, forceset, model, body_path, geometry)
    osim_forces.actuators(forceset, model)
    osim_forces.springs(forceset, model)
    for mu in model.muscles.values():
        _muscle(forceset, mu, opts["activation"], body_path)
    constraints = _couplings(m, model)
    if model.equalities:
        if constraints is None:
            constraints = sub(sub(m, "ConstraintSet", name="constraintset"), "objects")
        osim_forces.constraints(constraints, model, body_path)
    if setup:
        write(doc, path, comment=f"generated by mbuild from recipe '{model.name}'; do not edit; "
                                 f"simulation settings: {setup_file(path).name}")
        write_setup(model, path)
        return
    recorded = {**opts, "spheres": [b for b, _, _ in spheres]}
    write(doc, path, comment=f"generated by mbuild from recipe '{model.name}'; do not edit\n"
                             f"{SETTINGS_TAG} {json.dumps(recorded)}")


def _contacts(m, forceset, spheres, c: dict, turn: np.ndarray = np.eye(3)) -> None:
    """A z-up ContactHalfSpace on the ground (OpenSim's half-space normal is its frame's -x axis: a
    +90 degree rotation about y takes -x to +z; `turn` then turns mbuild's up into the ground's) and
    a SmoothSphereHalfSpaceForce per paw sphere."""
    geometry = sub(m, "ContactGeometrySet", name="contactgeometryset")
    objs = sub(geometry, "objects")
    floor = sub(objs, "ContactHalfSpace", name="floor")
    sub(floor, "socket_frame", "/ground")
    sub(floor, "location", "0 0 0")
    if np.array_equal(turn, np.eye(3)):
        sub(floor, "orientation", vec([0.0, math.pi / 2, 0.0]))
    else:
        floor_R = turn @ Rotation.from_euler("XYZ", [0.0, math.pi / 2, 0.0]).as_matrix()
        sub(floor, "orientation", vec(Rotation.from_matrix(floor_R).as_euler("XYZ")))
    for body, centre, radius in spheres:
        s = sub(objs, "ContactSphere", name=f"{body}_contact")
        sub(s, "socket_frame", f"/bodyset/{body}")
        sub(s, "location", vec(centre))
        sub(s, "orientation", "0 0 0")
        sub(s, "radius", num(radius))
    for body, _, _ in spheres:
        f = sub(forceset, "SmoothSphereHalfSpaceForce", name=f"{body}_floor")
        sub(f, "socket_sphere", f"/contactgeometryset/{body}_contact")
        sub(f, "socket_half_space", "/contactgeometryset/floor")
        for k in ("stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
                  "transition_velocity", "hertz_smoothing", "hunt_crossley_smoothing"):
            sub(f, k, num(float(c[k])))
        sub(f, "constant_contact_force", "1e-5")
    return objs


# OpenSim's size properties of each wrap object kind, in the order of WrapObject.dimensions
WRAP_DIMENSIONS = {"WrapSphere": ("radius",), "WrapCylinder": ("radius", "length"),
                   "WrapEllipsoid": ("dimensions",), "WrapTorus": ("inner_radius", "outer_radius")}


def _wrap_objects(m, bodyset, model: Model, world: bool) -> None:
    """Each body's WrapObjectSet, as the IR holds it (a body frame pose, quadrant and size); those on
    a reference model's ground in the WrapObjectSet of OpenSim's Ground."""
    by_body: dict[str, list] = {}
    for w in model.wrap_objects.values():
        by_body.setdefault(w.body, []).append(w)
    hosts = list(bodyset)
    if world and model.root in by_body:
        ground = etree.Element("Ground", name="ground")
        m.insert(m.index(bodyset.getparent()), ground)
        hosts.insert(0, ground)
        by_body["ground"] = by_body.pop(model.root)
    for b in hosts:
        if b.get("name") not in by_body:
            continue
        objs = sub(sub(b, "WrapObjectSet", name="wrapobjectset"), "objects")
        for w in by_body[b.get("name")]:
            el = sub(objs, w.kind, name=w.name)
            sub(el, "xyz_body_rotation", vec(Rotation.from_matrix(w.rotation).as_euler("XYZ")))
            sub(el, "translation", vec(w.position))
            sub(el, "active", "true")
            sub(el, "quadrant", w.quadrant)
            props = WRAP_DIMENSIONS[w.kind]
            if len(props) == 1 and w.kind == "WrapEllipsoid":
                sub(el, "dimensions", vec(w.dimensions))
            else:
                for prop, value in zip(props, np.ravel(w.dimensions)):
                    sub(el, prop, num(value))


# the IR's display shapes as OpenSim's Geometry (a cylinder about y: the IR's is about z)
SHAPE_GEOMETRY = {"box": "Brick", "cylinder": "Cylinder", "sphere": "Sphere", "ellipsoid": "Ellipsoid"}
Y_ONTO_Z = Rotation.from_rotvec([math.pi / 2, 0.0, 0.0]).as_matrix()


def _visual_shapes(m, bodyset, model: Model, world: bool, body_path) -> None:
    """Each display shape on a PhysicalOffsetFrame of its body (OpenSim's Geometry has no pose of
    its own), those on a reference model's ground on OpenSim's Ground."""
    hosts = {b.get("name"): b for b in bodyset}
    if world and any(v.body == model.root for v in model.visual_shapes):
        ground = m.find("Ground")
        if ground is None:
            ground = etree.Element("Ground", name="ground")
            m.insert(m.index(bodyset.getparent()), ground)
        hosts[model.root] = ground
    for v in model.visual_shapes:
        host = hosts.get(v.body)
        if host is None:
            continue
        comps = host.find("components")
        if comps is None:
            comps = etree.Element("components")
            host.insert(0, comps)
        f = sub(comps, "PhysicalOffsetFrame", name=f"{v.name}_frame")
        kind = SHAPE_GEOMETRY[v.kind]
        g = sub(sub(f, "attached_geometry"), kind, name=v.name)
        app = sub(g, "Appearance")
        sub(app, "opacity", num(v.rgba[3]))
        sub(app, "color", vec(v.rgba[:3]))
        if kind == "Brick":
            sub(g, "half_lengths", vec(v.size))
        elif kind == "Cylinder":
            sub(g, "radius", num(v.size[0]))
            sub(g, "half_height", num(v.size[1]))
        elif kind == "Sphere":
            sub(g, "radius", num(v.size[0]))
        else:
            sub(g, "radii", vec(v.size))
        R = v.rotation @ Y_ONTO_Z if kind == "Cylinder" else v.rotation
        sub(f, "socket_parent", body_path(v.body))
        sub(f, "translation", vec(v.position))
        sub(f, "orientation", vec(Rotation.from_matrix(R).as_euler("XYZ")))


def _path_wraps(path, m) -> None:
    """The muscle's PathWrapSet: its wrap objects in path order, with their method and point range."""
    objs = sub(sub(path, "PathWrapSet"), "objects")
    for k, name in enumerate(m.wraps):
        pw = m.path_wraps.get(name, PathWrap())
        el = sub(objs, "PathWrap", name=f"{m.name}_wrap{k}")
        sub(el, "wrap_object", name)
        sub(el, "method", pw.method)
        sub(el, "range", f"{int(pw.range[0])} {int(pw.range[1])}")


def _muscle(forceset, m, activation: float = 0.01, body_path=lambda n: f"/bodyset/{n}") -> None:
    """DeGrooteFregly2016Muscle with a rigid tendon: De Groote's curves, as the paper's. Its f_v and
    f_PE are OpenSim's re-fits of the published constants (see mbuild.core.muscle.OPENSIM_CURVES); the
    tendon strain is chosen so that OpenSim's k_T = log(6) / strain equals Table 3's 35."""
    if not m.hill:
        _path_actuator(forceset, m, body_path)
        return
    el = sub(forceset, "DeGrooteFregly2016Muscle", name=m.name)
    sub(el, "appliesForce", "true")
    _geometry_path(el, m, body_path)
    sub(el, "max_isometric_force", num(m.f_max))
    sub(el, "optimal_fiber_length", num(m.l_opt))
    sub(el, "tendon_slack_length", num(m.l_slack))
    sub(el, "pennation_angle_at_optimal", num(m.pennation))
    sub(el, "max_contraction_velocity", num(m.v_max / m.l_opt))
    sub(el, "ignore_tendon_compliance", "true")
    tau_act, tau_deact = m.timeconst or (hill.TAU_ACT, hill.TAU_ACT)
    sub(el, "activation_time_constant", num(tau_act))
    sub(el, "deactivation_time_constant", num(tau_deact))
    sub(el, "passive_fiber_strain_at_one_norm_force", num(hill.EPS0))
    sub(el, "tendon_strain_at_one_norm_force", num(math.log(6.0) / hill.K_T))
    sub(el, "fiber_damping", num(hill.BETA))
    sub(el, "default_activation", num(activation))


def _geometry_path(el, m, body_path) -> None:
    path = sub(el, "GeometryPath", name="path")
    points = sub(sub(path, "PathPointSet"), "objects")
    for i, w in enumerate(m.waypoints):
        pp = sub(points, "PathPoint", name=f"{m.name}_p{i}")
        sub(pp, "socket_parent_frame", body_path(w.body))
        sub(pp, "location", vec(w.point))
    if m.wraps:
        _path_wraps(path, m)


def _path_actuator(forceset, m, body_path) -> None:
    """A path actuator as it was read: OpenSim's PathActuator (tension = control x optimal force)."""
    el = sub(forceset, "PathActuator", name=m.name)
    sub(el, "appliesForce", "true")
    osim_forces.control(el, m.ctrlrange)
    _geometry_path(el, m, body_path)
    sub(el, "optimal_force", num(m.f_max))
