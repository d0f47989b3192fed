"""A coordinate's range where its model states none: the domain of the splines its joints follow.

OpenSim gives a coordinate without `<range>` the range -10..10 (rad or m): a default, not the
model's statement. A rat hindlimb (rat_hindlimb_faz1a) states no range anywhere, and its knee's
splines have knots on -2.62..-0.35 rad only. Fitted over +-10 rad, its couplings missed the knee
frames by 2 cm where the data is, and its moment arms were validated at angles no rat reaches. Such a
coordinate is fitted and validated over its splines' knots instead (their union, widened to its
default value, within OpenSim's range), and the reader's notes say so. A clamped coordinate keeps
its range: OpenSim enforces it. The reader and the validation both apply this to the model they
load, so they work on the same ranges. A coordinate that drives no spline keeps OpenSim's range,
and so does one with a stated range."""

from __future__ import annotations

from mbuild.inputs.osim_forces import owned

# OpenSim Functions defined by knots (their x values are where the model's data is)
KNOTTED = ("SimmSpline", "NaturalCubicSpline", "GCVSpline", "PiecewiseLinearFunction",
           "PiecewiseConstantFunction")


def stated(coordinate) -> bool:
    """Whether the model file gives the coordinate a range (OpenSim's default is -10..10 otherwise)."""
    return not coordinate.getPropertyByName("range").getValueIsDefault()


def _knots(opensim, f) -> tuple[float, float] | None:
    name = f.getConcreteClassName()
    if name not in KNOTTED:
        return None
    g = getattr(opensim, name).safeDownCast(f)
    n = g.getSize()
    if n < 2:
        return None
    xs = [float(g.getX(i)) for i in range(n)]
    return min(xs), max(xs)


def spline_domains(opensim, osim) -> dict[str, tuple[float, float]]:
    """Per coordinate, the union of the knots' spans of the spline-shaped functions of it: the
    CustomJoints' transform axes and the CoordinateCouplerConstraints (their independent coordinate)."""
    out: dict[str, tuple[float, float]] = {}

    def add(coord: str, span):
        if span is not None:
            lo, hi = out.get(coord, span)
            out[coord] = (min(lo, span[0]), max(hi, span[1]))

    # owned(): a joint or constraint outside its set (in a <components> list) counts too
    for j in owned(opensim, osim, "Joint"):
        if j.getConcreteClassName() != "CustomJoint":
            continue
        st = opensim.CustomJoint.safeDownCast(j).getSpatialTransform()
        for k in range(6):
            ta = st.getTransformAxis(k)
            names = ta.getCoordinateNamesInArray()
            if names.getSize() == 1 and ta.hasFunction():
                add(names.get(0), _knots(opensim, ta.getFunction()))
    for c in owned(opensim, osim, "Constraint"):
        if c.getConcreteClassName() != "CoordinateCouplerConstraint":
            continue
        cc = opensim.CoordinateCouplerConstraint.safeDownCast(c)
        names = cc.getIndependentCoordinateNames()
        if names.getSize() == 1:
            add(names.get(0), _knots(opensim, cc.getFunction()))
    return out


def apply(opensim, osim) -> dict[str, tuple[float, float]]:
    """Narrow each coordinate that states no range to its splines' knots (in the loaded model only,
    never its file); returns those narrowed, with the range they now have."""
    narrowed = {}
    cs = osim.getCoordinateSet()
    for name, (lo, hi) in sorted(spline_domains(opensim, osim).items()):
        if not cs.contains(name):
            continue
        c = cs.get(name)
        if stated(c) or c.get_clamped():  # clamped, OpenSim enforces its default range: kept as it is
            continue
        # the default value too: the default state is one the model states (the rat's knee: 0, past
        # its knots' -0.35), and MuJoCo's qpos0 is there
        v = c.getDefaultValue()
        lo, hi = max(min(lo, v), c.getRangeMin()), min(max(hi, v), c.getRangeMax())
        if hi > lo and (lo > c.getRangeMin() or hi < c.getRangeMax()):
            c.setRangeMin(lo)
            c.setRangeMax(hi)
            narrowed[name] = (lo, hi)
    return narrowed
