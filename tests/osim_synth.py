"""Small OpenSim models built with OpenSim's own API, one per joint and path feature that `mbuild
convert` must carry over: each has 2-3 bodies and 1-2 muscles that cross the feature, so that
OpenSim can be the oracle of the converted MJCF's frames and moment arms.

`build(name, folder)` writes `folder/<name>.osim` and returns its path; `MODELS` lists the names,
`EXACT` those whose conversion needs no approximation (frames must agree to round-off)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import opensim as osim

V = osim.Vec3


def _model(name: str) -> osim.Model:
    m = osim.Model()
    m.setName(name)
    m.setGravity(V(0, -9.80665, 0))  # y-up, as OpenSim's own models
    return m


def _body(m: osim.Model, name: str, mass: float = 1.0, length: float = 0.3) -> osim.Body:
    b = osim.Body(name, mass, V(0, -length / 2, 0), osim.Inertia(0.01, 0.002, 0.01))
    m.addBody(b)
    return b


def _range(coord, lo: float, hi: float, default: float = 0.0) -> None:
    coord.setRangeMin(lo)
    coord.setRangeMax(hi)
    coord.setDefaultValue(default)


def _vertical_slider(m: osim.Model, name: str, body, coord: str, lo: float, hi: float, default: float):
    """A SliderJoint moving `body` along ground's y (the slider's x: both offset frames turned by pi/2
    about z), added to `m`, its one coordinate named `coord` with range [lo, hi] and `default`."""
    j = osim.SliderJoint(name, m.getGround(), V(0, 0, 0), V(0, 0, math.pi / 2), body, V(0, 0, 0),
                         V(0, 0, math.pi / 2))
    m.addJoint(j)
    c = j.upd_coordinates(0)
    c.setName(coord)
    _range(c, lo, hi, default)
    return j


def _muscle(m: osim.Model, name: str, points) -> osim.Thelen2003Muscle:
    """A muscle through `points` [(name, frame, (x, y, z))] (an osim.PathPoint subclass instance may
    stand in for a tuple: it is adopted as it is)."""
    mus = osim.Thelen2003Muscle(name, 200.0, 0.1, 0.15, 0.0)
    add_points(mus, points)
    m.addForce(mus)
    return mus


def add_points(force, points) -> None:
    """`points` [(name, frame, (x, y, z))] or osim.PathPoint subclass instances (adopted as they are)
    onto the path of `force` (a Muscle or PathActuator)."""
    for p in points:
        if isinstance(p, tuple):
            force.addNewPathPoint(p[0], p[1], V(*p[2]))
        else:
            force.updGeometryPath().updPathPointSet().adoptAndAppend(p)


def _write(m: osim.Model, folder: Path) -> Path:
    m.finalizeConnections()
    m.initSystem()  # fails here, not in the test, if the model is malformed
    path = Path(folder) / f"{m.getName()}.osim"
    m.printToXML(str(path))
    return path


def _pin_arm(m: osim.Model, ground, lower_joint=None):
    """ground -welded-> upper -pin (z)-> lower: the common skeleton of the path-feature models."""
    upper = _body(m, "upper")
    m.addJoint(osim.WeldJoint("shoulder", ground, V(0, 1.0, 0), V(0, 0, 0), upper, V(0, 0, 0), V(0, 0, 0)))
    lower = _body(m, "lower", 0.8, 0.25)
    j = lower_joint or osim.PinJoint("elbow", upper, V(0, -0.3, 0), V(0, 0, 0), lower, V(0, 0, 0), V(0, 0, 0))
    m.addJoint(j)
    _range(j.upd_coordinates(0), 0.0, 2.2, 0.3)
    j.upd_coordinates(0).setName("elbow_flex")
    return upper, lower



def _wrist(m: osim.Model, lower, lo: float, hi: float, default: float):
    """lower -pin (z)-> hand, coordinate `wrist_flex`: the third body of the coupled and locked models."""
    hand = _body(m, "hand", 0.3, 0.1)
    j = osim.PinJoint("wrist", lower, V(0, -0.25, 0), V(0, 0, 0), hand, V(0, 0, 0), V(0, 0, 0))
    m.addJoint(j)
    c = j.upd_coordinates(0)
    c.setName("wrist_flex")
    _range(c, lo, hi, default)
    return hand, c

# --- joints ---------------------------------------------------------------------------------------
def _custom(name: str, function_for_translation):
    """CustomJoint with two rotations (flexion, an identity of q; abduction, of its own coordinate)
    and a translation along x that follows flexion through the given function."""
    m = _model(name)
    g = m.getGround()
    upper = _body(m, "upper")
    m.addJoint(osim.WeldJoint("base", g, V(0, 1.0, 0), V(0, 0, 0), upper, V(0, 0, 0), V(0, 0, 0)))
    lower = _body(m, "lower", 0.8, 0.25)
    st = osim.SpatialTransform()
    r1 = st.updTransformAxis(0)
    r1.setCoordinateNames(osim.ArrayStr("flex", 1))
    r1.setAxis(V(0, 0, 1))
    r1.set_function(osim.LinearFunction(1.0, 0.0))
    r2 = st.updTransformAxis(1)
    r2.setCoordinateNames(osim.ArrayStr("abd", 1))
    r2.setAxis(V(1, 0, 0))
    r2.set_function(osim.LinearFunction(1.0, 0.0))
    r3 = st.updTransformAxis(2)
    r3.setAxis(V(0, 1, 0))
    r3.set_function(osim.Constant(0.0))
    t1 = st.updTransformAxis(3)
    t1.setCoordinateNames(osim.ArrayStr("flex", 1))
    t1.setAxis(V(1, 0, 0))
    t1.set_function(function_for_translation)
    t2 = st.updTransformAxis(4)
    t2.setAxis(V(0, 1, 0))
    t2.set_function(osim.Constant(-0.3))
    t3 = st.updTransformAxis(5)
    t3.setAxis(V(0, 0, 1))
    t3.set_function(osim.Constant(0.0))
    j = osim.CustomJoint("knee", upper, V(0, 0, 0), V(0, 0, 0), lower, V(0, 0, 0), V(0, 0, 0), st)
    m.addJoint(j)
    _range(j.upd_coordinates(0), 0.0, 2.0, 0.2)
    _range(j.upd_coordinates(1), -0.3, 0.3)
    _muscle(m, "extensor", [("o", upper, (0.02, -0.1, 0.01)), ("i", lower, (0.03, -0.04, 0.0))])
    _muscle(m, "flexor", [("o", upper, (-0.03, -0.12, -0.01)), ("i", lower, (-0.02, -0.05, 0.01))])
    return m


def custom_linear(folder):
    return _write(_custom("custom_linear", osim.LinearFunction(0.01, 0.002)), folder)


def custom_polynomial(folder):
    # OpenSim's coefficients run from the highest power down: 0.004 q^2 - 0.01 q + 0.001
    v = osim.Vector(3, 0.0)
    for i, c in enumerate([0.004, -0.01, 0.001]):
        v.set(i, c)
    return _write(_custom("custom_polynomial", osim.PolynomialFunction(v)), folder)


def custom_simmspline(folder):
    # a knee-like translation: smooth, a few knots (as Gait2354's), not a polynomial
    sp = osim.SimmSpline()
    for q in [0.0, 0.4, 0.8, 1.2, 1.6, 2.0]:
        sp.addPoint(q, 0.005 * math.sin(1.3 * q) - 0.002 * q)
    return _write(_custom("custom_simmspline", sp), folder)


def custom_rangeless(folder, default: float = 1.0):
    """`custom_simmspline` as a model that states no range for its flexion (OpenSim's default,
    -10..10 rad, applies), while the spline's knots cover 0.4..1.6 rad, as a rat hindlimb's knee: the
    `<range>` element is removed from the written file (OpenSim writes every property)."""
    sp = osim.SimmSpline()
    for q in [0.4, 0.7, 1.0, 1.3, 1.6]:
        sp.addPoint(q, 0.02 * math.sin(3.0 * q) - 0.01 * q * q)
    path = _write(_custom("custom_rangeless", sp), folder)
    from lxml import etree

    doc = etree.parse(str(path))
    for c in doc.iter("Coordinate"):
        if c.get("name") == "flex":
            for r in c.findall("range"):
                c.remove(r)
            for d in c.findall("default_value"):  # inside the knots unless said otherwise
                d.text = repr(float(default))
    doc.write(str(path), xml_declaration=True, encoding="UTF-8")
    return path


def custom_multiplier(folder):
    inner = osim.LinearFunction(1.0, 0.0)
    inner.thisown = False  # the MultiplierFunction owns (and frees) the function it scales
    return _write(_custom("custom_multiplier", osim.MultiplierFunction(inner, 0.008)), folder)


def pin_offset(folder):
    """PinJoint whose parent and child offset frames are both translated and rotated."""
    m = _model("pin_offset")
    g = m.getGround()
    upper = _body(m, "upper")
    m.addJoint(osim.WeldJoint("base", g, V(0.1, 1.0, -0.05), V(0.2, 0.0, 0.1), upper, V(0, 0, 0), V(0, 0, 0)))
    lower = _body(m, "lower", 0.8, 0.25)
    j = osim.PinJoint("elbow", upper, V(0.01, -0.3, 0.02), V(0.3, -0.2, 0.5), lower, V(-0.01, 0.02, 0.005),
                      V(-0.1, 0.4, 0.2))
    m.addJoint(j)
    _range(j.upd_coordinates(0), -0.5, 2.0)
    j.upd_coordinates(0).setName("elbow_flex")
    _muscle(m, "flexor", [("o", upper, (0.02, -0.1, 0.01)), ("i", lower, (0.02, -0.06, 0.0))])
    _muscle(m, "extensor", [("o", upper, (-0.02, -0.15, 0.0)), ("i", lower, (-0.03, 0.02, 0.0))])
    return _write(m, folder)


def slider(folder):
    """SliderJoint (along the offset frame's x) between two bodies, the parent welded to ground."""
    m = _model("slider")
    g = m.getGround()
    base = _body(m, "base")
    m.addJoint(osim.WeldJoint("weld", g, V(0, 1.0, 0), V(0, 0, 0.3), base, V(0, 0, 0), V(0, 0, 0)))
    cart = _body(m, "cart", 0.5, 0.1)
    j = osim.SliderJoint("rail", base, V(0, -0.2, 0), V(0, 0.4, 0), cart, V(0.01, 0, 0), V(0, 0, 0))
    m.addJoint(j)
    _range(j.upd_coordinates(0), -0.1, 0.15)
    j.upd_coordinates(0).setName("rail_x")
    _muscle(m, "puller", [("o", base, (0.2, -0.2, 0.02)), ("i", cart, (0.0, 0.01, 0.0))])
    _muscle(m, "pusher", [("o", base, (-0.2, -0.15, 0.0)), ("i", cart, (0.0, -0.01, 0.01))])
    return _write(m, folder)


def _two_body(name: str, make_joint, ranges):
    m = _model(name)
    g = m.getGround()
    upper = _body(m, "upper")
    m.addJoint(osim.WeldJoint("base", g, V(0, 1.0, 0), V(0, 0, 0), upper, V(0, 0, 0), V(0, 0, 0)))
    lower = _body(m, "lower", 0.8, 0.25)
    j = make_joint(upper, lower)
    m.addJoint(j)
    for i, (cname, lo, hi) in enumerate(ranges):
        c = j.upd_coordinates(i)
        c.setName(cname)
        _range(c, lo, hi)
    _muscle(m, "front", [("o", upper, (0.03, -0.1, 0.02)), ("i", lower, (0.02, -0.05, 0.015))])
    _muscle(m, "back", [("o", upper, (-0.03, -0.12, -0.02)), ("i", lower, (-0.025, -0.06, -0.01))])
    return m


def universal(folder):
    return _write(_two_body("universal", lambda p, c: osim.UniversalJoint(
        "wrist", p, V(0, -0.3, 0), V(0.1, 0, 0), c, V(0, 0.01, 0), V(0, 0, 0)),
        [("wrist_flex", -0.8, 0.8), ("wrist_dev", -0.4, 0.4)]), folder)


def ball(folder):
    return _write(_two_body("ball", lambda p, c: osim.BallJoint(
        "shoulder", p, V(0, -0.3, 0), V(0, 0.2, 0), c, V(0, 0, 0), V(0, 0, 0)),
        [("sh_x", -0.7, 0.7), ("sh_y", -0.6, 0.6), ("sh_z", -0.9, 0.9)]), folder)


def gimbal(folder):
    return _write(_two_body("gimbal", lambda p, c: osim.GimbalJoint(
        "hip", p, V(0, -0.3, 0), V(0, 0, 0.2), c, V(0, 0.02, 0), V(0, 0, 0)),
        [("hip_x", -0.7, 0.7), ("hip_y", -0.6, 0.6), ("hip_z", -0.9, 0.9)]), folder)


def planar(folder):
    return _write(_two_body("planar", lambda p, c: osim.PlanarJoint(
        "plane", p, V(0, -0.3, 0), V(0, 0, 0), c, V(0, 0, 0), V(0, 0, 0)),
        [("plane_rz", -0.8, 0.8), ("plane_tx", -0.05, 0.05), ("plane_ty", -0.04, 0.04)]), folder)


def free(folder):
    """A floating root (FreeJoint to ground) carrying a pinned second body."""
    m = _model("free")
    g = m.getGround()
    trunk = _body(m, "trunk", 5.0, 0.4)
    fj = osim.FreeJoint("root", g, V(0, 0, 0), V(0, 0, 0), trunk, V(0, 0, 0), V(0, 0, 0))
    m.addJoint(fj)
    for i, (cname, lo, hi, d) in enumerate([("rx", -0.5, 0.5, 0.0), ("ry", -0.6, 0.6, 0.0), ("rz", -0.7, 0.7, 0.0),
                                             ("tx", -1, 1, 0.0), ("ty", 0.5, 1.5, 1.0), ("tz", -1, 1, 0.0)]):
        c = fj.upd_coordinates(i)
        c.setName(cname)
        _range(c, lo, hi, d)
    leg = _body(m, "leg", 1.0, 0.3)
    j = osim.PinJoint("hip", trunk, V(0, -0.4, 0.05), V(0, 0, 0), leg, V(0, 0, 0), V(0, 0, 0))
    m.addJoint(j)
    _range(j.upd_coordinates(0), -1.0, 1.0)
    j.upd_coordinates(0).setName("hip_flex")
    _muscle(m, "hip_flexor", [("o", trunk, (0.05, -0.3, 0.05)), ("i", leg, (0.03, -0.08, 0.0))])
    return _write(m, folder)


def weld_root(folder):
    """The root welded to ground with an offset and a rotation: it must stay welded there."""
    m = _model("weld_root")
    g = m.getGround()
    upper, lower = _pin_arm(m, g)  # its shoulder is the weld, offset by 1 m in y
    _muscle(m, "flexor", [("o", upper, (0.02, -0.1, 0.01)), ("i", lower, (0.02, -0.06, 0.0))])
    return _write(m, folder)


def coupler(folder):
    """Two pins, the second's coordinate tied to the first's by a CoordinateCouplerConstraint; one
    muscle crosses both joints, so its moment arm about the independent one carries the coupling."""
    m = _model("coupler")
    g = m.getGround()
    upper, lower = _pin_arm(m, g)
    hand, _ = _wrist(m, lower, -1.5, 1.5, 0.15)
    cc = osim.CoordinateCouplerConstraint()
    cc.setName("wrist_follows_elbow")
    cc.setIndependentCoordinateNames(osim.ArrayStr("elbow_flex", 1))
    cc.setDependentCoordinateName("wrist_flex")
    cc.setFunction(osim.LinearFunction(0.5, 0.0))
    m.addConstraint(cc)
    _muscle(m, "long_flexor", [("o", upper, (0.02, -0.1, 0.01)), ("v", lower, (0.02, -0.2, 0.0)),
                               ("i", hand, (0.015, -0.05, 0.0))])
    _muscle(m, "elbow_flexor", [("o", upper, (0.02, -0.15, 0.0)), ("i", lower, (0.02, -0.05, 0.0))])
    return _write(m, folder)


def locked(folder):
    """A locked coordinate (held at a non-zero default) between two free ones."""
    m = _model("locked")
    g = m.getGround()
    upper, lower = _pin_arm(m, g)
    hand, c = _wrist(m, lower, -1.0, 1.0, 0.4)
    c.setDefaultLocked(True)
    _muscle(m, "long_flexor", [("o", upper, (0.02, -0.1, 0.01)), ("v", lower, (0.02, -0.2, 0.0)),
                               ("i", hand, (0.015, -0.05, 0.0))])
    return _write(m, folder)


# --- paths ----------------------------------------------------------------------------------------
def pathpoint(folder):
    m = _model("pathpoint")
    upper, lower = _pin_arm(m, m.getGround())
    _muscle(m, "flexor", [("o", upper, (0.02, -0.05, 0.01)), ("v1", upper, (0.03, -0.2, 0.01)),
                          ("v2", lower, (0.025, -0.02, 0.0)), ("i", lower, (0.015, -0.1, 0.0))])
    _muscle(m, "extensor", [("o", upper, (-0.02, -0.1, 0.0)), ("v", upper, (-0.025, -0.28, 0.0)),
                            ("i", lower, (-0.02, 0.03, 0.0))])
    return _write(m, folder)


def conditional(folder, name: str = "conditional", off_path: float = 0.0):
    """A ConditionalPathPoint on the lower body, active over the upper half of the elbow's range. It
    is placed on the straight path at the switch (as OpenSim's own models place theirs), so the path
    length is continuous there and the point bends the path outward beyond it, like a wrap; moved
    `off_path` (m) outward, the length jumps at the switch."""
    m = _model(name)
    upper, lower = _pin_arm(m, m.getGround())
    via, insertion = np.array([-0.025, -0.28, 0.0]), np.array([-0.02, -0.03, 0.0])
    cp = switch_point(m, lower, via, insertion, off_path)
    _muscle(m, "extensor", [("o", upper, (-0.02, -0.1, 0.0)), ("v", upper, tuple(via)), cp,
                            ("i", lower, tuple(insertion))])
    return _write(m, folder)


def switch_point(m: osim.Model, lower, via, insertion, off_path: float = 0.0, switch: float = 1.0):
    """A ConditionalPathPoint on `lower` (the pin arm's, elbow at y = -0.3 of upper) active from an
    elbow angle of `switch` to the range's end, placed midway along the straight path from `via`
    (upper) to `insertion` (lower) at the switch, then `off_path` outward (-x: the extensor side)."""
    joint = np.array([0.0, -0.3, 0.0])
    c, s = math.cos(switch), math.sin(switch)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    on_path = via + 0.5 * (joint + Rz @ insertion - via) + np.array([-off_path, 0.0, 0.0])
    cp = osim.ConditionalPathPoint()
    cp.setName("c")
    cp.setParentFrame(lower)
    cp.set_location(V(*(Rz.T @ (on_path - joint))))
    cp.setCoordinate(m.getCoordinateSet().get("elbow_flex"))
    cp.setRangeMin(switch)
    cp.setRangeMax(2.2)
    return cp


def conditional_jump(folder):
    """`conditional` with its point 15 mm off the straight path at the switch: the length jumps there,
    as Gait2354's psoas does at a hip flexion of -90 deg."""
    return conditional(folder, "conditional_jump", 0.015)


def conditional_wrist(folder):
    """ConditionalPathPoints that switch on past a wrist angle (as the Wrist model's flexors): one on
    the forearm, two on the hand, each on the straight path at the switch, so that beyond it they
    bend the path around the wrist. At the wrist's default all are off, and the path runs straight
    from the upper arm to the hand: a carrier must then keep off its way over the whole elbow range."""
    m = _model("conditional_wrist")
    upper, lower = _pin_arm(m, m.getGround())
    hand, wrist = _wrist(m, lower, -0.8, 1.5, 0.0)
    switch = 0.3
    origin, insertion = np.array([0.01, -0.29, 0.0]), np.array([0.015, -0.08, 0.0])
    elbow, joint = np.array([0.0, -0.3, 0.0]), np.array([0.0, -0.25, 0.0])
    c, s = math.cos(switch), math.sin(switch)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    c0, s0 = math.cos(0.3), math.sin(0.3)  # the elbow at its default
    Re = np.array([[c0, -s0, 0.0], [s0, c0, 0.0], [0.0, 0.0, 1.0]])
    start = Re.T @ (origin - elbow)  # the origin in the forearm's frame
    end = joint + Rz @ insertion
    points = []
    for name, body, t in (("c1", lower, 0.7), ("c2", hand, 0.85), ("c3", hand, 0.93)):
        x = start + t * (end - start)
        cp = osim.ConditionalPathPoint()
        cp.setName(name)
        cp.setParentFrame(body)
        cp.set_location(V(*(x if body is lower else Rz.T @ (x - joint))))
        cp.setCoordinate(wrist)
        cp.setRangeMin(switch)
        cp.setRangeMax(1.5)
        points.append(cp)
    _muscle(m, "flexor", [("o", upper, tuple(origin)), *points, ("i", hand, tuple(insertion))])
    return _write(m, folder)


def moving(folder):
    """A MovingPathPoint on the lower body whose x and y follow the elbow (as Gait2354's patellar
    tendon); its z stays constant (a Constant of the elbow)."""
    m = _model("moving")
    upper, lower = _pin_arm(m, m.getGround())
    mp = osim.MovingPathPoint()
    mp.setName("mv")
    mp.setParentFrame(lower)
    coord = m.getCoordinateSet().get("elbow_flex")
    sx, sy = osim.SimmSpline(), osim.SimmSpline()
    for q in [0.0, 0.55, 1.1, 1.65, 2.2]:
        sx.addPoint(q, 0.03 + 0.006 * math.sin(q))
        sy.addPoint(q, -0.02 + 0.004 * q)
    mp.set_x_location(sx)
    mp.set_y_location(sy)
    mp.set_z_location(osim.Constant(0.005))
    mp.setXCoordinate(coord)
    mp.setYCoordinate(coord)
    mp.setZCoordinate(coord)  # OpenSim needs all three sockets connected, even for a constant
    _muscle(m, "extensor", [("o", upper, (0.02, -0.1, 0.0)), mp])
    return _write(m, folder)


def _extensor_cylinder(name, translation, rotation):
    """The elbow's wrap cylinder of the extensor models (radius 16 mm, on the -x side), in the frame
    that will own it."""
    cyl = osim.WrapCylinder()
    cyl.setName(name)
    cyl.set_radius(0.016)
    cyl.set_length(0.1)
    cyl.set_translation(V(*translation))
    cyl.set_xyz_body_rotation(V(*rotation))
    cyl.set_quadrant("-x")
    return cyl


def wrap_cylinder(folder):
    """An extensor over a cylinder at the elbow (as Arm26's triceps over TRI)."""
    m = _model("wrap_cylinder")
    upper, lower = _pin_arm(m, m.getGround())
    cyl = _extensor_cylinder("elbow_cyl", (0, -0.3, 0), (0, 0, 0))
    upper.addWrapObject(cyl)
    mus = _muscle(m, "extensor", [("o", upper, (-0.02, -0.1, 0.0)), ("i", lower, (-0.02, -0.04, 0.0))])
    mus.updGeometryPath().addPathWrap(cyl)
    return _write(m, folder)


def wrap_sphere(folder):
    """A muscle over a sphere at the elbow on whichever side is shorter (quadrant all): it wraps
    behind the elbow at first and in front of it past about 35 degrees, where its moment arm changes
    sign; both engines must agree on the switch. (A one-sided quadrant cannot hold this path over
    the range: OpenSim's sphere then gives up and cuts through the sphere past about 65 degrees.)"""
    m = _model("wrap_sphere")
    upper, lower = _pin_arm(m, m.getGround())
    sph = osim.WrapSphere()
    sph.setName("elbow_ball")
    sph.set_radius(0.018)
    sph.set_translation(V(0, -0.3, 0))
    sph.set_quadrant("all")
    upper.addWrapObject(sph)
    mus = _muscle(m, "extensor", [("o", upper, (-0.022, -0.1, 0.004)), ("i", lower, (-0.022, -0.04, 0.002))])
    mus.updGeometryPath().addPathWrap(sph)
    return _write(m, folder)


def wrap_ground(folder):
    """An extensor over a cylinder on ground (not on a body) at the elbow, turned about its axis so
    that its quadrant is not along a frame axis: the .osim back end must write ground's own
    WrapObjectSet, and MuJoCo's world carries the wrapping geom."""
    m = _model("wrap_ground")
    upper, lower = _pin_arm(m, m.getGround())  # the elbow is at (0, 0.7, 0) in ground
    cyl = _extensor_cylinder("ground_cyl", (0, 0.7, 0), (0, 0, 0.2))
    m.updGround().addWrapObject(cyl)
    mus = _muscle(m, "extensor", [("o", upper, (-0.02, -0.1, 0.0)), ("i", lower, (-0.02, -0.04, 0.0))])
    mus.updGeometryPath().addPathWrap(cyl)
    return _write(m, folder)


BUILDERS = {f.__name__: f for f in (
    custom_linear, custom_polynomial, custom_simmspline, custom_multiplier, pin_offset, slider, universal,
    ball, gimbal, planar, free, weld_root, coupler, locked, pathpoint, conditional, conditional_jump,
    conditional_wrist, moving,
    wrap_cylinder, wrap_sphere, wrap_ground)}
# every pair within the bar; not conditional_jump, out of reach by construction (tests/test_continuity.py)
MODELS = [n for n in BUILDERS if n != "conditional_jump"]
# conversions that need no approximation of the kinematics: every body frame must agree with OpenSim
# to round-off (a SimmSpline becomes a fitted polynomial; the rest are exact in MuJoCo)
EXACT = [n for n in MODELS if n != "custom_simmspline"]


def build(name: str, folder) -> Path:
    return BUILDERS[name](Path(folder))
