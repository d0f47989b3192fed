"""Small OpenSim models, built with OpenSim's API, for what `mbuild convert` makes of contact,
actuators, passive forces, body constraints and spline-only coordinates (the joint and path
features: osim_synth.py). `build(name, folder)` writes `folder/<name>.osim` and returns its path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import opensim as osim

import osim_synth as base

V = osim.Vec3

# the drop: a 2 kg ball of radius 5 cm on a vertical slider, its centre DROP_HEIGHT above the floor
BALL_MASS, BALL_RADIUS, DROP_HEIGHT = 2.0, 0.05, 0.1


def contact_drop(folder, law: str = "HuntCrossleyForce") -> Path:
    m = base._model(f"drop_{law}")
    ball = osim.Body("ball", BALL_MASS, V(0, 0, 0), osim.Inertia(0.002, 0.002, 0.002))
    m.addBody(ball)
    base._vertical_slider(m, "drop", ball, "height", -1.0, 2.0, DROP_HEIGHT + BALL_RADIUS)
    floor = osim.ContactHalfSpace(V(0, 0, 0), V(0, 0, -math.pi / 2), m.getGround(), "floor")
    sphere = osim.ContactSphere(BALL_RADIUS, V(0, 0, 0), ball, "ball_sphere")
    m.addContactGeometry(floor)
    m.addContactGeometry(sphere)
    if law == "ElasticFoundationForce":  # a mesh ball (Simbody's elastic foundation needs a mesh)
        import trimesh

        mesh = Path(folder) / "ball.obj"
        mesh.write_text(trimesh.exchange.obj.export_obj(trimesh.creation.icosphere(3, BALL_RADIUS)))
        m.updContactGeometrySet().remove(m.getContactGeometrySet().getIndex("ball_sphere"))
        ball_mesh = osim.ContactMesh(str(mesh), V(0, 0, 0), V(0, 0, 0), ball, "ball_mesh")
        m.addContactGeometry(ball_mesh)
        f = osim.ElasticFoundationForce()
        f.setName("ball_contact")
        f.addGeometry("floor")
        f.addGeometry("ball_mesh")
        f.setStiffness(2e7)
        f.setDissipation(0.5)
        f.setStaticFriction(0.8)
        f.setDynamicFriction(0.6)
        f.setViscousFriction(0.0)
    elif law == "HuntCrossleyForce":
        f = osim.HuntCrossleyForce()
        f.setName("ball_contact")
        f.addGeometry("floor")
        f.addGeometry("ball_sphere")
        f.setStiffness(1e6)
        f.setDissipation(0.5)
        f.setStaticFriction(0.8)
        f.setDynamicFriction(0.6)
        f.setViscousFriction(0.0)
    else:
        f = osim.SmoothSphereHalfSpaceForce("ball_contact", sphere, floor)
        f.set_stiffness(1e6)
        f.set_dissipation(0.5)
        f.set_static_friction(0.8)
        f.set_dynamic_friction(0.6)
        f.set_viscous_friction(0.0)
    m.addForce(f)
    return base._write(m, folder)


def actuated(folder, cubic: bool = True) -> Path:
    """A pin arm driven by a CoordinateActuator, a TorqueActuator between its two bodies and a
    PointActuator at its tip, with a linear SpringGeneralizedForce, a BushingForce across the elbow,
    a linear and (with `cubic`) a nonlinear ExpressionBasedCoordinateForce."""
    m = base._model("actuated" if cubic else "actuated_linear")
    g = m.getGround()
    upper, lower = base._pin_arm(m, g)
    ca = osim.CoordinateActuator("elbow_flex")
    ca.setName("elbow_motor")
    ca.setOptimalForce(40.0)
    ca.setMinControl(-1.0)
    ca.setMaxControl(0.5)
    m.addForce(ca)
    ta = osim.TorqueActuator(upper, lower, V(0, 0, 1), False)
    ta.setName("elbow_torque")
    ta.setOptimalForce(10.0)
    m.addForce(ta)
    pa = osim.PointActuator("lower")
    pa.setName("tip_push")
    pa.set_point(V(0, -0.25, 0))
    pa.set_direction(V(1, 0, 0))
    pa.setOptimalForce(5.0)
    m.addForce(pa)
    sp = osim.SpringGeneralizedForce("elbow_flex")
    sp.setName("elbow_spring")
    sp.setStiffness(3.0)
    sp.setRestLength(0.4)
    sp.setViscosity(0.2)
    m.addForce(sp)
    e = osim.ExpressionBasedCoordinateForce("elbow_flex", "-2*(q-0.1)-0.05*qdot")
    e.setName("elbow_linear")
    m.addForce(e)
    # a bushing across the elbow whose frames coincide at elbow_flex = 0.3 (its spring's rest)
    z = osim.Vec3(0, 0, 0)
    bush = osim.BushingForce("elbow_bushing", upper, osim.Transform(osim.Rotation(0.3, osim.CoordinateAxis(2)),
                                                                      V(0, -0.3, 0)),
                             lower, osim.Transform(V(0, 0, 0)), z, z, z, z)
    bush.set_rotational_stiffness(V(1.0, 2.0, 4.0))
    bush.set_rotational_damping(V(0.1, 0.2, 0.3))
    m.addForce(bush)
    if cubic:
        e2 = osim.ExpressionBasedCoordinateForce("elbow_flex", "-2*q^3")
        e2.setName("elbow_cubic")
        m.addForce(e2)
    return base._write(m, folder)


def constrained(folder) -> Path:
    """Free bodies held by a WeldConstraint, a PointConstraint, a ConstantDistanceConstraint and a
    PointOnLineConstraint (each body on its own FreeJoint, away from where the constraint holds it
    so that only the constraint can bring it there)."""
    m = base._model("constrained")
    g = m.getGround()
    bodies = {}
    for k, name in enumerate(("welded", "pointed", "tethered", "railed")):
        b = osim.Body(name, 0.5, V(0, 0, 0), osim.Inertia(0.001, 0.001, 0.001))
        m.addBody(b)
        j = osim.FreeJoint(f"{name}_free", g, V(0.3 * k, 1.0, 0), V(0, 0, 0), b, V(0, 0, 0), V(0, 0, 0))
        m.addJoint(j)
        bodies[name] = b
        for i in range(6):
            j.upd_coordinates(i).setRangeMin(-10.0)
            j.upd_coordinates(i).setRangeMax(10.0)
    # swinging starts: OpenSim's assembly moves each body onto its constraint nearest these
    m.getJointSet().get("pointed_free").upd_coordinates(2).setDefaultValue(0.6)
    m.getJointSet().get("tethered_free").upd_coordinates(3).setDefaultValue(0.15)
    m.addConstraint(osim.WeldConstraint("weld", g, osim.Transform(V(0.0, 1.0, 0.0)), bodies["welded"],
                                        osim.Transform(V(0, 0, 0))))
    m.addConstraint(osim.PointConstraint(g, V(0.3, 1.0, 0.0), bodies["pointed"], V(0.0, 0.1, 0.0)))
    cd = osim.ConstantDistanceConstraint(g, V(0.6, 1.2, 0.0), bodies["tethered"], V(0, 0, 0), 0.2)
    m.addConstraint(cd)
    # (line body, direction, point on the line, follower, follower point): railed falls along x = 0.9
    pl = osim.PointOnLineConstraint(g, V(0, 1, 0), V(0.9, 0, 0), bodies["railed"], V(0, 0, 0))
    m.addConstraint(pl)
    for i in range(m.getConstraintSet().getSize()):
        m.getConstraintSet().get(i).setName(["weld", "point", "tether", "rail"][i])
    return base._write(m, folder)


def spline_only(folder, identity: bool = False, limit: bool = False) -> Path:
    """osim_synth's two-rotation knee with its flexion axis a SimmSpline of the coordinate (and the
    translation a spline of it too): a nonlinear monotone one (Neck6D-like: the coordinate has no
    identity axis, so it needs a joint of its own), or, with `identity`, the spline x = y
    (MoBL-ARMS's wrist)."""
    sp = osim.SimmSpline()
    for q in [0.0, 0.4, 0.8, 1.2, 1.6, 2.0]:
        sp.addPoint(q, q if identity else 0.7 * q + 0.12 * math.sin(1.5 * q))
    tr = osim.SimmSpline()
    for q in [0.0, 0.4, 0.8, 1.2, 1.6, 2.0]:
        tr.addPoint(q, 0.005 * math.sin(1.3 * q) - 0.002 * q)
    m = base._custom("spline_identity" if identity else "spline_only", tr)
    cj = osim.CustomJoint.safeDownCast(m.getJointSet().get("knee"))
    cj.getSpatialTransform().updTransformAxis(0).set_function(sp)
    if limit:  # a ligament force (as MoBL-ARMS's wrist flexion has); OpenSim reads the limits of a
        # coordinate that is not Rotational (this one is Coupled) as they are, not as degrees
        m.setName("spline_only_limited")
        clf = osim.CoordinateLimitForce("flex", 1.7, 20.0, 0.3, 20.0, 0.1, 0.05)
        clf.setName("flex_limit")
        m.addForce(clf)
    return base._write(m, folder)


def slide_bushing(folder) -> Path:
    """A block on an oblique SliderJoint (both offset frames turned and moved) held by a
    BushingForce of anisotropic translational stiffness and damping (and a rotational part, which a
    slide cannot work against) between frames off the joint's: as OpenSim's 3.x bushing test model
    (a ball on a slider held by a translational bushing), the bushing is a spring on the slide."""
    m = base._model("slide_bushing")
    block = osim.Body("block", 2.0, V(0, 0, 0), osim.Inertia(0.01, 0.01, 0.01))
    m.addBody(block)
    j = osim.SliderJoint("rail", m.getGround(), V(0.1, 0.2, 0), V(0.3, 0.2, 0.5), block, V(0, 0.05, 0),
                         V(0, 0, 0.4))
    m.addJoint(j)
    j.upd_coordinates(0).setName("x")
    base._range(j.upd_coordinates(0), -1.0, 1.0, 0.1)
    bush = osim.BushingForce("rail_bushing",
                             m.getGround(), osim.Transform(osim.Rotation(osim.BodyRotationSequence, 0.1,
                                                                         osim.CoordinateAxis(0), 0.2,
                                                                         osim.CoordinateAxis(1), 0.3,
                                                                         osim.CoordinateAxis(2)),
                                                           V(0.05, -0.1, 0.02)),
                             block, osim.Transform(osim.Rotation(0.2, osim.CoordinateAxis(0)), V(0.02, 0.03, -0.01)),
                             V(5, 5, 5), V(10, 20, 40), V(0.5, 0.5, 0.5), V(1, 2, 3))
    m.addForce(bush)
    return base._write(m, folder)


def _path_actuator(m, name: str, force: float, ctrl, points) -> osim.PathActuator:
    """A PathActuator (tension = control x `force`) through `points` [(name, frame, (x, y, z))] or
    osim.PathPoint subclass instances (adopted as they are); `ctrl` (min, max) or None (OpenSim's
    unlimited default)."""
    pa = osim.PathActuator()
    pa.setName(name)
    pa.setOptimalForce(force)
    if ctrl is not None:
        pa.setMinControl(ctrl[0])
        pa.setMaxControl(ctrl[1])
    base.add_points(pa, points)
    m.addForce(pa)
    return pa


def path_actuated(folder) -> Path:
    """The pin arm with three PathActuators (OpenSim's "ideal muscles", as MoBL-ARMS's): one over a
    via point on the lower body, one over the extensors' wrap cylinder at the elbow, one through a
    ConditionalPathPoint active over the upper half of the elbow's range (osim_synth.conditional's);
    and one Thelen muscle, a flexor."""
    m = base._model("path_actuated")
    upper, lower = base._pin_arm(m, m.getGround())
    _path_actuator(m, "flexor_ideal", 150.0, (-0.5, 1.0), [("o", upper, (0.02, -0.1, 0.0)),
                                                           ("v", lower, (0.025, -0.05, 0.005)),
                                                           ("i", lower, (0.015, -0.15, 0.0))])
    cyl = base._extensor_cylinder("elbow_cyl", (0, -0.3, 0), (0, 0, 0))
    upper.addWrapObject(cyl)
    pa = _path_actuator(m, "extensor_ideal", 80.0, None, [("o", upper, (-0.02, -0.1, 0.0)),
                                                          ("i", lower, (-0.02, -0.04, 0.0))])
    pa.updGeometryPath().addPathWrap(cyl)
    via, insertion = np.array([-0.025, -0.28, 0.01]), np.array([-0.02, -0.03, 0.01])
    cp = base.switch_point(m, lower, via, insertion)  # on the straight path at the switch
    _path_actuator(m, "conditional_ideal", 60.0, (0.0, 1.0), [("o", upper, (-0.02, -0.1, 0.01)),
                                                              ("v", upper, tuple(via)), cp,
                                                              ("i", lower, tuple(insertion))])
    base._muscle(m, "flexor", [("o", upper, (0.03, -0.12, -0.01)), ("i", lower, (0.02, -0.05, 0.01))])
    return base._write(m, folder)


MODELS = {"contact_drop": contact_drop, "actuated": actuated, "constrained": constrained,
          "spline_only": spline_only, "slide_bushing": slide_bushing, "path_actuated": path_actuated, "spline_identity": lambda f: spline_only(f, identity=True)}


def build(name: str, folder) -> Path:
    return MODELS[name](folder)
