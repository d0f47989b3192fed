"""An OpenSim model read through OpenSim's own Python API into the IR, one function per element kind.

OpenSim itself loads the file, so what it handles is handled here: 3.x documents (upgraded on load),
defaults of omitted properties, sockets, frames owned by other components (a joint's offset frame
may sit on another joint's frame: every frame is resolved to its base body with
`findTransformInBaseFrame`).

The IR's root is `ground`. Each joint becomes an IR joint from its parent's base body to its child's:
the parent offset frame is the IR joint frame, the child offset frame the IR child frame. Its motion
(translation then body-fixed rotations, as OpenSim's SpatialTransform) becomes IR DoFs in that order:
  - an axis that is the identity function of a coordinate (or its negative: the axis flips) is the
    coordinate itself, named after it;
  - an axis that is any other function of one coordinate is a driven DoF named `<joint>_<axis>`,
    coupled to the independent coordinate by a polynomial of degree <= 4 (MuJoCo's joint equality),
    fitted to OpenSim's own function over the coordinate's range (fit error in the coupling);
  - a constant axis is folded into the joint frame where it comes before any moving rotation, else a
    DoF held at the constant (exact).
A CoordinateCouplerConstraint couples its dependent coordinate the same way; functions of a
dependent coordinate are composed with its coupling, so every driver is an independent coordinate.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from mbuild.core.outfolder import regular_input
from mbuild.inputs.osim_check import check_numbers
from mbuild.core.errors import MbuildError
from mbuild.core.simtk import vec3
from mbuild.inputs import check
from mbuild.inputs import osim_forces as forces
from mbuild.inputs import osim_ranges
from mbuild.inputs.choices import DEFAULT, Choices
from mbuild.inputs.osim_forces import element
from mbuild.core.model import (Body, Coupling, Dof, Inertial, Joint, LimitSpring, Model, Muscle, PathWrap, VisualShape,
                               Waypoint, WrapObject)

# the physics choices (min_mass, min_inertia, coupling_degree, limits, ...) are data: choices.py
FIT_SAMPLES = 401

JOINT_TYPES = ("CustomJoint", "PinJoint", "SliderJoint", "UniversalJoint", "BallJoint", "GimbalJoint",
               "PlanarJoint", "FreeJoint", "WeldJoint")
WRAP_TYPES = ("WrapCylinder", "WrapSphere", "WrapEllipsoid", "WrapTorus")
PATH_POINT_TYPES = ("PathPoint", "ConditionalPathPoint", "MovingPathPoint")
NO_MESH_FILE = ("", "Unassigned")  # mesh_file values that name no file (OpenSim loads them silently)


@dataclass
class Notes:
    """What the reader approximated or left out, for the report."""

    massless: list[str] = field(default_factory=list)
    unphysical_inertia: list[str] = field(default_factory=list)
    conditional_points: list[dict] = field(default_factory=list)
    moving_points: list[dict] = field(default_factory=list)
    skipped_forces: list[str] = field(default_factory=list)  # element path: why it is not converted
    meshes: dict[str, list[dict]] = field(default_factory=dict)  # body -> [{file, R, p, scale}]
    missing_meshes: list[str] = field(default_factory=list)
    skipped_geometry: list[str] = field(default_factory=list)  # display geometry not drawn: element, why
    dependent: dict[str, str] = field(default_factory=dict)  # coordinate -> how it is represented
    limits: dict[str, str] = field(default_factory=dict)  # coordinate -> where its MJCF limit comes from
    ranges: dict[str, str] = field(default_factory=dict)  # coordinate -> its range where the model states none
    default_violations: list[str] = field(default_factory=list)  # constraints the default state breaks
    version: int = 0
    # conditional path points left for the pipeline's fit (stages.conditional), with the live OpenSim
    # model, its state and the choices it needs: a reader only reads
    pending_conditional: list[dict] = field(default_factory=list)
    live: tuple | None = field(default=None, repr=False)


_frame = forces.frame  # (base body, R, p) of a frame: one definition, with the other readers'


def _fn(opensim, f):
    """A vectorised callable of one variable for an OpenSim Function."""
    def call(x):
        x = np.atleast_1d(np.asarray(x, float))
        return np.array([f.calcValue(opensim.Vector(1, float(v))) for v in x])
    return call


def _linear(opensim, f) -> tuple[float, float] | None:
    """(slope, intercept) if f is a LinearFunction."""
    if f.getConcreteClassName() != "LinearFunction":
        return None
    lf = opensim.LinearFunction.safeDownCast(f)
    return float(lf.getSlope()), float(lf.getIntercept())


def fit(func, lo: float, hi: float, exact: np.ndarray | None = None,
        degree: int = DEFAULT.coupling_degree) -> tuple[np.ndarray, float, float]:
    """Power-basis coefficients (of `degree`) of `func` over [lo, hi] and the fit's RMS and max error;
    `exact` coefficients are used as they are (error 0)."""
    if exact is not None:
        return np.asarray(exact, float), 0.0, 0.0
    if not hi > lo:
        v = float(func(np.array([lo]))[0])
        return np.array([v]), 0.0, 0.0
    # Chebyshev nodes: the least-squares fit there is close to the minimax one
    t = np.cos(np.pi * (np.arange(FIT_SAMPLES) + 0.5) / FIT_SAMPLES)
    x = 0.5 * (lo + hi) + 0.5 * (hi - lo) * t
    y = func(x)
    coefs = np.polynomial.polynomial.Polynomial.fit(x, y, degree).convert().coef
    xs = np.linspace(lo, hi, 1001)
    err = np.polynomial.polynomial.polyval(xs, coefs) - func(xs)
    coefs = np.where(np.abs(coefs) < 1e-15 * max(1.0, np.abs(coefs).max()), 0.0, coefs)
    return coefs, float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max())


# ---- joints -------------------------------------------------------------------------------------

@dataclass
class _Axis:
    kind: str  # slide | hinge
    axis: np.ndarray
    coord: str | None  # the coordinate the axis follows (None: constant)
    func: object = None  # callable of the coordinate's value
    linear: tuple[float, float] | None = None  # (slope, intercept) if linear
    label: str = ""
    where: str = ""


def _fixed_axes(jtype: str, coords: list[str], where: str) -> list[_Axis]:
    """The motion of the joint types with fixed axes, as OpenSim (Simbody) defines them: translations
    in the parent offset frame first, then body-fixed rotations."""
    e = np.eye(3)

    def hinge(k, c):
        return _Axis("hinge", e[k], c, linear=(1.0, 0.0), label=c, where=where)

    def slide(k, c):
        return _Axis("slide", e[k], c, linear=(1.0, 0.0), label=c, where=where)

    if jtype == "PinJoint":
        return [hinge(2, coords[0])]
    if jtype == "SliderJoint":
        return [slide(0, coords[0])]
    if jtype == "UniversalJoint":
        return [hinge(0, coords[0]), hinge(1, coords[1])]
    if jtype in ("BallJoint", "GimbalJoint"):
        return [hinge(k, coords[k]) for k in range(3)]
    if jtype == "PlanarJoint":  # coordinates rz, tx, ty
        return [slide(0, coords[1]), slide(1, coords[2]), hinge(2, coords[0])]
    if jtype == "FreeJoint":  # coordinates rx, ry, rz, tx, ty, tz
        return [slide(k, coords[3 + k]) for k in range(3)] + [hinge(k, coords[k]) for k in range(3)]
    return []


def _custom_axes(opensim, joint, where: str) -> list[_Axis]:
    st = opensim.CustomJoint.safeDownCast(joint).getSpatialTransform()
    out = []
    # OpenSim's SpatialTransform: translation (in the parent offset frame) then the rotations
    for k in (3, 4, 5, 0, 1, 2):
        ta = st.getTransformAxis(k)
        label = ta.getName()
        here = f"{where}/SpatialTransform/TransformAxis[@name='{label}']"
        names = ta.getCoordinateNamesInArray()
        names = [names.get(i) for i in range(names.size())]
        axis = vec3(ta.getAxis())
        if not np.linalg.norm(axis) > 0:
            raise MbuildError(f"zero axis of {label}", key=here)
        axis = axis / np.linalg.norm(axis)
        kind = "slide" if label.startswith("translation") else "hinge"
        if not ta.hasFunction():
            continue
        f = ta.get_function()
        fname = f.getConcreteClassName()
        if len(names) > 1:
            raise MbuildError(f"{fname} of {len(names)} coordinates ({', '.join(names)}) is not supported: "
                              "a transform axis may follow one coordinate (MuJoCo's joint equality takes one)",
                              key=f"{here}/function")
        func = _fn(opensim, f)
        if fname == "Constant" or not names:
            value = float(func(np.array([0.0]))[0])
            if value != 0.0:
                out.append(_Axis(kind, axis, None, lambda x, v=value: np.full(np.shape(x), v), (0.0, value),
                                 label, here))
            continue
        out.append(_Axis(kind, axis, names[0], func, _linear(opensim, f), label, here))
    return out


def read(path: Path, warn=print, choices: Choices = DEFAULT) -> tuple[Model, Notes]:
    """The model at `path` as IR (root `ground`, not floating) and the reader's notes, made with
    `choices` (the conversion recipe's)."""
    import opensim

    path = Path(path)
    f = str(path)
    root = _check_document(path)
    try:
        opensim.Logger.setLevelString("error")
    except Exception:  # older bindings
        pass
    copy = _utf8_copy(path, root)
    try:
        osim = opensim.Model(str(copy or path))
        narrowed = osim_ranges.apply(opensim, osim)  # before initSystem: the state's ranges are these
        state = osim.initSystem()
    except Exception as e:  # OpenSim raises RuntimeError (sometimes others) with its own message
        unknown = re.search(r"object type '\{?(\w+)\}?' is not a registered Object", str(e))
        el = next(root.iter(unknown.group(1)), None) if unknown else None
        if el is not None:
            raise MbuildError(f"{el.tag} is not a type OpenSim knows (a misspelling, or a plugin's type "
                              "that is not loaded): OpenSim would ignore the element", file=f,
                              key=_xpath(el)) from None
        raise MbuildError(f"OpenSim cannot load the model: {str(e).strip()[:600]}", file=f) from None
    finally:
        if copy is not None:
            copy.unlink()
    notes = Notes()
    for name, (lo, hi) in narrowed.items():
        notes.ranges[name] = (f"{lo:.6g} to {hi:.6g}, the knots of the splines it drives and its default "
                              "value (the model states no range; OpenSim's default is -10 to 10)")
    try:
        return _read(opensim, osim, state, path, notes, warn, choices), notes
    except MbuildError as e:
        if e.file is None:
            raise MbuildError(e.message, file=f, key=e.key) from None
        raise


# properties of lengths, angles, masses and sizes, where an infinite value is a broken model (an
# infinite control limit, as OpenSim writes for actuators, is fine)
FINITE = {"location", "translation", "orientation", "xyz_body_rotation", "mass", "mass_center", "inertia",
          "radius", "length", "dimensions", "inner_radius", "outer_radius", "range", "default_value",
          "scale_factors", "location_in_parent", "orientation_in_parent", "axis"}


def _check_document(path: Path):
    """A clear refusal before OpenSim sees the file: missing, not XML, not an OpenSim document, a
    number that is NaN (or infinite where a length, angle or mass is), a range whose minimum
    exceeds its maximum. Returns the document's root element."""
    f = str(path)
    if not path.exists():
        raise MbuildError("file not found", file=f)
    if path.is_dir():
        raise MbuildError("is a directory, not an .osim file", file=f)
    regular_input(path, ".osim model")  # a FIFO would block the parser
    root = _parse(path).getroot()
    if root.tag != "OpenSimDocument" or root.find("Model") is None:
        raise MbuildError(f"root element <{root.tag}> is not an OpenSim document: expected "
                          "<OpenSimDocument><Model>", file=f, key=f"/{root.tag}")
    # what OpenSim would only warn about or crash on, named by its element path
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        up = el.getparent()
        up2 = up.getparent() if up is not None else None
        # a 4.x joint sits in JointSet/objects, a 3.x one in its child's Body/Joint
        if el.tag.endswith("Joint") and up2 is not None and el.tag not in JOINT_TYPES \
                and ((up.tag, up2.tag) in (("objects", "JointSet"), ("Joint", "Body"))):
            raise MbuildError(f"joint type {el.tag} is not supported; supported: {', '.join(JOINT_TYPES)}",
                              file=f, key=_xpath(el))
        words = (el.text or "").split()
        if not words or len(words) > 64:
            continue
        try:
            values = [float(w) for w in words]
        except ValueError:
            continue
        if any(math.isnan(v) for v in values) or (el.tag in FINITE and not all(map(math.isfinite, values))):
            raise MbuildError(f"{el.text.strip()!r} is not a finite number", file=f, key=_xpath(el))
        if el.tag == "range" and up is not None and up.tag == "Coordinate" \
                and len(values) == 2 and values[0] > values[1]:
            raise MbuildError(f"range {el.text.strip()}: the minimum exceeds the maximum; expected "
                              "'min max'", file=f, key=_xpath(el))
    check_numbers(root, f, _xpath)  # arity, finiteness and range of every number mbuild uses
    return root


def _parse(path: Path):
    """The document as lxml reads it, accepting what OpenSim writes and reads: element names with
    `::` (OpenSim 4.6 writes `HuntCrossleyForce::ContactParametersSet` itself; XML namespaces make
    that a QName error, which is the only error forgiven) and any encoding the declaration states
    (UTF-16, ISO-8859-1: lxml decodes them; `read` hands OpenSim a UTF-8 copy). Anything else that
    is not well-formed XML is refused."""
    from lxml import etree

    f = str(path)
    if not path.is_file():  # stat only: opening a FIFO would block until a writer comes
        raise MbuildError("not a regular file (a FIFO, socket or device); expected an .osim file", file=f)
    parser = etree.XMLParser(huge_tree=True, recover=True)
    try:
        doc = etree.parse(f, parser)
    except (OSError, etree.XMLSyntaxError) as e:
        raise MbuildError(f"not an XML document ({e}); expected an OpenSim .osim model", file=f) from None
    errors = [e for e in parser.error_log if e.level >= etree.ErrorLevels.ERROR
              and not (e.domain == etree.ErrorDomains.NAMESPACE and e.type_name == "NS_ERR_QNAME")]
    if errors or doc.getroot() is None:
        e = errors[0] if errors else None
        why = f"{e.message.strip()}, line {e.line}" if e is not None else "no root element"
        raise MbuildError(f"not an XML document ({why}); expected an OpenSim .osim model", file=f)
    return doc


def _utf8_copy(path: Path, root):
    """A temporary UTF-8 copy of a document in another encoding (Simbody's XML reader takes UTF-8
    and single-byte text only: a UTF-16 file fails inside OpenSim, and an ISO-8859-1 name would
    reach the IR as raw bytes), or None when the file is UTF-8 (or ASCII) already."""
    import tempfile

    from lxml import etree

    encoding = (root.getroottree().docinfo.encoding or "UTF-8").upper().replace("_", "-")
    if encoding in ("UTF-8", "UTF8", "ASCII", "US-ASCII"):
        return None
    fd, name = tempfile.mkstemp(suffix=".osim", prefix=f".{path.stem}-utf8-")
    with os.fdopen(fd, "wb") as out:
        out.write(etree.tostring(root.getroottree(), encoding="UTF-8", xml_declaration=True))
    return Path(name)


def _xpath(el) -> str:
    """/OpenSimDocument/Model/JointSet/objects/EllipsoidJoint[@name='knee_r']: an element's path,
    named where it has a name."""
    parts = []
    while el is not None:
        parts.append(el.tag + (f"[@name='{el.get('name')}']" if el.get("name") else ""))
        el = el.getparent()
    return "/" + "/".join(reversed(parts))


def _read(opensim, osim, state, path: Path, notes: Notes, warn, ch: Choices) -> Model:
    bodies = {"ground": Body("ground", "ground")}
    # a Body or Joint may sit in the model's <components> rather than its BodySet / JointSet
    # (OpenSim simulates it all the same): owned() finds both
    for b in forces.owned(opensim, osim, "Body"):
        bodies[b.getName()] = _body(b, notes, ch)
    coords = {c.getName(): c for c in osim.getCoordinateSet()}
    couplers = _couplers(opensim, osim)
    joints, specs = {}, {}
    for j in forces.owned(opensim, osim, "Joint"):
        jtype = j.getConcreteClassName()
        where = element(jtype, j.getName())
        if jtype not in JOINT_TYPES:
            raise MbuildError(f"joint type {jtype} is not supported; supported: {', '.join(JOINT_TYPES)}",
                              key=where)
        names = [j.get_coordinates(k).getName() for k in range(j.numCoordinates())]
        axes = _custom_axes(opensim, j, where) if jtype == "CustomJoint" else _fixed_axes(jtype, names, where)
        specs[j.getName()] = (j, jtype, axes, where)
    # which coordinate each identity axis stands for (the first such axis of each)
    own = {}
    for jname, (_, _, axes, _) in specs.items():
        for a in axes:
            if a.coord is not None and a.linear and abs(a.linear[0]) == 1.0 and a.linear[1] == 0.0 \
                    and a.coord not in own:
                own[a.coord] = (jname, id(a))
    hidden = _spline_only(specs, own, coords, couplers)
    model = Model(osim.getName(), "ground", False, bodies, joints, LimitSpring(0.0, 0.0, 0.0))
    model.gravity = vec3(osim.getGravity())
    model.simulation = {"mujoco": {"min_inertia": ch.min_dof_inertia}}
    clf = _limit_forces(opensim, osim, coords)
    couplings: dict[str, Coupling] = {}
    built = {jname: _joint(j, jname, axes, where, own, coords, couplers, couplings, clf, notes, ch)
             for jname, (j, jtype, axes, where) in specs.items()}
    for jname, joints_child in _oriented(built, {n: s[3] for n, s in specs.items()}).items():
        where = specs[jname][3]
        if joints_child.child in joints:
            raise MbuildError(f"body {joints_child.child} is the child of two joints ("
                              f"{joints[joints_child.child].name}, {jname}): closed loops are not supported",
                              key=where)
        if joints_child.child == "ground":
            raise MbuildError("a joint whose child is ground (a reversed joint) is not supported", key=where)
        joints[joints_child.child] = joints_child
    for coord, (parent, R, p, kind) in hidden.items():
        _hidden_joint(model, coords[coord], parent, R, p, kind, ch, notes, clf)
    for name in bodies:
        if name != "ground" and name not in joints:
            raise MbuildError(f"body {name} has no joint", key=element("Body", name))
    # dependent coordinates that have a DoF of their own follow their independent coordinate
    for dep, (indep, func, linear, where) in couplers.items():
        if dep in own:
            driver, h, exact = _resolve(indep, func, linear, couplers, own, where)
            lo, hi = _range(coords[driver])
            coefs, rms, mx = fit(h, lo, hi, exact, ch.coupling_degree)
            couplings[dep] = Coupling(dep, driver, coefs, f"CoordinateCouplerConstraint {where}", rms, mx)
            notes.dependent[dep] = f"joint equality on {driver} (CoordinateCouplerConstraint)"
        else:
            notes.dependent[dep] = f"no joint of its own: its axes follow {_resolve(indep, func, linear, couplers, own, where)[0]}"
    # locked coordinates are held at their default value; what they drive follows them
    held = {}
    for name, c in coords.items():
        if c.get_locked() and name in own and name not in couplings:
            held[name] = Coupling(name, None, np.array([c.getDefaultValue()]), "locked coordinate")
    model.couplings = {**held, **couplings}
    check_order(model)
    model.poses["rest"] = _defaults(model, coords, own)
    for name, c in coords.items():
        if name in own and name not in couplings and name not in held:
            notes.limits[name] = ("none (choices.limits: none)" if ch.limits == "none" else
                                  "CoordinateLimitForce" if name in clf and _limits(c, clf, ch)[3] else
                                  "range (clamped)" if c.get_clamped() else
                                  "range (choices.limits: range)" if ch.limits == "range" else
                                  "none (unclamped: OpenSim does not enforce the range)")
    _wraps(opensim, osim, model)
    _markers(osim, model)
    _muscles(opensim, osim, state, model, notes, warn, (couplers, own, coords, ch))
    notes.skipped_forces += forces.contact_geometry(opensim, osim, model, [path.parent, path.parent / "Geometry"])
    notes.skipped_forces += forces.contact_forces(opensim, osim, model, ch.contact_impact_speed)
    notes.skipped_forces += forces.actuators(opensim, osim, model)
    notes.skipped_forces += forces.passive(opensim, osim, state, model)
    notes.skipped_forces += forces.constraints(opensim, osim, model, ch)
    notes.skipped_forces += _unconverted(opensim, osim)
    for item in notes.skipped_forces:
        warn(f"warning: {path}: not converted: {item}")
    check_order(model)
    notes.default_violations = forces.violated_at_rest(model)
    for item in notes.default_violations:
        warn(f"warning: {path}: {item}")
    _geometry(opensim, osim, path, model, notes, warn)
    return model


ZERO_WIDTH = 1e-12  # rad or m: a conditional point's range this narrow is active at one value alone
IDENTITY_TOL = 1e-9  # rad or m: an axis function this close to q over the range is the identity


def _spline_only(specs, own, coords, couplers) -> dict:
    """Coordinates that drive transform axes but none as LinearFunction 1 0 (Neck6D, MoBL-ARMS):
    an axis whose function is the identity over the range all the same (MoBL-ARMS's wrist spline
    x = y) becomes the coordinate's own; any other gets a hidden joint (returned: coordinate ->
    (parent body, joint frame R, p, kind)) that every axis follows by a fitted polynomial."""
    hidden = {}
    for jname, (j, _, axes, _) in specs.items():
        for a in axes:
            c = a.coord
            if c is None or c in own or c in couplers or c not in coords:
                continue
            lo, hi = _range(coords[c])
            x = np.linspace(lo, hi, 201) if hi > lo else np.array([lo])
            y = a.func(x)
            for sign in (1.0, -1.0):
                if np.abs(y - sign * x).max() <= IDENTITY_TOL:
                    a.linear = (sign, 0.0)
                    own[c] = (jname, id(a))
                    break
    for jname, (j, _, axes, _) in specs.items():
        for a in axes:
            c = a.coord
            if c is None or c in own or c in couplers or c not in coords or c in hidden:
                continue
            parent, R, p = _frame(j.getParentFrame())
            kind = "hinge" if coords[c].getMotionType() == 1 else "slide"  # Coordinate.Rotational = 1
            hidden[c] = (parent, R, p, kind)
    for c in hidden:
        own[c] = ("__hidden__", None)
    return hidden


def _hidden_joint(model: Model, c, parent, R, p, kind, ch: Choices, notes: Notes, clf: dict) -> None:
    """A massless carrier body on the coordinate's joint frame with one DoF named after it: MuJoCo's
    joint for a coordinate that only drives spline axes (they follow it by equalities), limited as
    an identity axis's would be (MoBL-ARMS's wrist flexion has a CoordinateLimitForce: it was left
    unlimited)."""
    name = c.getName()
    carrier = f"{name}_coordinate"
    lo, hi, limited, _ = _limits(c, clf, ch)
    model.bodies[carrier] = Body(carrier, "coordinate_carrier", None,
                                 Inertial(ch.min_mass, np.zeros(3), np.eye(3) * ch.min_inertia))
    model.joints[carrier] = Joint(f"{carrier}_joint", parent, carrier, p, R,
                                  [Dof(name, np.array([0.0, 0.0, 1.0]), lo, hi, locked=bool(c.get_locked()),
                                       kind=kind, limited=limited)])
    model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})[name] = ch.min_dof_inertia
    notes.dependent[name] = ("a hidden joint on a massless carrier body: the coordinate drives only "
                             "spline-shaped axes, which follow it by fitted polynomials")


def _body(b, notes: Notes, ch: Choices) -> Body:
    mass = float(b.getMass())
    com = vec3(b.getMassCenter())
    I = b.getInertia()
    m, p = vec3(I.getMoments()), vec3(I.getProducts())
    inertia = np.array([[m[0], p[0], p[1]], [p[0], m[1], p[2]], [p[1], p[2], m[2]]])
    w, V = np.linalg.eigh(inertia)
    if not mass > 0:
        notes.massless.append(b.getName())
        mass = ch.min_mass
    if not w.min() > 0 or w[0] + w[1] < w[2]:
        # no mass distribution has these moments (one not positive, as Charles's Foot_r's products
        # make it, or A + B < C); MuJoCo refuses them: a non-positive one is floored, then the two
        # smaller are raised in proportion until A + B exceeds C by 1e-6 (relative), a margin that
        # survives MuJoCo re-diagonalising the printed fullinertia
        if mass == float(b.getMass()):
            notes.unphysical_inertia.append(b.getName())
        w = np.maximum(w, ch.min_inertia)
        eps = 1e-6
        if w[0] + w[1] < w[2] * (1 + eps):  # the margin also for a floored moment left on the boundary
            f = (1 + eps) * w[2] / (w[0] + w[1])
            if w[1] * f <= w[2]:
                w[:2] *= f
            elif w[1] >= eps * w[2]:  # raising both would lift the middle one above the largest
                w[0] = (1 + eps) * w[2] - w[1]
            else:  # the two smaller are both negligible: half the largest each, plus the margin
                w[:2] = (1 + eps) * w[2] / 2
        inertia = (V * w) @ V.T
    return Body(b.getName(), "osim", None, Inertial(mass, com, inertia))


def _range(c) -> tuple[float, float]:
    return float(c.getRangeMin()), float(c.getRangeMax())


def _couplers(opensim, osim) -> dict:
    """dependent coordinate -> (independent coordinate, callable, linear coefficients, element path)."""
    out = {}
    for c in forces.owned(opensim, osim, "Constraint"):
        kind = c.getConcreteClassName()
        where = element(kind, c.getName())
        if kind in forces.CONSTRAINTS:
            continue  # body constraints: osim_forces.constraints
        if kind != "CoordinateCouplerConstraint":
            raise MbuildError(f"constraint type {kind} is not supported; supported: CoordinateCouplerConstraint, "
                              f"{', '.join(forces.CONSTRAINTS)}", key=where)
        if not c.get_isEnforced():
            continue
        cc = opensim.CoordinateCouplerConstraint.safeDownCast(c)
        names = cc.getIndependentCoordinateNames()
        names = [names.get(i) for i in range(names.size())]
        if len(names) != 1:
            raise MbuildError(f"a coupler of {len(names)} independent coordinates is not supported (one is)",
                              key=f"{where}/independent_coordinate_names")
        f = cc.getFunction()
        scale = float(cc.get_scale_factor()) if hasattr(cc, "get_scale_factor") else 1.0
        func = _fn(opensim, f)
        lin = _linear(opensim, f)
        if scale != 1.0:
            func = (lambda g, s: (lambda x: s * g(x)))(func, scale)
            lin = (scale * lin[0], scale * lin[1]) if lin else None
        out[cc.getDependentCoordinateName()] = (names[0], func, lin, where)
    return out


def _resolve(coord, func, linear, couplers, own, where):
    """(independent driver, callable of it, exact polynomial or None) for an axis that is `func` of
    `coord`: a dependent coordinate without a DoF of its own is replaced by its coupling."""
    seen = set()
    exact = None if linear is None else np.array([linear[1], linear[0]])
    while coord in couplers and coord not in seen:
        seen.add(coord)
        indep, g, glin, _ = couplers[coord]
        func = (lambda f1, g1: (lambda x: f1(g1(x))))(func, g)
        if exact is not None and glin is not None:
            a, b = exact[1], exact[0]
            exact = np.array([a * glin[1] + b, a * glin[0]])
        else:
            exact = None
        coord = indep
    if coord not in own:
        raise MbuildError(f"coordinate {coord} drives no transform axis as the identity function, so it has "
                          "no joint of its own to drive the others; supported: an independent coordinate "
                          "with at least one axis that is LinearFunction 1 0 (or -1 0)", key=where)
    return coord, func, exact


def _limit_forces(opensim, osim, coords) -> dict:
    """coordinate -> (lower, upper) where its CoordinateLimitForces start to push (rad or m). Of
    several on one coordinate the innermost bounds count (the first to push); one with no stiffness
    pushes nowhere, and one whose limits are not lower < upper bounds nothing. MoBL-ARMS pairs each
    coordinate's ligament force with a damping-only one whose limits are both 190 degrees: taken as
    the limit (the last one read won), it collapsed the joint's range to a point, which MuJoCo
    refuses. A side without stiffness takes the coordinate's range."""
    spans = {}
    for f in forces.owned(opensim, osim, "Force"):
        if f.getConcreteClassName() != "CoordinateLimitForce" or not f.get_appliesForce():
            continue
        clf = opensim.CoordinateLimitForce.safeDownCast(f)
        name = clf.get_coordinate()
        c = coords.get(name)
        if c is None or (clf.get_lower_stiffness() <= 0 and clf.get_upper_stiffness() <= 0):
            continue
        # OpenSim states these limits in degrees for a rotational coordinate (and only then: its
        # CoordinateLimitForce scales by the coordinate's motion type)
        k = math.pi / 180.0 if c.getMotionType() == opensim.Coordinate.Rotational else 1.0
        lo = clf.get_lower_limit() * k if clf.get_lower_stiffness() > 0 else c.getRangeMin()
        hi = clf.get_upper_limit() * k if clf.get_upper_stiffness() > 0 else c.getRangeMax()
        if not lo < hi:
            continue
        a, b = spans.get(name, (-math.inf, math.inf))
        spans[name] = (max(a, lo), min(b, hi))
    return {n: v for n, v in spans.items() if v[0] < v[1]}


BEYOND_RANGE = 0.01  # of the range's width: a limit force's bound this far past the range is not a limit in it


def _limits(c, clf: dict, ch: Choices) -> tuple[float, float, bool, bool]:
    """A coordinate's MuJoCo range and whether it is limited: its CoordinateLimitForce's bounds, else
    its range; limited if clamped or it has such a force (choices.limits: clamped), always (range)
    or never (none); and whether the force bounds it. A force's bound well past the range
    (MoBL-ARMS's wrist: a Coupled coordinate, whose limits OpenSim reads as they are, so -60 to 60
    rad) pushes nowhere in it: that side keeps the range, which the fits and sweeps of the
    coordinate also span; with both sides so, the force bounds nothing."""
    name = c.getName()
    r_lo, r_hi = _range(c)
    lo, hi = r_lo, r_hi
    bounded = False
    if name in clf:
        f_lo, f_hi = clf[name]
        slack = BEYOND_RANGE * (r_hi - r_lo)
        if f_lo >= r_lo - slack:
            lo, bounded = f_lo, True
        if f_hi <= r_hi + slack:
            hi, bounded = f_hi, True
    limited = ch.limits == "range" or (ch.limits == "clamped" and (bounded or bool(c.get_clamped())))
    return lo, hi, limited, bounded


def _joint(j, jname, axes, where, own, coords, couplers, couplings, clf, notes, ch: Choices) -> Joint:
    parent, Rp, pp = _frame(j.getParentFrame())
    child, Rc, pc = _frame(j.getChildFrame())
    offset = np.zeros(3)
    pre = np.eye(3)
    dofs: list[Dof] = []
    slides: list[Dof] = []
    moving_rotation = False
    for a in axes:
        if a.coord is None:  # constant
            value = a.linear[1]
            if a.kind == "slide":
                offset = offset + value * a.axis
                continue
            if not moving_rotation:
                from scipy.spatial.transform import Rotation

                pre = pre @ Rotation.from_rotvec(a.axis * value).as_matrix()
                continue
            name = f"{jname}_{a.label}"
            dofs.append(Dof(name, a.axis, value, value, kind="hinge", limited=False))
            couplings[name] = Coupling(name, None, np.array([value]), f"constant {a.where}")
            continue
        identity = own.get(a.coord) == (jname, id(a))
        if identity:
            c = coords[a.coord]
            lo, hi, limited, _ = _limits(c, clf, ch)
            axis = a.axis * a.linear[0]
            d = Dof(a.coord, axis, lo, hi, locked=bool(c.get_locked()), kind=a.kind, limited=limited)
        else:
            driver, h, exact = _resolve(a.coord, a.func, a.linear, couplers, own, a.where)
            lo, hi = _range(coords[driver])
            coefs, rms, mx = fit(h, lo, hi, exact, ch.coupling_degree)
            values = np.polynomial.polynomial.polyval(np.linspace(lo, hi, 201), coefs)
            name = f"{jname}_{a.label}"
            d = Dof(name, a.axis, float(values.min()), float(values.max()), kind=a.kind, limited=False)
            couplings[name] = Coupling(name, driver, coefs, f"{a.where}/function", rms, mx)
        if a.kind == "hinge":
            moving_rotation = True
            dofs.append(d)
        else:
            slides.append(d)
    # the constant rotations before the first moving one turn the joint frame; the translations,
    # stated in the unturned frame, are expressed in the turned one
    for d in slides:
        d.axis = pre.T @ d.axis
    return Joint(jname, parent, child, pp + Rp @ offset, Rp @ pre, slides + dofs,
                 child_position=pc, child_rotation=Rc)


def _oriented(built: dict[str, Joint], where: dict[str, str]) -> dict[str, Joint]:
    """The joints directed away from ground, as OpenSim's multibody graph directs them: a joint whose
    child already hangs from the tree (or is ground) and whose parent does not is reversed (the
    parent body moves on the child, by the inverse motion), e.g. a knee stated from shank to thigh
    below a hip stated from pelvis to thigh. Joints on no path from ground are left as written (the
    checks after name them)."""
    tree, flip, done = {"ground"}, set(), set()
    changed = True
    while changed:
        changed = False
        for name, J in built.items():
            if name in done:
                continue
            if J.parent in tree and J.child not in tree:
                tree.add(J.child)
            elif J.child in tree and J.parent not in tree:
                tree.add(J.parent)
                flip.add(name)
            else:
                continue
            done.add(name)
            changed = True
    return {name: _reversed(J, where[name]) if name in flip else J for name, J in built.items()}


def _reversed(J: Joint, where: str) -> Joint:
    """`J` with parent and child swapped: X_child_parent = X_CM M(q)^-1 X_PF^-1, where M(q) is the
    DoFs in order, so the DoFs run backwards about their negated axes (an axis is unmoved by its own
    DoF: each stays stated in the frame it is in). The joint frame is the child offset frame."""
    if len({d.kind for d in J.dofs}) > 1:
        raise MbuildError(f"joint {J.name} runs from {J.parent} to {J.child}, which already has a joint, "
                          "and OpenSim reverses it; a reversed joint with both translations and rotations "
                          "is not supported", key=where)
    dofs = [replace(d, axis=-np.asarray(d.axis, float)) for d in reversed(J.dofs)]
    return Joint(J.name, J.child, J.parent, J.child_position, J.child_rotation, dofs,
                 child_position=J.position, child_rotation=J.rotation)


def check_order(model: Model) -> None:
    names = set(model.dof_names())
    for c in model.couplings.values():
        if c.dof not in names or (c.driver is not None and c.driver not in names):
            raise MbuildError(f"coupling of {c.dof} to {c.driver}: a coordinate without a joint", key=c.source)


def _defaults(model: Model, coords, own) -> dict[str, float]:
    q = np.zeros(len(model.dof_names()))
    index = {n: i for i, n in enumerate(model.dof_names())}
    for name, c in coords.items():
        if name in index:
            q[index[name]] = c.getDefaultValue()
    q = model.apply_couplings(q[None])[0]
    return {n: float(q[i]) for n, i in index.items() if q[i] != 0.0}


# ---- wrap objects, markers, muscles, geometry ---------------------------------------------------

def _wraps(opensim, osim, model: Model) -> None:
    from scipy.spatial.transform import Rotation

    for fr in osim.getFrameList():
        fr = opensim.PhysicalFrame.safeDownCast(fr)
        if fr is None:
            continue
        ws = fr.getWrapObjectSet()
        base, R, p = _frame(fr)
        for i in range(ws.getSize()):
            w = ws.get(i)
            kind = w.getConcreteClassName()
            if kind not in WRAP_TYPES:
                continue
            cast = getattr(opensim, kind).safeDownCast(w)
            if kind == "WrapCylinder":
                dims = [cast.get_radius(), cast.get_length()]
            elif kind == "WrapSphere":
                dims = [cast.get_radius()]
            elif kind == "WrapEllipsoid":
                dims = list(vec3(cast.get_dimensions()))
            else:
                dims = [cast.get_inner_radius(), cast.get_outer_radius()]
            Rw = Rotation.from_euler("XYZ", vec3(w.get_xyz_body_rotation())).as_matrix()
            model.wrap_objects[w.getName()] = WrapObject(
                w.getName(), base, kind, p + R @ vec3(w.get_translation()), R @ Rw, str(w.get_quadrant()),
                np.array(dims, float))


def _markers(osim, model: Model) -> None:
    for mk in osim.getMarkerSet():
        base, R, p = _frame(mk.getParentFrame())
        model.markers[mk.getName()] = Waypoint(base, p + R @ vec3(mk.get_location()))


def mp_f_max(pp) -> float:
    """F_max of the muscle that owns path point `pp` (its owner's owner's ... until a Muscle), or
    the optimal force of the PathActuator that owns it."""
    import opensim

    c = pp
    while c.hasOwner():
        c = c.getOwner()
        m = opensim.Muscle.safeDownCast(c)
        if m is not None:
            return m.getMaxIsometricForce()
        a = opensim.PathActuator.safeDownCast(c)
        if a is not None:
            return a.getOptimalForce()
    return 1.0


def _moving_point(opensim, pp, muscle, base, R, p, model: Model, ctx, notes: Notes, where) -> Waypoint:
    """A MovingPathPoint as a site on a massless carrier body: a child of the point's body at its
    frame, moved by three slides (its x, y, z) that follow their coordinates through fitted
    polynomials (joint equalities), so the point moves with the coordinate as in OpenSim."""
    mp = opensim.MovingPathPoint.safeDownCast(pp)
    couplers, own, coords, ch = ctx
    carrier = f"{muscle}_{pp.getName()}"
    offset = np.zeros(3)
    dofs, fits = [], []
    for k, (axis_name, fn, has, get) in enumerate((
            ("x", mp.get_x_location(), mp.hasXCoordinate, mp.getXCoordinate),
            ("y", mp.get_y_location(), mp.hasYCoordinate, mp.getYCoordinate),
            ("z", mp.get_z_location(), mp.hasZCoordinate, mp.getZCoordinate))):
        func = _fn(opensim, fn)
        coord = get().getName() if has() else None
        if coord is None or fn.getConcreteClassName() == "Constant":
            offset[k] = float(func(np.array([0.0]))[0])
            continue
        driver, h, exact = _resolve(coord, func, _linear(opensim, fn), couplers, own, f"{where}/{axis_name}_location")
        lo, hi = _range(coords[driver])
        coefs, rms, mx = fit(h, lo, hi, exact, ch.coupling_degree)
        dof = f"{carrier}_{axis_name}"
        values = np.polynomial.polynomial.polyval(np.linspace(lo, hi, 201), coefs)
        dofs.append(Dof(dof, np.eye(3)[k], float(values.min()), float(values.max()), kind="slide", limited=False))
        model.couplings[dof] = Coupling(dof, driver, coefs, f"{where}/{axis_name}_location", rms, mx)
        fits.append(mx)
    arm = model.simulation.setdefault("mujoco", {}).setdefault("dof_armature", {})
    for d in dofs:
        arm[d.name] = ch.carrier_armature_per_n * float(mp_f_max(pp))
    model.bodies[carrier] = Body(carrier, "moving_point", None,
                                 Inertial(ch.min_mass, np.zeros(3), np.eye(3) * ch.min_inertia))
    model.joints[carrier] = Joint(f"{carrier}_joint", base, carrier, p + R @ offset, R, dofs)
    notes.moving_points.append({"muscle": muscle, "point": pp.getName(), "body": carrier,
                                "how": "site on a massless carrier body whose slides follow the coordinate "
                                       "(polynomial fit)", "fit_max_m": max(fits, default=0.0)})
    return Waypoint(carrier, np.zeros(3))


def coords_of(model, coord, ctx):
    return ctx[2][coord]


def _muscles(opensim, osim, state, model: Model, notes: Notes, warn, ctx) -> None:
    """The muscles (Hill-type) and the PathActuators that are no muscle (a tension of control x
    optimal force along the path), each path read by `_path`."""
    muscles = osim.getMuscles()
    osim.realizePosition(state)
    pending = []  # conditional points to fit (paths.fit_conditional)
    for i in range(muscles.getSize()):
        mu = muscles.get(i)
        name = mu.getName()
        pts, wraps, path_wraps = _path(opensim, mu, model, notes, ctx, pending)
        l_opt = float(mu.getOptimalFiberLength())
        model.muscles[name] = Muscle(
            name, float(mu.getMaxIsometricForce()), l_opt, float(mu.getTendonSlackLength()),
            float(mu.getPennationAngleAtOptimalFiberLength()), float(mu.getMaxContractionVelocity()) * l_opt,
            pts, group=mu.getConcreteClassName(), wraps=wraps, path_wraps=path_wraps,
            timeconst=_timeconst(opensim, mu, where=element(mu.getConcreteClassName(), name)))
    for pa in path_actuators(opensim, osim):
        pts, wraps, path_wraps = _path(opensim, pa, model, notes, ctx, pending)
        nan = float("nan")  # no Hill parameters: consumers of them skip path actuators (Muscle.hill)
        model.muscles[pa.getName()] = Muscle(
            pa.getName(), float(pa.getOptimalForce()), nan, nan, 0.0, nan, pts, group="PathActuator",
            wraps=wraps, path_wraps=path_wraps, actuator="path", ctrlrange=forces._ctrl(pa))
    if pending:
        notes.pending_conditional = pending
        notes.live = (opensim, osim, state, ctx[3])


def path_actuators(opensim, osim) -> list:
    """The model's PathActuators that are no muscle (osim_forces.path_forces past its muscles)."""
    muscles = osim.getMuscles()
    return list(forces.path_forces(opensim, osim).values())[muscles.getSize():]


def _path(opensim, mu, model: Model, notes: Notes, ctx, pending: list) -> tuple[list, list, dict]:
    """A muscle's or path actuator's GeometryPath: (waypoints, wrap object names, their PathWraps);
    conditional points to fit appended to `pending`."""
    name = mu.getName()
    where = element(mu.getConcreteClassName(), name)
    gp = mu.getGeometryPath()
    pts = []
    pset = gp.getPathPointSet()
    for k in range(pset.getSize()):
        pp = pset.get(k)
        kind = pp.getConcreteClassName()
        here = f"{where}/GeometryPath/PathPointSet/objects/{kind}[@name='{pp.getName()}']"
        if kind not in PATH_POINT_TYPES:
            raise MbuildError(f"path point type {kind} is not supported; supported: "
                              f"{', '.join(PATH_POINT_TYPES)}", key=here)
        base, R, p = _frame(pp.getParentFrame())
        if kind == "MovingPathPoint":
            pts.append(_moving_point(opensim, pp, name, base, R, p, model, ctx, notes, here))
            continue
        else:
            loc = vec3(opensim.PathPoint.safeDownCast(pp).get_location()) if kind == "PathPoint" else \
                vec3(opensim.ConditionalPathPoint.safeDownCast(pp).get_location())
            if kind == "ConditionalPathPoint":
                cp = opensim.ConditionalPathPoint.safeDownCast(pp)
                coord = cp.getCoordinate().getName() if cp.hasCoordinate() else None
                active = [float(cp.get_range(0)), float(cp.get_range(1))]
                lo, hi = _range(coords_of(model, coord, ctx))
                always = active[0] <= lo and hi <= active[1]
                fitted = ctx[3].conditional_path_points == "fit"
                if (fitted and coord is not None and active[1] - active[0] <= ZERO_WIDTH < hi - lo
                        and not gp.getWrapSet().getSize()):  # a wrap's point indices stay OpenSim's
                    # active at one value of its coordinate alone: OpenSim drops it at every other,
                    # so at almost every pose (all random ones); kept, it bends the path there
                    notes.conditional_points.append({
                        "muscle": name, "point": pp.getName(), "coordinate": coord, "range": active,
                        "how": "left out: its range has zero width, so OpenSim drops it at every pose but "
                               "the coordinate at exactly that value (a single-coordinate sweep with the "
                               "coordinate at its default differs there)"})
                    continue
                if fitted and not always and not gp.getWrapSet().getSize() and coord is not None:
                    driver = _resolve(coord, lambda x: x, (1.0, 0.0), ctx[0], ctx[1], here)[0]
                    pending.append({"muscle": name, "index": len(pts), "point": pp.getName(),
                                    "body": base, "location": p + R @ loc, "driver": driver,
                                    "coordinate": coord, "range": active})
                notes.conditional_points.append({
                    "muscle": name, "point": pp.getName(), "coordinate": coord, "range": active,
                    "how": "active over the coordinate's whole range: exact" if always else
                           "kept as a fixed via point over the whole range (MuJoCo cannot switch a "
                           "site off): outside its range it bends the path where OpenSim's is straight"})
        pts.append(Waypoint(base, p + R @ loc))
    wraps, path_wraps = [], {}
    for k in range(gp.getWrapSet().getSize()):
        pw = gp.getWrapSet().get(k)
        wname = pw.getWrapObjectName()
        if wname not in model.wrap_objects:
            continue
        wraps.append(wname)
        path_wraps[wname] = PathWrap(str(pw.getMethodName()) if hasattr(pw, "getMethodName") else "hybrid",
                                     (int(pw.getStartPoint()), int(pw.getEndPoint())))
    return pts, wraps, path_wraps


def _timeconst(opensim, mu, where: str) -> tuple[float, float] | None:
    """A muscle's (activation, deactivation) time constants, s: its own properties (Thelen2003,
    Millard2012Equilibrium, DeGrooteFregly2016) or its first-order activation model's
    (Millard2012AccelerationMuscle). Schutte1993Muscle_Deprecated's rate is (u - a) (activation1 u
    + activation2) / time_scale (measured through OpenSim's activation derivative), and so is
    Delp1990Muscle_Deprecated's while activating, (u - a) activation2 / time_scale while not: their time
    constant at full excitation, time_scale / (activation1 + activation2), and at none,
    time_scale / activation2. None for a muscle without them (RigidTendonMuscle, whose activation is
    its excitation)."""
    if mu.getConcreteClassName() in ("Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated"):
        ts, a1, a2 = (forces.double(opensim, mu, k) for k in ("time_scale", "activation1", "activation2"))
        tau = (ts / (a1 + a2), ts / a2) if a2 > 0 and a1 + a2 > 0 else (float("nan"),) * 2
        return _positive(tau, where)
    holders = [mu]
    if mu.hasProperty("MuscleFirstOrderActivationDynamicModel"):
        holders.append(mu.getPropertyByName("MuscleFirstOrderActivationDynamicModel").getValueAsObject(0))
    for h in holders:
        if h.hasProperty("activation_time_constant") and h.hasProperty("deactivation_time_constant"):
            return _positive(tuple(forces.double(opensim, h, k)
                                   for k in ("activation_time_constant", "deactivation_time_constant")), where)
    return None


def _positive(tau: tuple[float, float], where: str) -> tuple[float, float]:
    if not all(math.isfinite(t) and t > 0 for t in tau):
        raise MbuildError(f"activation/deactivation time constants {tau[0]:g}, {tau[1]:g} s: each must "
                          "be positive", key=where)
    return tau


CONVERTED_FORCES = (*forces.CONTACT_FORCES, *forces.ACTUATORS, *forces.PASSIVE, "CoordinateLimitForce")


def _unconverted(opensim, osim) -> list[str]:
    """Forces of no converted kind, controllers, probes and free components, by element path."""
    muscles = osim.getMuscles()
    names = {muscles.get(i).getName() for i in range(muscles.getSize())}
    names |= {pa.getName() for pa in path_actuators(opensim, osim)}  # read with the muscles
    out = []
    for f in forces.owned(opensim, osim, "Force"):
        kind = f.getConcreteClassName()
        if f.getName() not in names and kind not in CONVERTED_FORCES:
            out.append(f"{element(kind, f.getName(), group='ForceSet')}: force type {kind} is not converted (converted: muscles, "
                       f"{', '.join(CONVERTED_FORCES)})")
    for group, items in (("ControllerSet", osim.getControllerSet()), ("ProbeSet", osim.getProbeSet())):
        for i in range(items.getSize()):
            c = items.get(i)
            out.append(f"/OpenSimDocument/Model/{group}/objects/{c.getConcreteClassName()}[@name='{c.getName()}']: "
                       "not converted (MuJoCo takes controls from its user)")
    comps = osim.getPropertyByName("components")
    typed = {x.getAbsolutePathString() for base in ("Force", "Constraint", "ContactGeometry", "Body", "Joint")
             for x in forces.owned(opensim, osim, base)}  # read (or named) with their kind
    for i in range(comps.size()):
        c = comps.getValueAsObject(i)
        if opensim.Component.safeDownCast(c) is not None \
                and opensim.Component.safeDownCast(c).getAbsolutePathString() in typed:
            continue
        out.append(f"/OpenSimDocument/Model/components/{c.getConcreteClassName()}[@name='{c.getName()}']: "
                   "not converted")
    return out


def _geometry(opensim, osim, path: Path, model: Model, notes: Notes, warn) -> None:
    """Mesh files attached to every frame, gathered per base body with their frame and scale; its
    analytic shapes (Brick, Cylinder, Sphere, Ellipsoid) as the IR's visual shapes; other display
    geometry (Cone, Torus, Arrow, ...) named in `notes.skipped_geometry`."""
    search = [path.parent, path.parent / "Geometry"]
    for fr in osim.getFrameList():
        n = fr.getPropertyByName("attached_geometry").size()
        if not n:
            continue
        base, R, p = _frame(fr)
        for k in range(n):
            g = fr.get_attached_geometry(k)
            if g.getConcreteClassName() in ANALYTIC_GEOMETRY:
                _shape(opensim, g, fr, base, R, p, model, notes, warn, path)
                continue
            mesh = opensim.Mesh.safeDownCast(g)
            if mesh is None:
                _skip_geometry(g, fr, "display geometry of this type is not converted (converted: Mesh, "
                               f"{', '.join(ANALYTIC_GEOMETRY)})", notes, warn, path)
                continue
            fname = mesh.get_mesh_file()
            if fname.strip() in NO_MESH_FILE:
                continue  # OpenSim's placeholder for "no file" (3.x DisplayGeometry): OpenSim draws nothing either
            found = next((d / fname for d in search if (d / fname).is_file()), None)
            if found is not None and found.stat().st_size > check.MAX_BYTES:
                notes.missing_meshes.append(f"{base}: {fname} (larger than {check.MAX_BYTES} bytes)")
                warn(f"warning: {found}: mesh file larger than {check.MAX_BYTES} bytes (the bound `build` "
                     f"puts on its inputs); body {base} is drawn without it")
                continue
            if found is None:
                notes.missing_meshes.append(f"{base}: {fname}")
                warn(f"warning: {path}: body {base}: mesh file {fname} not found (looked in "
                     f"{', '.join(str(d) for d in search)}); the body gets no geometry")
                continue
            notes.meshes.setdefault(base, []).append(
                {"file": str(found), "R": R, "p": p, "scale": vec3(g.get_scale_factors())})


ANALYTIC_GEOMETRY = ("Brick", "Cylinder", "Sphere", "Ellipsoid")
# OpenSim's Cylinder is about its frame's y axis, MuJoCo's about z: -90 degrees about x turns z onto y
Z_ONTO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _geometry_path(g, fr) -> str:
    return f"{fr.getAbsolutePathString()}/attached_geometry/{g.getConcreteClassName()}[@name='{g.getName()}']"


def _skip_geometry(g, fr, why: str, notes: Notes, warn, path: Path) -> None:
    item = f"{_geometry_path(g, fr)}: {why}"
    notes.skipped_geometry.append(item)
    warn(f"warning: {path}: not drawn: {item}")


def _shape(opensim, g, fr, base, R, p, model: Model, notes: Notes, warn, path: Path) -> None:
    """One analytic display shape on frame `fr` (base body `base`, at R, p in it) into the IR, at its
    scale_factors (a sphere scaled unevenly is an ellipsoid; a cylinder scaled unevenly across its
    axis, or any shape not visible, is named as not drawn)."""
    kind = g.getConcreteClassName()
    app = g.get_Appearance()
    if not app.get_visible():
        return  # OpenSim does not draw it either
    sc = vec3(g.get_scale_factors())
    cast = getattr(opensim, kind).safeDownCast(g)
    rot = R
    if kind == "Brick":
        mj, size = "box", vec3(cast.get_half_lengths()) * sc
    elif kind == "Ellipsoid":
        mj, size = "ellipsoid", vec3(cast.get_radii()) * sc
    elif kind == "Sphere":
        r = cast.get_radius()
        mj, size = ("sphere", np.array([r * sc[0]])) if np.ptp(sc) == 0 else ("ellipsoid", r * sc)
    else:
        if sc[0] != sc[2]:
            _skip_geometry(g, fr, f"a Cylinder scaled unevenly across its axis ({sc[0]:g}, {sc[2]:g}) is "
                           "not a cylinder", notes, warn, path)
            return
        mj, rot = "cylinder", R @ Z_ONTO_Y
        size = np.array([cast.get_radius() * sc[0], cast.get_half_height() * sc[1]])
    if not (np.all(np.isfinite(size)) and np.all(size > 0)):
        _skip_geometry(g, fr, f"sizes {size.tolist()} are not positive", notes, warn, path)
        return
    colour = vec3(app.get_color())
    name, taken = f"{fr.getName()}_{g.getName()}", {v.name for v in model.visual_shapes}
    name = next(f"{name}_{k}" for k in range(1, len(taken) + 2) if f"{name}_{k}" not in taken) if name in taken else name
    model.visual_shapes.append(VisualShape(name, base, mj, p.copy(), rot, size,
                                           (*(float(c) for c in colour), float(app.get_opacity()))))
