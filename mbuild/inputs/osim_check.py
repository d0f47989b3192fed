"""The numbers of an .osim document, checked before OpenSim reads it: where OpenSim meets a value it
cannot parse ("a b c", "--1", too few numbers) it silently keeps the property's default (gravity
becomes -9.80665 y, a range `5` becomes [-10, 10], a radius `--1` a 1 m cylinder). Every property
mbuild uses is checked here for its count of numbers, finiteness and range, named by its element
path."""

from __future__ import annotations

import math

from mbuild.core.errors import MbuildError

BIG = 1e6  # |number| above this in a length, angle or mass is a broken file, not a model
RANGE_BIG = 1e6  # a coordinate's range (rad or m); Rajagopal2016 writes ±99999.9 for "unlimited"
GRAVITY_BIG = 1e3  # m/s^2

# tag -> (count of numbers, lower bound or None, whether the bound is open, what it is)
ARITY = {
    "gravity": (3, None, False, "gravity, m/s^2"),
    "mass_center": (3, None, False, "centre of mass, m"),
    "location": (3, None, False, "point, m"),
    "translation": (3, None, False, "offset, m"),
    "orientation": (3, None, False, "rotation, rad"),
    "xyz_body_rotation": (3, None, False, "rotation, rad"),
    "location_in_parent": (3, None, False, "offset, m"),
    "orientation_in_parent": (3, None, False, "rotation, rad"),
    "axis": (3, None, False, "axis"),
    "dimensions": (3, 0.0, True, "radii, m"),
    "scale_factors": (3, None, False, "scale factors"),
    "inertia": (6, None, False, "inertia Ixx Iyy Izz Ixy Ixz Iyz, kg m^2"),
    "mass": (1, 0.0, False, "mass, kg"),
    "radius": (1, 0.0, True, "radius, m"),
    "inner_radius": (1, 0.0, True, "radius, m"),
    "outer_radius": (1, 0.0, True, "radius, m"),
    "default_value": (1, None, False, "default value"),
    "max_isometric_force": (1, 0.0, False, "force, N"),
    "optimal_fiber_length": (1, 0.0, True, "length, m"),
    "tendon_slack_length": (1, 0.0, False, "length, m"),
    "pennation_angle_at_optimal": (1, 0.0, False, "angle, rad"),
}
# `length` is a number only in these elements (elsewhere it may name something else)
LENGTH_PARENTS = {"WrapCylinder", "Cylinder", "WrapTorus", "Arrow", "Brick"}
RANGE_PARENTS = {"Coordinate", "ConditionalPathPoint"}


def _fail(what: str, f: str, el, xpath) -> MbuildError:
    return MbuildError(what, file=f, key=xpath(el))


def _in_defaults(el) -> bool:
    """Whether the element is inside the model's <defaults> (OpenSim's templates of each type)."""
    return any(a.tag == "defaults" for a in el.iterancestors())


def check_numbers(root, f: str, xpath) -> None:
    """MbuildError naming the first property whose value OpenSim would replace by its default or
    that makes no physical sense; `xpath(el)` names an element."""
    for el in root.iter():
        if not isinstance(el.tag, str) or len(el):
            continue
        up = el.getparent()
        parent = up.tag if up is not None else ""
        tag = el.tag
        if tag == "range" and parent in RANGE_PARENTS:
            spec = (2, None, False, "range min max")
        elif tag == "length" and parent in LENGTH_PARENTS:
            spec = (1, 0.0, True, "length, m")
        elif tag in ARITY:
            spec = ARITY[tag]
        else:
            continue
        n, lo, lo_open, what = spec
        text = (el.text or "").strip()
        words = text.split()
        try:
            values = [float(w) for w in words]
        except ValueError:
            values = None
        shown = text[:80] or "(empty)"
        if values is None or len(values) != n:
            raise _fail(f"{shown!r} is not {n} number{'s' if n > 1 else ''} ({what}); OpenSim would silently use "
                        "its default instead", f, el, xpath)
        if not all(map(math.isfinite, values)):
            raise _fail(f"{shown!r} is not finite ({what})", f, el, xpath)
        big = RANGE_BIG if tag == "range" else GRAVITY_BIG if tag == "gravity" else BIG
        if any(abs(v) > big for v in values):
            raise _fail(f"{shown!r}: a value beyond {big:g} ({what}) is a broken file, not a model", f, el, xpath)
        # a <defaults> entry is a template, not a component: OpenSim's 2.x files (its own
        # twoMusclesOnBlock) write a default muscle of zero fibre length there; its numbers must parse
        # (a component that omits a property takes the template's), not make a muscle
        if lo is not None and any(v < lo or (lo_open and v == lo) for v in values) and not _in_defaults(el):
            raise _fail(f"{shown!r}: expected {'> ' if lo_open else '>= '}{lo:g} ({what})", f, el, xpath)
        if tag == "axis" and math.fsum(v * v for v in values) < 1e-24:
            raise _fail(f"{shown!r}: the axis is the zero vector", f, el, xpath)
        if tag == "range" and values[0] > values[1]:
            raise _fail(f"range {shown}: the minimum exceeds the maximum; expected 'min max'", f, el, xpath)
