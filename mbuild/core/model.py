"""The IR: one in-memory model that every stage transforms and every back end reads.
SI units and radians throughout; body frames are the bone meshes' frames."""

from __future__ import annotations

from typing import NamedTuple
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Dof:
    name: str
    axis: np.ndarray  # unit vector in the joint frame after the preceding DoFs' rotations
    lower: float  # rad
    upper: float  # rad
    locked: bool = False  # a reference model's coordinate held fixed (OpenSim <locked>)
    kind: str = "hinge"  # hinge: a rotation by the angle (rad); slide: a translation along the axis (m)
    limited: bool = True  # the range is a limit (an OpenSim coordinate that is neither clamped nor
    # limited by a CoordinateLimitForce moves freely beyond its range)


@dataclass
class Joint:
    """Joint between parent and child: the child frame sits at `position` (parent frame), rotated by
    `rotation`, then by the ordered DoFs. No DoFs means a fixed joint."""

    name: str
    parent: str
    child: str
    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    dofs: list[Dof] = field(default_factory=list)
    # where the joint frame sits in the child body (OpenSim's child offset frame); identity when the
    # child frame is the joint frame, as in the mouse
    child_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    child_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    @property
    def fixed(self) -> bool:
        return not self.dofs


@dataclass
class Coupling:
    """A DoF that follows another: q_dof = sum_k coefs[k] q_driver^k (MuJoCo's joint equality, up to
    degree 4). With no driver the DoF is held at coefs[0] (a constant transform axis, a locked
    coordinate). `source` says where it came from; `fit_rms` / `fit_max` the polynomial's error
    against the reference model's own function over the driver's range (0 where exact)."""

    dof: str
    driver: str | None
    coefs: np.ndarray
    source: str = ""
    fit_rms: float = 0.0
    fit_max: float = 0.0


@dataclass
class MeshRef:
    key: str  # path under the data root, as in the sources manifest
    path: Path  # resolved absolute path
    scale: float  # metres per mesh unit

    @property
    def filename(self) -> str:
        return Path(self.key).name


@dataclass
class Inertial:
    mass: float
    com: np.ndarray  # body frame
    inertia: np.ndarray  # 3x3 about the com, body-frame axes


@dataclass
class Body:
    name: str
    group: str
    mesh: MeshRef | None = None
    inertial: Inertial | None = None

    @property
    def is_bone(self) -> bool:
        return self.mesh is not None


@dataclass
class LimitSpring:
    """Ligament-like restoring torque beyond a DoF's range (paper §II-B3)."""

    stiffness: float  # N m / rad
    damping: float  # N m s / rad
    transition: float  # rad over which the spring engages


@dataclass
class Waypoint:
    body: str
    point: np.ndarray  # body frame, m


@dataclass
class PathWrap:
    """How a muscle's path uses one wrap object (OpenSim's PathWrap): the wrapping `method` and the
    `range` of path points (1-based, inclusive; (-1, -1) is the whole path) it may act between."""

    method: str = "hybrid"
    range: tuple[int, int] = (-1, -1)


@dataclass
class Muscle:
    """A Hill-type muscle-tendon unit on a polyline path (origin, via points, insertion), or (with
    `actuator` "path") a reference model's PathActuator on such a path: a tension of control x f_max
    along it, with no activation or force-length-velocity, so its Hill fields are NaN placeholders
    that no writer reads (`hill` says which one a consumer of those fields has)."""

    name: str
    f_max: float  # N
    l_opt: float  # m
    l_slack: float  # m
    pennation: float  # rad, at optimal fibre length
    v_max: float  # m/s
    waypoints: list[Waypoint]
    provisional: dict[str, str] = field(default_factory=dict)  # parameter -> why it is provisional
    group: str = ""
    wraps: list[str] = field(default_factory=list)  # wrap objects of a reference model's path
    # the PathWrap settings of those wraps that state them (a wrap missing here: hybrid, whole path)
    path_wraps: dict[str, PathWrap] = field(default_factory=dict)
    # (activation, deactivation) time constants, s: a reference model's own (OpenSim's
    # activation_time_constant, deactivation_time_constant); None: the paper's (core.muscle.TAU_ACT)
    timeconst: tuple[float, float] | None = None
    # what pulls along the path: "muscle" (Hill-type) or "path" (OpenSim's PathActuator)
    actuator: str = "muscle"
    # a path actuator's control range (OpenSim's min/max_control; None: unlimited)
    ctrlrange: tuple[float, float] | None = None

    @property
    def hill(self) -> bool:
        return self.actuator == "muscle"


@dataclass
class WrapObject:
    name: str
    body: str
    kind: str  # WrapCylinder | WrapEllipsoid | WrapSphere | WrapTorus
    position: np.ndarray  # body frame
    rotation: np.ndarray  # body frame
    quadrant: str
    dimensions: np.ndarray  # radius (sphere), [radius, length] (cylinder), semi-axes (ellipsoid),
    # [inner_radius, outer_radius] (torus)


UNIT_SPHERE = "unit_sphere.stl"  # the mesh a back end without ellipsoids scales into a visual shape's ellipsoid


@dataclass
class VisualShape:
    """A reference model's analytic display geometry (OpenSim's Brick, Cylinder, Sphere, Ellipsoid
    attached to a body or a frame on it): drawn, never collided with, never weighed. `kind` box
    (size: half-extents), cylinder (radius, half-length, about the third column of `rotation`),
    sphere (radius) or ellipsoid (semi-axes)."""

    name: str
    body: str
    kind: str
    position: np.ndarray  # body frame, m
    rotation: np.ndarray  # body frame
    size: np.ndarray
    rgba: tuple[float, float, float, float] = (0.89, 0.85, 0.76, 1.0)


@dataclass
class StageReports:
    """What the passes measured, for validation and the report (None: the pass did not run)."""
    hindlimb: dict | None = None  # registration, transfer, via points, scaling, Fig. 6 (stages.hindlimb)
    rest_stretch: dict | None = None  # the rest-stretch bound's changes (stages.rest_stretch)
    reduce: dict | None = None  # the welded DoFs and their values (stages.reduce)
    l_slack: list[dict] | None = None  # the forelimb's Manal & Buchanan estimates
    subject_scale: dict | None = None  # a subject recipe's `scale:` factors per body (stages.subject_scale)
    stance: dict | None = None  # the standing rest pose solved from the paper's posture (stages.stance)
    trunk_springs: dict | None = None  # the derived trunk springs (stages.springs)


class ContactSphere(NamedTuple):
    """A contact sphere fixed to a body (placed by the contacts stage, written by every back end)."""
    body: str
    centre: np.ndarray  # in the body frame, m
    radius: float  # m


@dataclass
class ContactGeom:
    """A reference model's contact geometry fixed to a body (OpenSim's ContactGeometrySet), for the
    engines' collision detection: `kind` sphere (size: radius), ellipsoid (semi-axes), halfspace
    (the solid side is -z of `rotation`, its boundary through `position`; no size) or mesh (`mesh`:
    the mesh file, read by the back end's geometry writer, `size`: its scale factors)."""

    name: str
    body: str
    kind: str
    position: np.ndarray  # body frame, m
    rotation: np.ndarray  # body frame
    size: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mesh: Path | None = None
    source: str = ""  # element path in the source document


@dataclass
class ContactPair:
    """Two contact geometries that touch through a contact force, with the engine parameters derived
    from the force's law (`how` says how): MuJoCo's solref (stiffness, damping as negative values:
    direct mode), solimp and the 5 friction coefficients (slide, slide, spin, roll, roll)."""

    geom1: str
    geom2: str
    solref: tuple[float, float]
    solimp: tuple[float, float, float, float, float]
    friction: tuple[float, float, float, float, float]
    source: str = ""  # the force's element path
    how: dict = field(default_factory=dict)
    # the force as OpenSim states it, for the .osim back end: {"force": class, "name": its name,
    # "geometry": {geom: {stiffness, dissipation, static/dynamic/viscous friction}} for
    # HuntCrossley and ElasticFoundation forces, "properties": {name: value} (the force's own scalars:
    # transition_velocity, a SmoothSphereHalfSpaceForce's stiffness ...)}
    opensim: dict = field(default_factory=dict)


@dataclass
class Motor:
    """A linear actuator: `dof` (a joint DoF: force/torque = gear * control) or, with `site` set, a
    force or torque at a point of `body` (gear: 6 numbers, force then torque, in the frame of
    `ref_body`, or of `body` when None). Controls within `ctrlrange` (None: unlimited)."""

    name: str
    gear: np.ndarray
    ctrlrange: tuple[float, float] | None
    dof: str | None = None
    body: str | None = None
    point: np.ndarray | None = None  # in `body`'s frame
    ref_body: str | None = None
    source: str = ""


@dataclass
class DofSpring:
    """A linear passive generalized force on one DoF: -stiffness (q - springref) - damping qdot."""

    stiffness: float
    damping: float
    springref: float
    source: str = ""


@dataclass
class Equality:
    """A holonomic constraint between two bodies, as the engines state them: `weld` (frame2 on
    body2 held on frame1 on body1: `frame1` / `frame2` are (R, p) in their bodies), `connect`
    (point1 on body1 held on point2 on body2), `distance` (point1 and point2 held `length` apart)."""

    name: str
    kind: str
    body1: str
    body2: str
    point1: np.ndarray
    point2: np.ndarray
    rotation1: np.ndarray = field(default_factory=lambda: np.eye(3))
    rotation2: np.ndarray = field(default_factory=lambda: np.eye(3))
    length: float = 0.0
    source: str = ""


@dataclass
class Model:
    name: str
    root: str
    floating: bool
    bodies: dict[str, Body]
    joints: dict[str, Joint]  # by child body
    limits: LimitSpring
    poses: dict[str, dict[str, float]] = field(default_factory=dict)  # name -> dof -> rad
    # name -> the root's [x, y, z, qw, qx, qy, qz] over a floor at z = 0 in that pose, where a stage
    # placed it (the standing `rest`: mbuild/stages/stance.py); a pose without one stands unrotated
    placements: dict[str, np.ndarray] = field(default_factory=dict)
    # DoF -> (stiffness N m/rad, damping N m s/rad, reference angle rad): passive springs about the rest
    # pose for DoFs no muscle spans (mbuild/stages/springs.py)
    springs: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    muscles: dict[str, Muscle] = field(default_factory=dict)
    wrap_objects: dict[str, WrapObject] = field(default_factory=dict)
    markers: dict[str, Waypoint] = field(default_factory=dict)
    reports: StageReports = field(default_factory=lambda: StageReports())  # what the passes measured
    # the recipe's `simulation` section as written (schema-checked): each back end and simulator reads
    # its own part (`mujoco`, `opensim`, `pybullet`, `contacts`, `activation`)
    simulation: dict = field(default_factory=dict)
    # DoFs driven by others (reference models' coupled axes and constraints), applied by the
    # kinematics in the order given (a driver is set before the DoFs it drives)
    couplings: dict[str, Coupling] = field(default_factory=dict)
    gravity: np.ndarray | None = None  # m/s^2 in the root frame; None: -9.81 along z (the mouse's)
    # the contacts stage's spheres (empty until it runs, and for a model that does not float)
    contacts: list[ContactSphere] = field(default_factory=list)
    # a reference model's contact geometry, the pairs its contact forces declare, its non-muscle
    # actuators, linear passive forces on DoFs and body-body constraints (empty for a recipe)
    contact_geoms: dict[str, ContactGeom] = field(default_factory=dict)
    # a reference model's analytic display geometry (empty for a recipe)
    visual_shapes: list[VisualShape] = field(default_factory=list)
    contact_pairs: list[ContactPair] = field(default_factory=list)
    motors: list[Motor] = field(default_factory=list)
    dof_springs: dict[str, DofSpring] = field(default_factory=dict)
    equalities: list[Equality] = field(default_factory=list)
    # MuJoCo's muscle `fpmax`, fitted to the paper's passive curve by the pipeline's late passes
    mujoco_fpmax: float | None = None
    # order()'s last answer and the tree it was for: the kinematics ask for it thousands of times a build
    _order_memo: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def order(self) -> list[str]:
        """Bodies parents-first, siblings in declaration order."""
        tree = (self.root, tuple((j.parent, j.child) for j in self.joints.values()))
        if self._order_memo is not None and self._order_memo[0] == tree:
            return list(self._order_memo[1])
        children: dict[str, list[str]] = {}
        for parent, child in tree[1]:
            children.setdefault(parent, []).append(child)
        out, stack = [], [self.root]
        while stack:
            name = stack.pop()
            out.append(name)
            stack.extend(reversed(children.get(name, [])))
        self._order_memo = (tree, tuple(out))
        return out

    def ordered_joints(self) -> list[Joint]:
        return [self.joints[b] for b in self.order() if b in self.joints]

    def dofs(self) -> list[Dof]:
        return [d for j in self.ordered_joints() for d in j.dofs]

    def dof_names(self) -> list[str]:
        return [d.name for d in self.dofs()]

    def ancestors(self, body: str) -> list[str]:
        """Bodies from `body` up to the root, `body` first."""
        out = [body]
        while out[-1] in self.joints:
            out.append(self.joints[out[-1]].parent)
        return out

    def spanned_dofs(self, bodies: list[str]) -> list[str]:
        """DoFs that move some of `bodies` relative to others (those a muscle on them spans); a DoF
        driven by another counts as its independent driver (a held one not at all)."""
        chains = [set(self.ancestors(b)) for b in bodies]
        common = set.intersection(*chains)
        moving = set.union(*chains) - common
        names = [d.name for j in self.ordered_joints() if j.child in moving for d in j.dofs]
        if not self.couplings:
            return names
        out = []
        for n in names:
            n = self.independent(n)
            if n is not None and n not in out:
                out.append(n)
        return out

    def independent(self, dof: str) -> str | None:
        """The independent DoF that `dof` follows through couplings (itself if free; None if held)."""
        seen = set()
        while dof in self.couplings and dof not in seen:
            seen.add(dof)
            dof = self.couplings[dof].driver
            if dof is None:
                return None
        return dof

    def apply_couplings(self, q: np.ndarray, only: list[str] | None = None) -> np.ndarray:
        """Poses (P, D) with every driven DoF set from its driver (a copy; q itself if no couplings);
        with `only` (driven DoFs, in the couplings' order: `couplings_for`), those alone."""
        if not self.couplings:
            return q
        q = np.array(q, float, copy=True)
        index = {n: i for i, n in enumerate(self.dof_names())}
        for c in (self.couplings.values() if only is None else (self.couplings[n] for n in only)):
            x = q[..., index[c.driver]] if c.driver is not None else np.zeros(q.shape[:-1])
            q[..., index[c.dof]] = horner(x, c.coefs)
        return q

    def couplings_for(self, dofs) -> list[str]:
        """The driven DoFs among `dofs` and the driven drivers they follow, in the couplings' order
        (what `apply_couplings(q, only=...)` needs to set `dofs` exactly as a full pass does)."""
        need = {d for d in dofs if d in self.couplings}
        todo = list(need)
        while todo:
            c = self.couplings[todo.pop()]
            if c.driver in self.couplings and c.driver not in need:
                need.add(c.driver)
                todo.append(c.driver)
        return [n for n in self.couplings if n in need]

    def bones(self) -> list[Body]:
        return [self.bodies[b] for b in self.order() if self.bodies[b].is_bone]

    def pose_vector(self, pose: dict[str, float]) -> np.ndarray:
        names = self.dof_names()
        index = {n: i for i, n in enumerate(names)}
        q = np.zeros(len(names))
        for k, v in pose.items():
            q[index[k]] = v
        return q

    def random_poses(self, n: int, seed: int = 0) -> np.ndarray:
        """n poses drawn uniformly inside every DoF's range."""
        dofs = self.dofs()
        lo = np.array([d.lower for d in dofs])
        hi = np.array([d.upper for d in dofs])
        return lo + (hi - lo) * np.random.default_rng(seed).random((n, len(dofs)))


def horner(x, coefs):
    """numpy's polyval (the same operations, so the same bits) without its per-call overhead, which
    dominates for the thousands of short polynomials a coupled model evaluates."""
    y = coefs[-1] + np.zeros_like(x, dtype=float)
    for a in coefs[-2::-1]:
        y = a + y * x
    return y


def is_world(model: Model) -> bool:
    """A reference model's massless fixed `ground` is the engines' world (its geometry drawn there)."""
    body = model.bodies[model.root]
    return not model.floating and model.root == "ground" and body.inertial is None
