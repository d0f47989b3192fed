"""Small OpenSim models, built with OpenSim's API, for cases that held-out public models showed
`mbuild convert` getting wrong (issue 19's probe): each is the smallest model with the feature, not
a copy of the public file. `build(name, folder)` writes `folder/<name>.osim` and returns its path."""

from __future__ import annotations

import math
from pathlib import Path

import opensim as osim

import osim_synth as base

V = osim.Vec3


def zero_length_path(folder) -> Path:
    """A block on a vertical slider hanging from a muscle whose insertion reaches its origin at the
    top of the slider's range: the path has zero length there, and OpenSim's moment arm is NaN
    (as in OpenSim's CMC test model of a block hanging from a muscle)."""
    m = base._model("zero_length_path")
    block = osim.Body("block", 1.0, V(0, 0, 0), osim.Inertia(0.0167, 0.0167, 0.0167))
    m.addBody(block)
    base._vertical_slider(m, "hang", block, "block_ty", -1.0, -0.1, -0.35)
    base._muscle(m, "muscle", [("o", m.getGround(), (0, 0, 0)), ("i", block, (0, 0.1, 0))])
    return base._write(m, folder)


def unassigned_mesh(folder) -> Path:
    """A pendulum whose bodies carry a Mesh of file "Unassigned" (what OpenSim 3.x files'
    DisplayGeometry placeholders become on load: OpenSim draws nothing and warns of nothing) next to
    one mesh file that is really missing."""
    m = base._model("unassigned_mesh")
    m.getGround().attachGeometry(osim.Mesh("Unassigned"))
    rod = osim.Body("rod", 1.0, V(0, -0.25, 0), osim.Inertia(0.01, 0.001, 0.01))
    m.addBody(rod)
    j = osim.PinJoint("pin", m.getGround(), V(0, 0, 0), V(0, 0, 0), rod, V(0, 0.25, 0), V(0, 0, 0))
    m.addJoint(j)
    base._range(j.upd_coordinates(0), -1.5, 1.5, -0.5)
    rod.attachGeometry(osim.Mesh("Unassigned"))
    rod.attachGeometry(osim.Mesh("not_there.vtp"))
    return base._write(m, folder)


def reversed_knee(folder) -> Path:
    """A hopper leg whose knee is stated from shank (parent) to thigh (child), below a hip from
    pelvis to thigh: OpenSim's multibody graph reverses the knee (as in OpenSim's Matlab hopper
    example). A muscle crosses the knee."""
    m = base._model("reversed_knee")
    pelvis = osim.Body("pelvis", 30.0, V(0, 0, 0), osim.Inertia(0.2, 0.2, 0.2))
    thigh = osim.Body("thigh", 10.0, V(0, 0, 0), osim.Inertia(0.2, 0.006, 0.2))
    shank = osim.Body("shank", 10.0, V(0, 0, 0), osim.Inertia(0.2, 0.006, 0.2))
    for b in (pelvis, thigh, shank):
        m.addBody(b)
    base._vertical_slider(m, "slider", pelvis, "y", 0.0, 2.0, 1.0)
    hip = osim.PinJoint("hip", pelvis, V(0, 0, 0), V(0, 0, 0), thigh, V(0, 0.25, 0), V(0, 0, 0))
    knee = osim.PinJoint("knee", shank, V(0, 0.25, 0), V(0.1, 0, 0), thigh, V(0, -0.25, 0), V(0, 0, 0))
    for j, name, lo, hi, default in ((hip, "hip_flexion", -1.5, 1.9, 0.35), (knee, "knee_flexion", 0.2, 2.4, 0.75)):
        m.addJoint(j)
        j.upd_coordinates(0).setName(name)
        base._range(j.upd_coordinates(0), lo, hi, default)
    base._muscle(m, "vastus", [("o", thigh, (0.035, 0.1, 0)), ("i", shank, (0.035, 0.15, 0))])
    return base._write(m, folder)


def nested_components(folder) -> Path:
    """A pendulum on a slider whose CoordinateLimitForce is owned by its joint and whose
    PointOnLineConstraint (the bob's tip on a vertical line) is owned by the bob: both outside
    ForceSet and ConstraintSet, where OpenSim simulates them all the same (as in OpenSim's Matlab
    hopper example)."""
    m = base._model("nested_components")
    cart = osim.Body("cart", 1.0, V(0, 0, 0), osim.Inertia(0.01, 0.01, 0.01))
    bob = osim.Body("bob", 1.0, V(0, -0.25, 0), osim.Inertia(0.01, 0.001, 0.01))
    m.addBody(cart)
    m.addBody(bob)
    rail = osim.SliderJoint("rail", m.getGround(), V(0, 0, 0), V(0, 0, 0), cart, V(0, 0, 0), V(0, 0, 0))
    pin = osim.PinJoint("pin", cart, V(0, 0, 0), V(0, 0, 0), bob, V(0, 0, 0), V(0, 0, 0))
    for j, name, default in ((rail, "x", 0.0), (pin, "swing", 0.3)):
        m.addJoint(j)
        j.upd_coordinates(0).setName(name)
        base._range(j.upd_coordinates(0), -1.0, 1.0, default)
    limit = osim.CoordinateLimitForce("swing", 30.0, 20.0, -30.0, 20.0, 0.1, 2.0)  # degrees
    limit.setName("swing_limit")
    pin.addComponent(limit)
    line = osim.PointOnLineConstraint(m.getGround(), V(0, 1, 0), V(0, 0, 0), bob, V(0, -0.5, 0))
    line.setName("tip_on_line")
    bob.addComponent(line)
    return base._write(m, folder)


def two_limit_forces(folder) -> Path:
    """A pin whose coordinate has two CoordinateLimitForces, as MoBL-ARMS's: a ligament one pushing
    beyond -30 and 40 degrees, and a damping-only one (no stiffness) whose limits are both 190
    degrees, listed after it."""
    m = base._model("two_limit_forces")
    upper, lower = base._pin_arm(m, m.getGround())
    base._range(m.getCoordinateSet().get("elbow_flex"), -1.0, 1.5, 0.3)
    ligament = osim.CoordinateLimitForce("elbow_flex", 40.0, 20.0, -30.0, 20.0, 0.1, 2.0)
    ligament.setName("elbow_ligaments")
    m.addForce(ligament)
    damping = osim.CoordinateLimitForce("elbow_flex", 190.0, 0.0, 190.0, 0.0, 0.5, 1.0)
    damping.setName("elbow_damping")
    m.addForce(damping)
    return base._write(m, folder)


def time_constants(folder) -> Path:
    """A pendulum with a Millard2012EquilibriumMuscle whose activation and deactivation time
    constants are 0.01 s and 0.04 s (as in OpenSim's gait models) and a Thelen2003Muscle with
    0.0234567891 s and 0.0612345678 s (more digits than OpenSim prints a property with): each
    converted muscle must keep its own."""
    m = base._model("time_constants")
    upper, lower = base._pin_arm(m, m.getGround())
    mil = osim.Millard2012EquilibriumMuscle("millard", 200.0, 0.1, 0.15, 0.0)
    mil.addNewPathPoint("o", upper, V(0.02, -0.1, 0))
    mil.addNewPathPoint("i", lower, V(0.02, -0.05, 0))
    mil.set_activation_time_constant(0.01)
    mil.set_deactivation_time_constant(0.04)
    m.addForce(mil)
    th = base._muscle(m, "thelen", [("o", upper, (-0.02, -0.1, 0)), ("i", lower, (-0.02, -0.05, 0))])
    th.set_activation_time_constant(0.0234567891)  # more digits than a property's toString keeps
    th.set_deactivation_time_constant(0.0612345678)
    return base._write(m, folder)


def unsigned_quadrant(folder, quadrant: str = "x") -> Path:
    """A muscle over a cylinder at the elbow whose quadrant has no sign ("x", as the Matlab hopper's
    patella): its straight line passes the cylinder's +x side at flexion and its -x side at
    extension, so the quadrant decides the path over half the range (`quadrant` lets a test build
    the same model with "+x" or "all")."""
    m = base._model("unsigned_quadrant")
    upper, lower = base._pin_arm(m, m.getGround())
    base._range(m.getCoordinateSet().get("elbow_flex"), -1.5, 1.5, 0.3)
    cyl = osim.WrapCylinder()
    cyl.setName("elbow_cyl")
    cyl.set_radius(0.03)
    cyl.set_length(0.1)
    cyl.set_translation(V(0, -0.3, 0))
    cyl.set_quadrant(quadrant)
    upper.addWrapObject(cyl)
    mus = base._muscle(m, "crossing", [("o", upper, (0.0, -0.1, 0.0)), ("i", lower, (0.0, -0.1, 0.0))])
    mus.updGeometryPath().addPathWrap(cyl)
    return base._write(m, folder)


def display_shapes(folder) -> Path:
    """A pendulum drawn with OpenSim's analytic shapes only (as the Matlab hopper's bodies): a
    Brick on ground, a Cylinder and a Sphere scaled unevenly on the rod, an Ellipsoid on a turned
    and shifted frame fixed to the rod, and a Cone (a shape MuJoCo has not)."""
    m = base._model("display_shapes")
    m.getGround().attachGeometry(osim.Brick(V(0.2, 0.01, 0.1)))
    rod = osim.Body("rod", 1.0, V(0, -0.25, 0), osim.Inertia(0.01, 0.001, 0.01))
    m.addBody(rod)
    j = osim.PinJoint("pin", m.getGround(), V(0, 0, 0), V(0, 0, 0), rod, V(0, 0.25, 0), V(0, 0, 0))
    m.addJoint(j)
    base._range(j.upd_coordinates(0), -1.5, 1.5, -0.5)
    shaft = osim.Cylinder(0.02, 0.25)
    shaft.setName("shaft")
    shaft.upd_Appearance().set_color(V(0.8, 0.1, 0.1))
    rod.attachGeometry(shaft)
    bob = osim.Sphere(0.05)
    bob.setName("bob")
    bob.set_scale_factors(V(1.0, 2.0, 1.0))
    rod.attachGeometry(bob)
    tip = osim.PhysicalOffsetFrame("tip", rod, osim.Transform(osim.Rotation(0.7, V(0, 0, 1)), V(0.01, -0.25, 0.02)))
    rod.addComponent(tip)
    egg = osim.Ellipsoid(0.03, 0.01, 0.02)
    egg.setName("egg")
    tip.attachGeometry(egg)
    cone = osim.Cone(V(0, 0, 0), osim.UnitVec3(V(0, 1, 0)), 0.1, 0.02)
    cone.setName("hat")
    tip.attachGeometry(cone)
    return base._write(m, folder)


def default_templates(folder) -> Path:
    """zero_length_path's hanging block with a <defaults> block in its Model, as OpenSim 2.x files
    write one (OpenSim's twoMusclesOnBlock): a template Thelen2003Muscle of zero force and zero
    fibre and tendon lengths, which no muscle of the model is."""
    from lxml import etree

    path = zero_length_path(folder)
    tree = etree.parse(str(path))
    model = tree.getroot().find("Model")
    defaults = etree.Element("defaults")
    muscle = etree.SubElement(defaults, "Thelen2003Muscle", name="default")
    for tag in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length"):
        etree.SubElement(muscle, tag).text = "0.00000000"
    model.insert(0, defaults)
    out = Path(folder) / "default_templates.osim"
    tree.write(str(out), xml_declaration=True, encoding="UTF-8")
    path.unlink()
    return out


def point_spring(folder) -> Path:
    """A pendulum with a PointToPointSpring (a force type mbuild does not convert, whose type name
    says nothing of its set, as OpenSim's 3.x bouncing block's spring and toy ligament model's
    Ligaments)."""
    m = base._model("point_spring")
    rod = osim.Body("rod", 1.0, V(0, -0.25, 0), osim.Inertia(0.01, 0.001, 0.01))
    m.addBody(rod)
    j = osim.PinJoint("pin", m.getGround(), V(0, 0, 0), V(0, 0, 0), rod, V(0, 0.25, 0), V(0, 0, 0))
    m.addJoint(j)
    base._range(j.upd_coordinates(0), -1.5, 1.5, 0.3)
    spring = osim.PointToPointSpring(m.getGround(), V(0.2, 0, 0), rod, V(0, -0.25, 0), 50.0, 0.3)
    spring.setName("spring")
    m.addForce(spring)
    return base._write(m, folder)


def component_bodies(folder) -> Path:
    """A block on a vertical slider with a pendulum bob pinned below it, a muscle from ground to the
    bob: the block, the bob and both joints are listed in the model's <components>, not in its
    BodySet and JointSet (as OpenSim's Moco test model of a muscle-hung body writes them), which
    OpenSim simulates all the same."""
    m = base._model("component_bodies")
    block = osim.Body("block", 1.0, V(0, 0, 0), osim.Inertia(0.0167, 0.0167, 0.0167))
    bob = osim.Body("bob", 0.5, V(0, -0.2, 0), osim.Inertia(0.01, 0.001, 0.01))
    slide = osim.SliderJoint("hang", m.getGround(), V(0, 0, 0), V(0, 0, math.pi / 2), block, V(0, 0, 0),
                             V(0, 0, math.pi / 2))
    pin = osim.PinJoint("swing", block, V(0, 0, 0), V(0, 0, 0), bob, V(0, 0.2, 0), V(0, 0, 0))
    for c in (block, bob, slide, pin):
        m.addComponent(c)
    base._range(slide.upd_coordinates(0), -1.0, -0.2, -0.4)
    slide.upd_coordinates(0).setName("block_ty")
    base._range(pin.upd_coordinates(0), -1.0, 1.0, 0.2)
    pin.upd_coordinates(0).setName("swing_angle")
    base._muscle(m, "muscle", [("o", m.getGround(), (0.05, 0, 0)), ("i", bob, (0.02, -0.1, 0))])
    return base._write(m, folder)


def unbounded_range(folder) -> Path:
    """A muscle across a pin whose coordinate's range is -999999.9..999999.9 (what OpenSim 2.x files
    write for a coordinate of no range, as the ball angles of OpenSim's P2PBallJointMomentArmTest)."""
    m = base._model("unbounded_range")
    upper, lower = base._pin_arm(m, m.getGround())
    c = m.updCoordinateSet().get("elbow_flex")
    c.setRangeMin(-999999.9)
    c.setRangeMax(999999.9)
    base._muscle(m, "flexor", [("o", upper, (0.03, -0.1, 0)), ("i", lower, (0.03, -0.08, 0))])
    return base._write(m, folder)


BUILDERS = {f.__name__: f for f in (zero_length_path, unassigned_mesh, reversed_knee, nested_components,
                                      two_limit_forces,
                                    time_constants, unsigned_quadrant, display_shapes, default_templates,
                                    point_spring, component_bodies, unbounded_range)}


def build(name: str, folder) -> Path:
    return BUILDERS[name](Path(folder))
