"""OpenSim .osim reader: bodies, joints, coordinates, wrap objects, markers and muscles into the IR,
so that mbuild's kinematics evaluates a reference model (Charles et al.'s hindlimb) itself.

Joints: CustomJoint (SpatialTransform rotations that are the identity function of one coordinate
each, or constants; constant translations), PinJoint, WeldJoint, FreeJoint. The joint to ground of
the model's root (a FreeJoint, or a CustomJoint with three rotations and three translations) makes
the root float. Anything the IR cannot express (coupled or spline-driven axes) is refused by name.
Path points: PathPoint; ConditionalPathPoint and MovingPathPoint are read at their fixed location
with a warning. Missing mesh files are a warning, not an error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core.errors import MbuildError
from mbuild.core.model import Body, Dof, Inertial, Joint, LimitSpring, Model, Muscle, PathWrap, Waypoint, WrapObject

MUSCLE_TYPES = ("Millard2012EquilibriumMuscle", "Thelen2003Muscle", "DeGrooteFregly2016Muscle",
                "Millard2012AccelerationMuscle")
WRAP_TYPES = ("WrapCylinder", "WrapEllipsoid", "WrapSphere", "WrapTorus")


class _Bad(ValueError):
    """A malformed value in the .osim: (message, key)."""


def _where(el, tag) -> str:
    name = el.get("name")
    return f"{el.tag}{' ' + name if name else ''}.{tag}"


def _finite(values, el, tag):
    try:
        v = np.array([float(x) for x in values], float)
    except ValueError:
        raise _Bad(f"expected numbers, got {' '.join(values)[:200]!r}", _where(el, tag)) from None
    if not np.all(np.isfinite(v)):
        raise _Bad(f"non-finite value {' '.join(values)[:200]!r}", _where(el, tag))
    return v


def _vec(el, tag, default=None, n=3):
    t = el.findtext(tag)
    if t is None or not t.strip():
        return np.array(default, float) if default is not None else None
    return _finite(t.split(), el, tag)


def _num(el, tag, default=None) -> float:
    t = el.findtext(tag)
    if t is None or not t.strip():
        if default is None:
            raise _Bad("missing value", _where(el, tag))
        return float(default)
    v = _finite(t.split(), el, tag)
    if v.size != 1:
        raise _Bad(f"expected one number, got {t.strip()[:200]!r}", _where(el, tag))
    return float(v[0])


def _body_fixed_xyz(angles) -> np.ndarray:
    return Rotation.from_euler("XYZ", angles).as_matrix()


def _function(el, f, key):
    """(kind, value): 'identity' for LinearFunction 1 0, ('constant', v) for Constant."""
    lin = el.find("LinearFunction")
    if lin is not None:
        a, b = _finite((lin.findtext("coefficients") or "").split(), lin, "coefficients")
        if a == 1.0 and b == 0.0:
            return ("identity", None)
        raise MbuildError(f"LinearFunction {a} x + {b} is not supported (only the identity)", file=f, key=key)
    const = el.find("Constant")
    if const is not None:
        return ("constant", _num(const, "value", 0.0))
    other = next((c.tag for c in el if c.tag not in ("coordinates", "axis")), "none")
    raise MbuildError(f"transform function {other} is not supported", file=f, key=key)


def read(path: Path, warn=print) -> Model:
    """The .osim as an IR model; a malformed document (missing elements, non-numbers, NaN) is a clean
    MbuildError naming the element."""
    path = Path(path)
    f = str(path)
    try:
        return _read(path, f, warn)
    except _Bad as e:
        raise MbuildError(f"malformed .osim: {e.args[0]}", file=f, key=e.args[1]) from None
    except (AttributeError, TypeError, ValueError, KeyError, IndexError, ZeroDivisionError, StopIteration) as e:
        raise MbuildError(f"malformed .osim (a required element or value is missing or wrong): "
                          f"{type(e).__name__}: {str(e)[:200]}", file=f) from None


def _read(path: Path, f: str, warn) -> Model:
    try:
        if path.is_dir():
            raise MbuildError("the .osim is a directory, not a file", file=f)
        root = etree.parse(f).getroot()
    except (OSError, etree.XMLSyntaxError) as e:
        raise MbuildError(f"cannot read .osim: {e}", file=f) from None
    m = root.find("Model")
    if m is None:
        raise MbuildError("no <Model> element", file=f)
    bodies: dict[str, Body] = {}
    for b in m.iterfind("BodySet/objects/Body"):
        name = b.get("name")
        I = _vec(b, "inertia", [0] * 6)
        inertia = np.array([[I[0], I[3], I[4]], [I[3], I[1], I[5]], [I[4], I[5], I[2]]])
        bodies[name] = Body(name, "hindlimb", None,
                            Inertial(_num(b, "mass", 0.0), _vec(b, "mass_center", [0, 0, 0]), inertia))
        for mesh in b.iterfind(".//Mesh"):
            mf = mesh.findtext("mesh_file")
            if mf and not (path.parent / mf).is_file() and not (path.parent / "Geometry" / mf).is_file():
                warn(f"warning: {f}: body {name}: mesh file {mf} not found (geometry is not needed here)")
    frames = {}
    for fr in m.iter("PhysicalOffsetFrame"):
        frames[(fr.getparent().getparent().get("name"), fr.get("name"))] = (
            fr.findtext("socket_parent").strip().split("/")[-1],
            _vec(fr, "translation", [0, 0, 0]),
            _body_fixed_xyz(_vec(fr, "orientation", [0, 0, 0])),
        )
    joints: dict[str, Joint] = {}
    root_body = None
    for j in m.find("JointSet/objects"):
        if not isinstance(j.tag, str):
            continue
        jname, jtype = j.get("name"), j.tag
        key = f"{jtype} {jname}"
        pf = frames[(jname, j.findtext("socket_parent_frame").strip())]
        cf = frames[(jname, j.findtext("socket_child_frame").strip())]
        parent, child = pf[0], cf[0]
        coords = {c.get("name"): c for c in j.iterfind("coordinates/Coordinate")}

        def dof(name, axis):
            c = coords[name]
            lo, hi = _vec(c, "range", [-math.pi, math.pi])
            if not np.linalg.norm(axis) > 0:
                raise _Bad("zero rotation axis", f"{key}.{name}")
            return Dof(name, np.asarray(axis, float) / np.linalg.norm(axis), float(lo), float(hi),
                       locked=c.findtext("locked", "false").strip() == "true")

        if parent == "ground":
            root_body = child
            if jtype not in ("FreeJoint", "CustomJoint", "WeldJoint"):
                raise MbuildError("the root's joint to ground must be Free, Custom or Weld", file=f, key=key)
            continue
        rotation_dofs, fixed_rot, offset = [], np.eye(3), np.zeros(3)
        if jtype == "CustomJoint":
            for ta in j.iterfind("SpatialTransform/TransformAxis"):
                axis = _vec(ta, "axis")
                names = (ta.findtext("coordinates") or "").split()
                kind, value = _function(ta, f, f"{key}.{ta.get('name')}")
                is_rot = ta.get("name").startswith("rotation")
                if kind == "constant":
                    if value == 0.0:
                        continue
                    if not is_rot:
                        offset = offset + value * axis
                        continue
                    if rotation_dofs:
                        raise MbuildError("a constant rotation after a coordinate's is not supported",
                                          file=f, key=f"{key}.{ta.get('name')}")
                    fixed_rot = fixed_rot @ Rotation.from_rotvec(axis / np.linalg.norm(axis) * value).as_matrix()
                    continue
                if not is_rot:
                    raise MbuildError("translations driven by coordinates are not supported", file=f,
                                      key=f"{key}.{ta.get('name')}")
                if len(names) != 1:
                    raise MbuildError("each rotation must follow exactly one coordinate", file=f,
                                      key=f"{key}.{ta.get('name')}")
                rotation_dofs.append(dof(names[0], axis))
        elif jtype == "PinJoint":
            rotation_dofs.append(dof(next(iter(coords)), [0, 0, 1]))
        elif jtype != "WeldJoint":
            raise MbuildError(f"joint type {jtype} is not supported here", file=f, key=key)
        joints[child] = Joint(jname, parent, child, pf[1] + pf[2] @ offset, pf[2] @ fixed_rot, rotation_dofs,
                              child_position=cf[1], child_rotation=cf[2])
    if root_body is None:
        raise MbuildError("no joint to ground: cannot tell the root body", file=f)
    for name, b in bodies.items():
        if name != root_body and name not in joints:
            raise MbuildError(f"body {name} has no joint", file=f)
    model = Model(m.get("name"), root_body, True, bodies, joints, LimitSpring(0.0, 0.0, 0.1))
    for b in m.iterfind("BodySet/objects/Body"):
        for w in b.iterfind("WrapObjectSet/objects/*"):
            if w.tag not in WRAP_TYPES:
                continue
            dims = {"WrapSphere": ["radius"], "WrapCylinder": ["radius", "length"],
                    "WrapEllipsoid": ["dimensions"], "WrapTorus": ["inner_radius", "outer_radius"]}[w.tag]
            values = np.concatenate([_vec(w, d, [0]) for d in dims])
            model.wrap_objects[w.get("name")] = WrapObject(
                w.get("name"), b.get("name"), w.tag, _vec(w, "translation", [0, 0, 0]),
                _body_fixed_xyz(_vec(w, "xyz_body_rotation", [0, 0, 0])), (w.findtext("quadrant") or "all").strip(),
                values)
    for mk in m.iterfind("MarkerSet/objects/Marker"):
        model.markers[mk.get("name")] = Waypoint(mk.findtext("socket_parent_frame").strip().split("/")[-1],
                                                 _vec(mk, "location"))
    for el in m.iterfind("ForceSet/objects/*"):
        if el.tag not in MUSCLE_TYPES:
            continue
        name = el.get("name")
        pts = []
        for pp in el.iterfind(".//PathPointSet/objects/*"):
            if pp.tag != "PathPoint":
                warn(f"warning: {f}: muscle {name}: {pp.tag} {pp.get('name')} read at its fixed location")
            pts.append(Waypoint(pp.findtext("socket_parent_frame").strip().split("/")[-1], _vec(pp, "location")))
        wraps, path_wraps = [], {}
        for pw in el.iterfind(".//PathWrap"):
            wname = pw.findtext("wrap_object").strip()
            wraps.append(wname)
            rng = _vec(pw, "range", [-1, -1])
            path_wraps[wname] = PathWrap((pw.findtext("method") or "hybrid").strip(), (int(rng[0]), int(rng[1])))
        l_opt = _num(el, "optimal_fiber_length")
        vmax = _num(el, "max_contraction_velocity", 10.0)
        model.muscles[name] = Muscle(
            name, _num(el, "max_isometric_force"), l_opt, _num(el, "tendon_slack_length"),
            _num(el, "pennation_angle_at_optimal", 0.0), vmax * l_opt, pts,
            group="hindlimb", wraps=wraps, path_wraps=path_wraps)
    return model
