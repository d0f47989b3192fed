"""An OpenSim model's contact, actuators, linear passive forces and body constraints read through
OpenSim's API into the IR, one function per element kind (the joints and muscles: `inputs.osim`).
Whatever is not converted is returned by element path, with the reason.

Contact: each ContactGeometry becomes an IR contact geometry on its base body (sphere, ellipsoid,
half-space, mesh), and each contact force declares its pairs (every two of its geometries on
different bodies, as Simbody's contact tracker pairs them). The force law becomes MuJoCo's contact
parameters by `contact_parameters`, with m = the model's moving mass shared equally by the pairs
that touch something unmoving (a floor; all pairs if none does):

  Hunt-Crossley (HuntCrossleyForce; SmoothSphereHalfSpaceForce, which mirrors it): Simbody's normal
    force F = (4/3) k^(3/2) sqrt(R) d^(3/2) (1 + 1.5 c v), with k = s1 k1^(2/3) (s1 = k2^(2/3) /
    (k1^(2/3) + k2^(2/3)), the two materials' stiffnesses), c = s1 c1 + s2 c2 (dissipation, s/m),
    R the effective radius (R1 R2 / (R1 + R2); a half-space has none), d the depth, v its rate.
  Elastic foundation (ElasticFoundationForce): pressure k d per unit area of the mesh's layer (the
    other surface rigid: k, c the mesh's), which over a round mesh's contact disc gives
    F = pi k R d^2 (1 + 1.5 c v), R the mesh's mean half extent.

MuJoCo's contact is a linear spring-damper in acceleration units (solref in direct mode:
-stiffness, -damping, with the impedance held at solimp's dmin = dmax = 0.99, so the spring is
linear). The nonlinear law is matched on the impact it brakes: a mass m (the model's moving mass
shared by its contact pairs) arriving at the reference speed V (choices.contact_impact_speed):
  - the linear stiffness K gives the same peak force as the law's undamped impact (same energy):
    d_max from m V^2 / 2 = integral of F, F_peak = F(d_max), K = F_peak^2 / (m V^2);
  - the damping ratio z gives the same coefficient of restitution: Hunt and Crossley's
    e = 1 - (2/3) c V, and a damped linear spring's e = exp(-z pi / sqrt(1 - z^2));
  - solref = (-K/m, -2 z sqrt(K/m)) (MuJoCo scales both by the contact's own effective mass).
Friction: MuJoCo's Coulomb cone with mu = the dynamic friction coefficient (the slip value past
the transition velocity); Simbody's Stribeck rise to the static value and its viscous term have no
MuJoCo counterpart (named in the pair's `how`).

Actuators: CoordinateActuator -> a motor on the coordinate's DoF (gear = optimal force, control
range min/max control); TorqueActuator -> a torque between its two bodies about its axis (in
body A's frame, or ground's when bodyA is ground; OpenSim applies +T to body A and -T to body B, so
the torque on body B's site, relative to body A's, is -T); PointActuator -> a force at its point (in the
body's frame, or ground's), unless the point is stated in ground (it would slide over the body).
Passive: SpringGeneralizedForce -> the DoF's stiffness, springref and damping;
ExpressionBasedCoordinateForce -> the same where OpenSim's own evaluation of the expression is
linear in q and qdot (checked on a grid); BushingForce -> stiffness and damping of the DoFs of the
one joint between its frames where each DoF turns (slides) about one of the bushing's axes and the
bushing's frames coincide at a pose (its springref); anything else is named as unsupported.
Constraints: WeldConstraint -> weld, PointConstraint -> connect, ConstantDistanceConstraint ->
distance (a tendon held at its length), PointOnLineConstraint -> connect to a site on a massless
carrier body sliding along the line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mbuild.core import meshes
from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics
from mbuild.core.simtk import rotation, vec3
from mbuild.inputs import check
from mbuild.core.model import (Body, ContactGeom, ContactPair, Dof, DofSpring, Equality, Inertial, Joint, Model,
                               Motor)

CONTACT_GEOMETRY = {"ContactSphere": "sphere", "ContactHalfSpace": "halfspace", "ContactMesh": "mesh",
                    "ContactEllipsoid": "ellipsoid"}
CONTACT_FORCES = ("HuntCrossleyForce", "ElasticFoundationForce", "SmoothSphereHalfSpaceForce")
ACTUATORS = ("CoordinateActuator", "TorqueActuator", "PointActuator")
PASSIVE = ("SpringGeneralizedForce", "ExpressionBasedCoordinateForce", "BushingForce")
CONSTRAINTS = ("WeldConstraint", "PointConstraint", "PointOnLineConstraint", "ConstantDistanceConstraint")
# the impedance MuJoCo holds the contact at: constant (dmin = dmax) keeps the spring linear
CONTACT_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
TORSION, ROLL = 0.005, 0.0001
MAX_MESH_BYTES = check.MAX_BYTES  # the bound `build` puts on its inputs  # MuJoCo's own defaults (condim 3 uses neither)


def owned(opensim, osim, base: str) -> list:
    """Every component of OpenSim type `base` ("Force", "Constraint", "ContactGeometry", "Body",
    "Joint") the model holds: its set's (ForceSet, ConstraintSet, ContactGeometrySet, BodySet,
    JointSet) in their order, then those owned elsewhere in the component tree (a joint's or body's
    <components>, the model's), which OpenSim simulates as well (e.g. the CoordinateLimitForces of
    a joint, a constraint on a body, the Body and SliderJoint that Moco's test models list in the
    model's <components> rather than in its BodySet and JointSet)."""
    sets = {"Force": osim.getForceSet, "Constraint": osim.getConstraintSet,
            "ContactGeometry": osim.getContactGeometrySet, "Body": osim.getBodySet,
            "Joint": osim.getJointSet}
    kind = getattr(opensim, base)
    out = [kind.safeDownCast(x) for x in sets[base]()]
    seen = {x.getAbsolutePathString() for x in out}
    for c in osim.getComponentsList():
        x = kind.safeDownCast(c)
        if x is not None and x.getAbsolutePathString() not in seen:
            seen.add(x.getAbsolutePathString())
            out.append(x)
    return out


def path_forces(opensim, osim) -> dict:
    """The forces that pull along a path, by name: the muscles (getMuscles(), in its order), then
    the PathActuators that are no muscle (getMuscles() lists muscles only), wherever owned. Each has
    getLength(state), computeMomentArm(state, coordinate) and getGeometryPath()."""
    muscles = osim.getMuscles()
    out = {muscles.get(i).getName(): muscles.get(i) for i in range(muscles.getSize())}
    for f in owned(opensim, osim, "Force"):
        # the class itself: a subclass with dynamics of its own (McKibbenActuator) is not converted
        if f.getConcreteClassName() == "PathActuator" and f.getName() not in out:
            out[f.getName()] = opensim.PathActuator.safeDownCast(f)
    return out


def body_named(opensim, osim, name: str):
    """The model's Body `name`, in its BodySet or anywhere in its component tree (see `owned`)."""
    bs = osim.getBodySet()
    if bs.contains(name):
        return bs.get(name)
    found = next((b for b in owned(opensim, osim, "Body") if b.getName() == name), None)
    if found is None:
        raise KeyError(name)
    return found


def element(kind: str, name: str, *rest: str, group: str | None = None) -> str:
    """The path of a model element in the .osim document, for error messages; `group` names its set
    where the caller knows it (a force whose type name says nothing of it: Ligament)."""
    if group is None:
        sets = {"Joint": "JointSet", "Body": "BodySet", "Force": "ForceSet", "Constraint": "ConstraintSet"}
        group = next((v for k, v in sets.items() if kind.endswith(k) or kind == k), None)
        if kind.endswith("Muscle") or kind.endswith("Actuator"):
            group = "ForceSet"
        if kind in CONTACT_GEOMETRY:
            group = "ContactGeometrySet"
    base = f"/OpenSimDocument/Model/{group or kind}/objects/{kind}[@name='{name}']"
    return "/".join([base, *rest])


np3 = vec3  # the SimTK <-> numpy conversions: core.simtk


def frame(f) -> tuple[str, np.ndarray, np.ndarray]:
    """(base body name, R, p) of an OpenSim frame in its base frame."""
    X = f.findTransformInBaseFrame()
    return f.findBaseFrame().getName(), rotation(X.R()), vec3(X.p())


def double(opensim, obj, name: str) -> float:
    """A double property by name, at full precision (a property's toString keeps 6 digits)."""
    return float(opensim.PropertyHelper.getValueDouble(obj.getPropertyByName(name)))


def _props(opensim, obj) -> dict[str, str]:
    """An OpenSim object's properties as text (for the objects the Python bindings do not wrap, as
    HuntCrossleyForce::ContactParameters): a single double at full precision (OpenSim's toString
    keeps 6 significant digits: a stiffness of 1234567.8 read as 1234570), the rest as OpenSim
    prints them."""
    out = {}
    for i in range(obj.getNumProperties()):
        p = obj.getPropertyByIndex(i)
        if p.getTypeName() == "double" and p.size() == 1:
            out[p.getName()] = repr(double(opensim, obj, p.getName()))
        else:
            out[p.getName()] = p.toString().strip("()")
    return out


# ---- contact --------------------------------------------------------------------------------

def contact_geometry(opensim, osim, model: Model, search: list[Path]) -> list[str]:
    """Every ContactGeometry into the IR (a mesh looked for in `search`); returns what was left
    out (a mesh file not found)."""
    left = []
    for cg in owned(opensim, osim, "ContactGeometry"):
        kind = cg.getConcreteClassName()
        where = element(kind, cg.getName())
        if kind not in CONTACT_GEOMETRY:
            raise MbuildError(f"contact geometry {kind} is not supported; supported: "
                              f"{', '.join(CONTACT_GEOMETRY)}", key=where)
        base, R, p = frame(cg.getFrame())
        Ro = Rotation.from_euler("XYZ", np3(cg.get_orientation())).as_matrix()
        pos, rot = p + R @ np3(cg.get_location()), R @ Ro
        cast = getattr(opensim, kind).safeDownCast(cg)
        mesh = None
        if kind == "ContactSphere":
            size = np.array([cast.getRadius()])
        elif kind == "ContactEllipsoid":
            size = np3(cast.getRadii())
        elif kind == "ContactHalfSpace":
            # Simbody's half-space is x > 0 of its frame, its outward normal -x: turn -x onto +z
            rot = rot @ Rotation.from_rotvec([0.0, -math.pi / 2, 0.0]).as_matrix()
            size = np.zeros(0)
        else:
            mesh = next((d / cast.getFilename() for d in search if (d / cast.getFilename()).is_file()), None)
            if mesh is None:
                left.append(f"{where}: mesh file {cast.getFilename()} not found (looked in "
                            f"{', '.join(str(d) for d in search)})")
                continue
            if mesh.stat().st_size > MAX_MESH_BYTES:
                left.append(f"{where}: mesh file {mesh} is larger than {MAX_MESH_BYTES >> 20} MB")
                continue
            v = np.asarray(meshes.load(mesh).vertices, float)
            size = 0.5 * (v.max(axis=0) - v.min(axis=0))
        model.contact_geoms[cg.getName()] = ContactGeom(cg.getName(), base, CONTACT_GEOMETRY[kind], pos, rot,
                                                        np.asarray(size, float), mesh, where)
    return left


def _radius(g: ContactGeom) -> float:
    """The radius of curvature the contact laws use (a half-space: infinite; an ellipsoid: the
    geometric mean of its semi-axes, Simbody using the local curvatures; a mesh: the mean half
    extent of its bounding box, held in its size)."""
    if g.kind in ("sphere", "mesh"):
        return float(np.mean(g.size)) if g.size.size else float("inf")
    if g.kind == "ellipsoid":
        return float(np.prod(g.size) ** (1 / 3))
    return float("inf")


def effective_radius(a: ContactGeom, b: ContactGeom) -> float:
    ra, rb = _radius(a), _radius(b)
    if math.isinf(ra):
        return rb
    if math.isinf(rb):
        return ra
    return ra * rb / (ra + rb)


def contact_parameters(law: str, k: float, c: float, mu: float, radius: float, mass: float, speed: float):
    """(solref, solimp, the derived numbers) of one pair: module docstring."""
    if law == "hertz":
        C, n = (4.0 / 3.0) * k ** 1.5 * math.sqrt(radius), 1.5
    else:  # elastic foundation over a sphere's contact disc
        C, n = math.pi * k * radius, 2.0
    # undamped impact: m V^2 / 2 = C d^(n+1) / (n+1)
    d_max = ((n + 1) * mass * speed ** 2 / (2 * C)) ** (1 / (n + 1))
    f_peak = C * d_max ** n
    K = f_peak ** 2 / (mass * speed ** 2)
    e = min(max(1.0 - (2.0 / 3.0) * c * speed, 1e-3), 1.0 - 1e-9)
    z = -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)
    omega = math.sqrt(K / mass)
    solref = (-K / mass, -2.0 * z * omega)
    how = {"law": law, "mass_kg": mass, "impact_speed": speed, "effective_radius_m": radius,
           "peak_depth_m": d_max, "peak_force_N": f_peak, "linear_stiffness_N_per_m": K, "restitution": e,
           "damping_ratio": z, "period_s": 2 * math.pi / omega, "friction": mu}
    return solref, CONTACT_SOLIMP, how


def _fixed_to_ground(model: Model, body: str) -> bool:
    """A body that no free DoF moves (a platform on a locked joint)."""
    for b in model.ancestors(body)[:-1]:
        for d in model.joints[b].dofs:
            if model.independent(d.name) is not None:
                return False
    return True


def _scalars(opensim, f) -> dict[str, float]:
    """A force's own double properties at full precision (its law's constants)."""
    return {p.getName(): double(opensim, f, p.getName()) for p in
            (f.getPropertyByIndex(i) for i in range(f.getNumProperties()))
            if p.getTypeName() == "double" and p.size() == 1}


def _parameter_sets(opensim, f) -> list[dict]:
    """The ContactParameters of a HuntCrossleyForce or ElasticFoundationForce, through OpenSim's
    properties: [{geometry: [...], stiffness, dissipation, static/dynamic/viscous friction}]."""
    out = []
    ps = f.getPropertyByName("contact_parameters").getValueAsObject(0)
    objs = ps.getPropertyByName("objects")
    for i in range(objs.size()):
        p = _props(opensim, objs.getValueAsObject(i))
        out.append({"geometry": p.get("geometry", "").split(),
                    **{k: float(p[k]) for k in ("stiffness", "dissipation", "static_friction",
                                                "dynamic_friction", "viscous_friction") if k in p}})
    return out


def contact_forces(opensim, osim, model: Model, speed: float) -> list[str]:
    """The pairs the contact forces declare, into the IR; returns what was left out (element paths
    and why)."""
    left = []
    found = []  # (force path, law, [(geom1, geom2, k1, k2, c1, c2, mu)])
    for f in owned(opensim, osim, "Force"):
        kind = f.getConcreteClassName()
        if kind not in CONTACT_FORCES:
            continue
        where = element(kind, f.getName())
        if not f.get_appliesForce():
            left.append(f"{where}: appliesForce is false (OpenSim applies no force)")
            continue
        pairs = []
        # the force as OpenSim states it (ContactPair.opensim), for the .osim back end
        stated = {"force": kind, "name": f.getName(), "properties": _scalars(opensim, f)}
        if kind == "SmoothSphereHalfSpaceForce":
            s = opensim.SmoothSphereHalfSpaceForce.safeDownCast(f)
            names = [s.getConnectee("sphere").getName(), s.getConnectee("half_space").getName()]
            p = _props(opensim, s)
            k, c = float(p["stiffness"]), float(p["dissipation"])
            pairs.append((names[0], names[1], k, k, c, c, float(p["dynamic_friction"])))
            law = "hertz"
        else:
            law = "hertz" if kind == "HuntCrossleyForce" else "foundation"
            sets = _parameter_sets(opensim, f)
            params = {}
            for ps in sets:
                for g in ps["geometry"]:
                    params[g] = ps
            stated["geometry"] = {g: {k: v for k, v in ps.items() if k != "geometry"} for g, ps in params.items()}
            names = list(params)
            for i, a in enumerate(names):
                for b in names[i + 1:]:
                    pa, pb = params[a], params[b]
                    pairs.append((a, b, pa["stiffness"], pb["stiffness"], pa["dissipation"], pb["dissipation"],
                                  0.5 * (pa["dynamic_friction"] + pb["dynamic_friction"])))
        kept = []
        for a, b, k1, k2, c1, c2, mu in pairs:
            for g in (a, b):
                if g not in model.contact_geoms:
                    raise MbuildError(f"contact geometry {g} is not in the ContactGeometrySet", key=where)
            ga, gb = model.contact_geoms[a], model.contact_geoms[b]
            if ga.body == gb.body:
                continue  # Simbody does not collide a body with itself
            if ga.kind == gb.kind == "halfspace":
                continue  # two half-spaces: no contact law
            if law == "hertz" and "mesh" in (ga.kind, gb.kind):
                left.append(f"{where}: pair {a}-{b}: a Hunt-Crossley force on a mesh (Simbody needs an "
                            "elastic foundation for meshes)")
                continue
            kept.append((a, b, k1, k2, c1, c2, mu))
        found.append((where, law, kept, stated))
    n = sum(len(k) for _, _, k, _ in found)
    if not n:
        return left
    # the pairs that carry the model on what does not move (a floor, a platform on locked joints)
    grounded = sum(1 for _, _, kept, _ in found for a, b, *_ in kept
                   if _fixed_to_ground(model, model.contact_geoms[a].body)
                   or _fixed_to_ground(model, model.contact_geoms[b].body))
    n = grounded or n
    moving = sum(b.inertial.mass for name, b in model.bodies.items()
                 if b.inertial is not None and name != model.root and not _fixed_to_ground(model, name)
                 and b.group == "osim")
    mass = moving / n
    for where, law, kept, stated in found:
        for a, b, k1, k2, c1, c2, mu in kept:
            ga, gb = model.contact_geoms[a], model.contact_geoms[b]
            if law == "hertz":
                # Simbody's HuntCrossleyForce combines materials on k^(2/3)
                k1_, k2_ = k1 ** (2 / 3), k2 ** (2 / 3)
                s1 = k2_ / (k1_ + k2_)
                k = (s1 * k1_) ** 1.5
                c = s1 * c1 + (1 - s1) * c2
                # the parameters stated in the Hertz form (4/3) k^(3/2) sqrt(R) d^(3/2)
                k = k ** (2 / 3)
            else:
                # Simbody's elastic foundation is the mesh's layer pressed by a rigid other surface:
                # the mesh's parameters alone (measured: halving them as springs in series put the
                # drop's peak force 30 % low)
                k, c = (k1, c1) if ga.kind == "mesh" else (k2, c2)
            R = effective_radius(ga, gb)
            if math.isinf(R):
                left.append(f"{where}: pair {a}-{b}: no curvature to take a contact radius from")
                continue
            solref, solimp, how = contact_parameters(law, k, c, mu, R, mass, speed)
            how["not_expressed"] = "static friction's Stribeck rise, viscous friction"
            model.contact_pairs.append(ContactPair(a, b, solref, solimp, (mu, mu, TORSION, ROLL, ROLL), where, how,
                                                   stated))
    return left


# ---- actuators and passive forces -------------------------------------------------------------

def _ctrl(a) -> tuple[float, float] | None:
    lo, hi = float(a.get_min_control()), float(a.get_max_control())
    return (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else None


def actuators(opensim, osim, model: Model) -> list[str]:
    left = []
    dofs = set(model.dof_names())
    for f in owned(opensim, osim, "Force"):
        kind = f.getConcreteClassName()
        if kind not in ACTUATORS:
            continue
        where = element(kind, f.getName())
        if not f.get_appliesForce():
            left.append(f"{where}: appliesForce is false")
            continue
        if kind == "CoordinateActuator":
            a = opensim.CoordinateActuator.safeDownCast(f)
            coord = a.get_coordinate()
            if coord not in dofs:
                left.append(f"{where}: coordinate {coord} has no MuJoCo joint of its own")
                continue
            if model.independent(coord) is None:
                left.append(f"{where}: coordinate {coord} is held (locked): the motor would push on the lock")
                continue
            model.motors.append(Motor(f.getName(), np.array([a.get_optimal_force()]), _ctrl(a), dof=coord,
                                      source=where))
        elif kind == "TorqueActuator":
            a = opensim.TorqueActuator.safeDownCast(f)
            # bodyA / bodyB are body names (or paths) in OpenSim 4.x properties
            body_a, body_b = (str(n).split("/")[-1] for n in (a.get_bodyA(), a.get_bodyB()))
            if body_a not in model.bodies or body_b not in model.bodies:
                left.append(f"{where}: body {body_a} or {body_b} not found")
                continue
            axis = np3(a.get_axis())
            axis = axis / np.linalg.norm(axis)
            if a.get_torque_is_global() and body_a != model.root:
                left.append(f"{where}: a torque axis fixed in ground between two moving bodies")
                continue
            model.motors.append(Motor(f.getName(), np.r_[0.0, 0.0, 0.0, -axis * a.get_optimal_force()], _ctrl(a),
                                      body=body_b, point=np.zeros(3), ref_body=body_a, source=where))
        else:
            a = opensim.PointActuator.safeDownCast(f)
            body = model.bodies.get(a.get_body())
            if body is None:
                left.append(f"{where}: body {a.get_body()} not found")
                continue
            if a.get_point_is_global():
                left.append(f"{where}: a point fixed in ground (it slides over the body as it moves)")
                continue
            d = np3(a.get_direction())
            d = d / np.linalg.norm(d)
            model.motors.append(Motor(f.getName(), np.r_[d * a.get_optimal_force(), 0.0, 0.0, 0.0], _ctrl(a),
                                      body=body.name, point=np3(a.get_point()),
                                      ref_body=model.root if a.get_force_is_global() else None, source=where))
    return left


def _spring(model, dof, k, b, ref, where):
    s = model.dof_springs.get(dof)
    if s is not None:  # two springs on one DoF add up (their rest points weighted by stiffness)
        kt = s.stiffness + k
        ref = (s.stiffness * s.springref + k * ref) / kt if kt > 0 else s.springref
        k, b, where = kt, s.damping + b, f"{s.source}; {where}"
    model.dof_springs[dof] = DofSpring(float(k), float(b), float(ref), where)


def passive(opensim, osim, state, model: Model) -> list[str]:
    left = []
    dofs = set(model.dof_names())
    coords = {c.getName(): c for c in osim.getCoordinateSet()}
    for f in owned(opensim, osim, "Force"):
        kind = f.getConcreteClassName()
        if kind not in PASSIVE:
            continue
        where = element(kind, f.getName())
        if not f.get_appliesForce():
            left.append(f"{where}: appliesForce is false")
            continue
        if kind == "SpringGeneralizedForce":
            s = opensim.SpringGeneralizedForce.safeDownCast(f)
            coord = s.get_coordinate()
            if coord not in dofs:
                left.append(f"{where}: coordinate {coord} has no MuJoCo joint of its own")
                continue
            _spring(model, coord, s.getStiffness(), s.getViscosity(), s.getRestLength(), where)
        elif kind == "ExpressionBasedCoordinateForce":
            e = opensim.ExpressionBasedCoordinateForce.safeDownCast(f)
            coord = e.get_coordinate()
            if coord not in dofs or coord not in coords:
                left.append(f"{where}: coordinate {coord} has no MuJoCo joint of its own")
                continue
            lin = _linear_expression(opensim, osim, state, e, coords[coord])
            if lin is None:
                left.append(f"{where}: expression {e.get_expression()!r} is not linear in q and qdot")
                continue
            k, b, ref = lin
            _spring(model, coord, k, b, ref, where)
        else:
            why = _bushing(opensim, osim, f, model, where)
            if why:
                left.append(f"{where}: {why}")
    return left


def _linear_expression(opensim, osim, state, e, coord):
    """(stiffness, damping, springref) of F(q, qdot) as OpenSim evaluates it, if linear; else None."""
    s = opensim.State(state)
    lo, hi = float(coord.getRangeMin()), float(coord.getRangeMax())
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        lo, hi = -1.0, 1.0
    qs, us, fs = [], [], []
    for q in np.linspace(lo, hi, 5):
        for u in (-1.0, 0.0, 1.0):
            coord.setValue(s, float(q), False)
            coord.setSpeedValue(s, float(u))
            osim.realizeVelocity(s)
            qs.append(q)
            us.append(u)
            fs.append(float(e.calcExpressionForce(s)))
    A = np.c_[np.ones(len(qs)), qs, us]
    x, *_ = np.linalg.lstsq(A, np.array(fs), rcond=None)
    if np.abs(A @ x - fs).max() > 1e-9 * max(1.0, np.abs(fs).max()):
        return None
    c0, kq, ku = (float(v) for v in x)
    if kq == 0.0 and abs(c0) > 1e-12:
        return None  # a constant force: no spring carries it
    # F = c0 + kq q + ku qdot = -k (q - ref) - b qdot
    return -kq, -ku, (-c0 / kq if kq else 0.0)


def _bushing(opensim, osim, f, model: Model, where) -> str | None:
    """A BushingForce as DoF stiffness and damping, where exact: its two frames on the parent and
    child of one joint, no translational stiffness or damping, and each moving DoF of the joint
    turning about one of frame1's axes (as frame2 deviates from frame1 by that rotation alone);
    else why not."""
    b = opensim.BushingForce.safeDownCast(f)
    kr, kt = np3(b.get_rotational_stiffness()), np3(b.get_translational_stiffness())
    br, bt = np3(b.get_rotational_damping()), np3(b.get_translational_damping())
    f1 = b.getConnectee("frame1")
    f2 = b.getConnectee("frame2")
    b1, R1, o1 = frame(f1)
    b2, R2, o2 = frame(f2)
    j = model.joints.get(b2)
    if j is None or j.parent != b1:
        return f"its frames are on {b1} and {b2}, not the parent and child of one joint"
    free = [d for d in j.dofs if model.independent(d.name) == d.name]
    if free and all(d.kind == "slide" for d in j.dofs) and not any(model.couplings.get(d.name) for d in j.dofs):
        return _bushing_slides(model, j, free, kt, bt, R1, o1, o2, where)
    if np.any(kt) or np.any(bt):
        return "translational stiffness or damping on a joint that turns (MuJoCo has no joint to carry it)"
    if any(d.kind != "hinge" for d in free) or any(model.couplings.get(d.name) for d in j.dofs
                                                   if d.kind == "hinge" and d not in free):
        return f"joint {j.name} has slides or coupled rotations"
    # each free hinge's axis in frame1 (the joint frame's axes through R1), with its sign
    out = []
    for d in free:
        a = R1.T @ (j.rotation @ d.axis)
        k = int(np.argmax(np.abs(a)))
        if abs(abs(a[k]) - 1.0) > 1e-6:
            return f"DoF {d.name} turns about no axis of the bushing's frame1"
        out.append((d.name, k, float(np.sign(a[k]))))
    if len({k for _, k, _ in out}) != len(out):
        return "two DoFs about one bushing axis"
    # frame2's deviation from frame1 at q = 0 (body-fixed XYZ angles, as the bushing measures it):
    # a DoF about axis k adds sign * q to angle k (to first order in the others), so the frames
    # coincide, and the spring rests, at q = -sign * angle_k
    Rc = j.rotation @ j.child_rotation.T  # child body in parent at q = 0
    angles = Rotation.from_matrix(R1.T @ Rc @ R2).as_euler("XYZ")
    turned = {k for _, k, _ in out}
    if any(abs(angles[i]) > 1e-6 for i in range(3) if i not in turned):
        return "its frames differ about an axis no DoF turns"
    for name, k, sign in out:
        _spring(model, name, kr[k], br[k], -sign * float(angles[k]), where)
    return None


def _bushing_slides(model: Model, j, free, kt, bt, R1, o1, o2, where) -> str | None:
    """A BushingForce across a joint of slides only (OpenSim's SliderJoint; the 3.x bushing test
    model): frame2 keeps its orientation, so the rotational terms do no work, and frame2's origin in
    frame1 is p(q) = p0 + A q (A's columns: each slide's axis in frame1). OpenSim's translational
    force -Kt p - Bt pdot then gives the generalized force -A^T Kt (p0 + A q) - A^T Bt A qdot: one
    spring per slide when A^T Kt A and A^T Bt A are diagonal (one slide always), resting where
    p0's component along its axis is cancelled; else why not."""
    Rj = j.rotation  # the joint frame in the parent; slides do not turn it
    Rc = Rj @ j.child_rotation.T  # the child body in the parent
    pc = j.position - Rc @ j.child_position  # the child body's origin in the parent at q = 0
    p0 = R1.T @ (pc + Rc @ o2 - o1)
    A = np.array([R1.T @ (Rj @ d.axis) for d in free]).T
    K, B = A.T @ np.diag(kt) @ A, A.T @ np.diag(bt) @ A
    off = ~np.eye(len(free), dtype=bool)
    if np.any(np.abs(K[off]) > 1e-12 * max(1.0, np.abs(K).max())) or \
            np.any(np.abs(B[off]) > 1e-12 * max(1.0, np.abs(B).max())):
        return f"joint {j.name}'s slides are coupled through its translational stiffness or damping"
    for i, d in enumerate(free):
        if K[i, i] == 0.0 and B[i, i] == 0.0:
            continue
        ref = -float(A[:, i] @ np.diag(kt) @ p0) / K[i, i] if K[i, i] > 0 else 0.0
        _spring(model, d.name, float(K[i, i]), float(B[i, i]), ref, where)
    return None


# ---- constraints ----------------------------------------------------------------------------

def constraints(opensim, osim, model: Model, ch) -> list[str]:
    left = []
    rails = []  # (slide, line body, point, direction, follower body, follower point)
    for c in owned(opensim, osim, "Constraint"):
        kind = c.getConcreteClassName()
        if kind not in CONSTRAINTS:
            continue
        where = element(kind, c.getName())
        if not c.get_isEnforced():
            left.append(f"{where}: isEnforced is false")
            continue
        name = c.getName()
        if kind == "WeldConstraint":
            w = opensim.WeldConstraint.safeDownCast(c)
            b1, R1, p1 = frame(w.getConnectee("frame1"))
            b2, R2, p2 = frame(w.getConnectee("frame2"))
            model.equalities.append(Equality(name, "weld", b1, b2, p1, p2, R1, R2, source=where))
        elif kind == "PointConstraint":
            p = opensim.PointConstraint.safeDownCast(c)
            b1, R1, o1 = frame(p.getConnectee("body_1"))
            b2, R2, o2 = frame(p.getConnectee("body_2"))
            model.equalities.append(Equality(name, "connect", b1, b2, o1 + R1 @ np3(p.get_location_body_1()),
                                             o2 + R2 @ np3(p.get_location_body_2()), source=where))
        elif kind == "ConstantDistanceConstraint":
            d = opensim.ConstantDistanceConstraint.safeDownCast(c)
            b1, R1, o1 = frame(d.getConnectee("body_1"))
            b2, R2, o2 = frame(d.getConnectee("body_2"))
            model.equalities.append(Equality(name, "distance", b1, b2, o1 + R1 @ np3(d.get_location_body_1()),
                                             o2 + R2 @ np3(d.get_location_body_2()),
                                             length=float(d.get_constant_distance()), source=where))
        else:  # PointOnLineConstraint: the follower point on a carrier sliding along the line
            pl = opensim.PointOnLineConstraint.safeDownCast(c)
            bl, Rl, ol = frame(pl.getConnectee("line_body"))
            bf, Rf, of = frame(pl.getConnectee("follower_body"))
            direction = Rl @ np3(pl.get_line_direction_vec())
            direction = direction / np.linalg.norm(direction)
            point = ol + Rl @ np3(pl.get_point_on_line())
            carrier = f"{name}_carrier"
            model.bodies[carrier] = Body(carrier, "constraint_carrier", None,
                                         Inertial(ch.min_mass, np.zeros(3), np.eye(3) * ch.min_inertia))
            # the carrier's slide along the line: its joint frame's x axis is the line
            model.joints[carrier] = Joint(f"{carrier}_joint", bl, carrier, point, np.eye(3),
                                          [Dof(f"{carrier}_slide", direction, -math.inf, math.inf, kind="slide",
                                               limited=False)])
            model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})[f"{carrier}_slide"] = \
                ch.min_dof_inertia
            follower = of + Rf @ np3(pl.get_point_on_follower())
            model.equalities.append(Equality(name, "connect", carrier, bf, np.zeros(3), follower, source=where))
            rails.append((f"{carrier}_slide", bl, point, direction, bf, follower))
    _rails_at_rest(model, rails)
    return left


DEFAULT_GAP = 1e-6  # m or rad: an equality violated by more in the default state is named


def _rest_frames(model: Model) -> tuple[dict, np.ndarray, np.ndarray]:
    """The bodies' frames in the default state (the `rest` pose): (body -> row, R, p)."""
    kin = Kinematics(model)
    R, p = kin.forward(model.pose_vector(model.poses.get("rest", {})))
    return kin.index, R[0], p[0]


def violated_at_rest(model: Model) -> list[str]:
    """The equalities that the default state does not satisfy, each with its gap: MuJoCo's soft
    equality then pulls the bodies together in the first steps, at whatever speed that takes
    (CoupledCoordinatesMPPsMomentArmTest's default leaves its weld 1.55 m apart, and OpenSim cannot
    assemble it either). The model is converted as it is; the warning says where to look."""
    eqs = [e for e in model.equalities if e.kind in ("weld", "connect", "distance")]
    if not eqs:
        return []
    index, R, p = _rest_frames(model)
    out = []
    for e in eqs:
        i, k = index[e.body1], index[e.body2]
        a = p[i] + R[i] @ e.point1
        b = p[k] + R[k] @ e.point2
        gap = float(np.linalg.norm(a - b))
        if e.kind == "distance":
            gap = abs(gap - e.length)
        turn = 0.0
        if e.kind == "weld":
            D = (R[i] @ e.rotation1).T @ (R[k] @ e.rotation2)
            turn = float(np.arccos(np.clip((np.trace(D) - 1) / 2, -1.0, 1.0)))
        if gap > DEFAULT_GAP or turn > DEFAULT_GAP:
            out.append(f"{e.source}: the default state violates it by {gap:.3g} m" +
                       (f" and {turn:.3g} rad" if turn > DEFAULT_GAP else "") +
                       "; MuJoCo's equality pulls the bodies together in the first steps (pose the model "
                       "so that the constraint holds, or start from a state that satisfies it)")
    return out


def _rails_at_rest(model: Model, rails) -> None:
    """Each PointOnLineConstraint carrier's slide in the default state at the follower point's place
    along the line (its projection there): left at 0, the carrier sat at the line's point while the
    follower was elsewhere on the line (OpenSim's 3.x bouncing block: 1.1 m up it), and MuJoCo's
    connect pulled it there in the first step at 260 m/s."""
    if not rails:
        return
    index, R, p = _rest_frames(model)
    for slide, bl, point, direction, bf, follower in rails:
        i, k = index[bl], index[bf]
        at = R[i].T @ (p[k] + R[k] @ follower - p[i])  # the follower point in the line body
        s = float(direction @ (at - point))
        if s != 0.0:
            model.poses.setdefault("rest", {})[slide] = s
