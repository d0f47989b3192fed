"""MJCF back end (MuJoCo): nested bodies, one hinge per DoF (MuJoCo composes a body's joints in order,
each about its axis in the frame the previous ones rotated), explicit inertias, mesh geoms.

Limits are MuJoCo's soft constraints: beyond the range the constraint behaves as a spring-damper whose
time constant and damping ratio come from `solreflimit`. The recipe's stiffness K and damping B are
torques; MuJoCo's solref works on accelerations, so the time constant is taken from K over the
joint's own inertia (see `limit_solref`)."""

from __future__ import annotations

from pathlib import Path

import dataclasses
import math

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core.figures import MUSCLE_RGBA, OTHER_MUSCLE_RGBA
from mbuild.core.kinematics import Kinematics, axis_angle_matrices, axis_inertias
from mbuild.core.model import ContactGeom, Model
from mbuild.backends.xmlfmt import num, sub, vec, write
from mbuild.core import muscle as hill
from mbuild.core.errors import MbuildError
from mbuild.core.placement import root_height
from mbuild.core.kinematics import length_ranges
from mbuild.core.model import is_world  # noqa: F401 (also the name the writers and checks used here)
from mbuild.core.wrapplan import Geom, Plan


# the released ankle has two DoFs about one axis; their mass-matrix block is singular unless each
# carries some armature: 1 % of the foot's inertia about that axis
COLLINEAR_ARMATURE = 0.01


def collinear_armature(model: Model, inertias: dict[str, float]) -> dict[str, float]:
    """Armature of each DoF of a collinear pair, from the DoFs' axis inertias (`axis_inertias`)."""
    out = {}
    for j in model.ordered_joints():
        for a, b in zip(j.dofs, j.dofs[1:]):
            if abs(abs(float(a.axis @ b.axis)) - 1.0) < 1e-9:
                out[a.name] = out[b.name] = COLLINEAR_ARMATURE * inertias[a.name]
    return out


def armatures(model: Model, cfg: dict) -> dict[str, float]:
    """Per-DoF armature: the recipe's floor for every DoF, raised where a DoF's own inertia (at the
    rest pose) is below `min_inertia`, and the collinear pairs' share."""
    inertias = axis_inertias(model, model.pose_vector(model.poses.get("rest", {})))
    floor = float(cfg.get("armature", 0.0))
    low = float(cfg.get("min_inertia", 0.0))
    out = {n: max(floor, low - I) for n, I in inertias.items()}
    for n, a in collinear_armature(model, inertias).items():
        out[n] += a
    for n, a in cfg.get("dof_armature", {}).items():  # per-DoF floors a reference model's reader set
        out[n] = max(out[n], float(a))
    return out


def limit_solref(model: Model) -> tuple[float, float]:
    """(timeconst, dampratio) of a spring K on the median bone's inertia, from the recipe's K and B."""
    inertias = [np.trace(b.inertial.inertia) / 3 + b.inertial.mass * float(b.inertial.com @ b.inertial.com)
                for b in model.bones() if b.inertial is not None]
    I = float(np.median(inertias)) if inertias else 1e-9
    K, B = model.limits.stiffness, model.limits.damping
    if not K > 0:
        # no stiffness to take a time constant from (a reference model without limit springs):
        # MuJoCo's own default solref
        return MUJOCO_SOLREF
    omega = np.sqrt(K / I)
    timeconst = 1.0 / omega
    dampratio = B / (2.0 * np.sqrt(K * I)) if K > 0 else 1.0
    return float(timeconst), float(min(max(dampratio, 0.1), 10.0))


MUJOCO_SOLREF = (0.02, 1.0)  # MuJoCo's default (timeconst s, dampratio)

# MuJoCo replaces any solref time constant below two timesteps by two timesteps (mjENBL_REFSAFE)
MIN_TIMECONST_STEPS = 2.0


def settings(model: Model) -> dict:
    """The recipe's `simulation.mujoco` choices with the defaults of a recipe that states none."""
    cfg = dict(model.simulation.get("mujoco", {}))
    cfg.setdefault("timestep", 0.001)
    cfg.setdefault("integrator", "implicitfast")
    cfg.setdefault("armature", 0.0)
    cfg.setdefault("damping", 0.0)
    if "limit_solref" not in cfg:
        tc, dr = limit_solref(model)
        cfg["limit_solref"] = [max(tc, MIN_TIMECONST_STEPS * cfg["timestep"]), dr]
    cfg.setdefault("limit_solimp", [0.9, 0.95, 0.001])
    # joint equalities (couplings) as hard as MuJoCo's solver allows: impedance at its maximum 0.9999
    # (MuJoCo's default 0.9-0.95 leaves 5-10 % of the constraint soft) and the error corrected at
    # dampratio 0.5 within the two-timestep time constant. Measured stepping 1 s from the default
    # state: Rajagopal's patella coupling drifts 9.9e-4 rad instead of 0.23 (Leg6Dof9Musc 8e-6
    # instead of 1.8e-3), no warning, the fastest joint 60 rad/s instead of 57
    cfg.setdefault("equality_solimp", [0.9999, 0.9999, 0.001])
    cfg.setdefault("equality_dampratio", 0.5)
    cfg.setdefault("bone_contacts", "none")
    cfg.setdefault("collision", "meshes")
    cfg.setdefault("floor", {})
    cfg["floor"] = {"size": 0.5, "friction": [1.0, 0.005, 0.0001], **cfg["floor"]}
    cfg.setdefault("rest_clearance", 0.001)
    cfg.setdefault("fpmax_fit_range", [1.0, 1.6])  # MuJoCo's whole band [1, lmax]
    cfg.setdefault("activation_dynamics", "muscle")
    if cfg["activation_dynamics"] not in ACTIVATION_DYNAMICS:
        raise MbuildError(f"activation_dynamics {cfg['activation_dynamics']!r}: expected one of "
                          f"{', '.join(ACTIVATION_DYNAMICS)}", key="simulation.mujoco.activation_dynamics")
    cfg.setdefault("solver", {})
    if not isinstance(cfg["solver"], dict) or set(cfg["solver"]) - set(SOLVER_OPTIONS):
        raise MbuildError(f"solver: expected a mapping of {', '.join(SOLVER_OPTIONS)}",
                          key="simulation.mujoco.solver")
    return cfg


# How the MJCF's muscles integrate eq. 4 (da/dt = (u - a) / tau): `muscle`, MuJoCo's <muscle> (its own
# activation-dependent time constants, advanced by explicit Euler: stable only for steps below ~tau);
# `filterexact`, a <general> actuator with MuJoCo's muscle gain and bias and the first-order filter
# advanced exactly (stable at any step), the same force-length-velocity curves
ACTIVATION_DYNAMICS = ("muscle", "filterexact")
# MuJoCo's <muscle> defaults that a <general> muscle actuator states explicitly (scale, lmin, fvmax)
MUJOCO_MUSCLE_SCALE, MUJOCO_MUSCLE_LMIN, MUJOCO_MUSCLE_FVMAX = 200.0, 0.5, 1.2
# <option> attributes a recipe may set (simulation.mujoco.solver)
SOLVER_OPTIONS = ("solver", "iterations", "tolerance", "ls_iterations", "ls_tolerance", "cone", "jacobian",
                  "noslip_iterations", "impratio")


def keyframes(model: Model, clearance: float) -> dict[str, np.ndarray]:
    """qpos of the `rest` and `zero` keyframes: the free root (if any) where a stage placed it
    (`model.placements`: the standing rest, paws on the floor), else unrotated with the lowest bone
    point `clearance` above the floor; then every hinge in body order."""
    out = {}
    keep = np.isin(model.dof_names(), written_dofs(model))
    for name, pose in (("rest", model.poses.get("rest", {})), ("zero", {})):
        q = model.apply_couplings(model.pose_vector(pose))[keep]
        if model.floating:
            placed = model.placements.get(name)  # a stage's standing placement (paws on the floor)
            root = np.asarray(placed, float) if placed is not None else \
                np.r_[0.0, 0.0, root_height(model, q, clearance), 1.0, 0.0, 0.0, 0.0]
            q = np.r_[root, q]
        out[name] = q
    return out


def export(model: Model, path: Path, mesh_dir: str = "meshes", wrap_plan=None) -> None:
    """`wrap_plan`: how wrapped muscles' tendons use wrapping geoms (`wrapping.Plan`); by default
    planned here when some muscle has wraps (none: polylines through the waypoint sites)."""
    cfg = settings(model)
    if 0 < cfg["limit_solref"][0] < MIN_TIMECONST_STEPS * cfg["timestep"] * (1 - 1e-12):
        raise MbuildError(f"limit time constant {cfg['limit_solref'][0]} s is below two timesteps "
                          f"({MIN_TIMECONST_STEPS * cfg['timestep']} s): MuJoCo would silently replace it",
                          key="simulation.mujoco.limit_solref")
    if wrap_plan is None:  # polyline tendons (a model without wraps, or a path-only trial)
        wrap_plan = Plan()
    root = etree.Element("mujoco", model=model.name)
    sub(root, "compiler", angle="radian", meshdir=mesh_dir, autolimits="true", inertiafromgeom="false")
    gravity = "0 0 -9.81" if model.gravity is None else vec(model.gravity)
    opt = {k: num(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)
           for k, v in cfg["solver"].items()}
    sub(root, "option", timestep=num(cfg["timestep"]), gravity=gravity, integrator=cfg["integrator"], **opt)
    default = sub(root, "default")
    sub(default, "joint", limited="true", solreflimit=vec(cfg["limit_solref"]),
        solimplimit=vec(cfg["limit_solimp"]), armature=num(cfg["armature"]), damping=num(cfg["damping"]))
    # bones collide with the floor (conaffinity 1) and, only if the recipe says so, with each other
    sub(default, "geom", contype="1", conaffinity="1" if cfg["bone_contacts"] == "all" else "0", density="0",
        rgba="0.89 0.85 0.76 1")
    visual = sub(root, "visual")
    sub(visual, "quality", shadowsize="4096")
    sub(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.5 0.5 0.5")
    asset = sub(root, "asset")
    sub(asset, "texture", name="floor", type="2d", builtin="checker", rgb1="0.32 0.36 0.42", rgb2="0.22 0.25 0.3",
        width="256", height="256")
    sub(asset, "material", name="floor", texture="floor", texrepeat="40 40")
    for b in model.bones():
        sub(asset, "mesh", name=b.name, file=b.mesh.filename, scale=vec([b.mesh.scale] * 3))
    _forces_assets(asset, model)
    world = sub(root, "worldbody")
    if model.floating:
        fl = cfg["floor"]
        sub(world, "geom", name="floor", type="plane", size=f"{num(fl['size'])} {num(fl['size'])} 0.01",
            contype="0", conaffinity="1", friction=vec(fl["friction"]), material="floor")
        sub(world, "light", name="sun", pos="0.1 -0.1 0.5", dir="-0.2 0.2 -1", directional="true", castshadow="true")
    elements = {}
    armature = armatures(model, cfg)
    qpos0 = default_state(model)
    static = set()  # bodies MuJoCo welds to the world (where a half-space may be a plane)
    for name in model.order():
        body = model.bodies[name]
        if name == model.root and is_world(model):
            # a reference model's ground is MuJoCo's world: its children hang from the worldbody
            el = world
        elif name == model.root:
            el = sub(world, "body", name=name, pos="0.0 0.0 0.0")
            if model.floating:
                sub(el, "freejoint", name=f"{name}_free")
        else:
            j = model.joints[name]
            # MuJoCo has no frame after a body's joints: the body sits at the joint frame times the
            # inverse child offset, and each joint turns about (slides along) the joint frame's axis
            # through its origin, both stated in the body frame; exact at every pose
            Rb, pb, axes, refs = rest_frame(j, qpos0)
            if qpos0 is not None and held_fixed(model, j):
                # every DoF held (a locked platform): the body is fixed where they hold it, which an
                # equality-held joint on a light body is not under contact forces
                j = dataclasses.replace(j, dofs=[])
            attrs = {"name": name, "pos": vec(pb)}
            if not np.allclose(Rb, np.eye(3)):
                x, y, z, w = Rotation.from_matrix(Rb).as_quat()
                attrs["quat"] = vec([w, x, y, z])
            el = sub(elements[j.parent], "body", **attrs)
            for d, axis, ref in zip(j.dofs, axes, refs):
                extra = {"armature": num(armature[d.name])} if armature[d.name] != cfg["armature"] else {}
                if not d.limited:
                    extra["limited"] = "false"
                if d.name in model.springs:  # a passive spring about the rest angle (stages/springs.py)
                    K, B, rest = model.springs[d.name]
                    extra.update(stiffness=num(K), springref=num(rest), damping=num(max(B, cfg["damping"])))
                if ref != 0.0:
                    extra["ref"] = num(ref)
                extra.update(_forces_joint_attrs(model, d.name))
                sub(el, "joint", name=d.name, type=d.kind, pos=vec(j.child_position),
                    axis=vec(axis), range=f"{num(d.lower)} {num(d.upper)}", **extra)
        elements[name] = el
        if body.inertial is not None:
            I = body.inertial.inertia
            sub(el, "inertial", pos=vec(body.inertial.com), mass=num(body.inertial.mass),
                fullinertia=vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))
        if body.mesh is not None:
            if cfg["collision"] == "primitives":
                # the mesh is drawn (group 1) and collides with nothing; the fitted spheres collide
                sub(el, "geom", name=f"{name}_geom", type="mesh", mesh=name, contype="0", conaffinity="0", group="1")
            else:
                sub(el, "geom", name=f"{name}_geom", type="mesh", mesh=name)
        for v in model.visual_shapes:
            if v.body == name:
                # a reference model's display shape: drawn with the bones (group 1), never collided with
                # (inertiafromgeom is false: never weighed)
                sub(el, "geom", name=f"{v.name}_visual", type=v.kind, size=vec(v.size), pos=vec(v.position),
                    quat=_quat(v.rotation), contype="0", conaffinity="0", group="1", rgba=vec(v.rgba))
        if cfg["collision"] == "primitives":
            for k, (b, centre, radius) in enumerate(c for c in model.contacts if c.body == name):
                # spheres touch the floor only (conaffinity 0: not each other), drawn in group 3
                sub(el, "geom", name=f"{name}_contact{k}", type="sphere", size=num(radius), pos=vec(centre),
                    contype="1", conaffinity="0", group="3", rgba="0.9 0.4 0.3 0.5")
        for m in model.muscles.values():
            for i, w in enumerate(m.waypoints):
                if w.body == name:
                    sub(el, "site", name=site_name(m.name, i), pos=vec(w.point), size="0.0002",
                        group=SITE_GROUP.get(m.group, SITE_GROUP[""]))
        plan_body(el, wrap_plan, name)
        if el is world or (name in model.joints and model.joints[name].parent in static
                           and (qpos0 is not None and held_fixed(model, model.joints[name]))):
            static.add(name)
        _forces_body_items(el, model, name, world=name in static)
    if model.floating and not is_world(model):
        _cameras(elements[model.root], model)
    if model.couplings:
        _equalities(root, model, qpos0)
    # as hard as the couplings (equality_solimp): at MuJoCo's default impedance a point-on-line gap
    # of bouncing_block_30000 opened to 0.34 m once its heel met the floor; at this one, 8.8 mm
    _forces_equalities(root, model, vec([MIN_TIMECONST_STEPS * cfg["timestep"], 1.0]), qpos0,
                       vec(cfg["equality_solimp"]))
    _forces_contact(root, model)
    if model.muscles:
        _muscles(root, model, wrap_plan, cfg["activation_dynamics"])
    _forces_tendons(root, model)
    if model.motors:
        _forces_motors(root.find("actuator") if root.find("actuator") is not None else sub(root, "actuator"),
                           model)
    keys = sub(root, "keyframe")
    activation = float(model.simulation.get("activation", 0.0))
    for name, q in keyframes(model, cfg["rest_clearance"]).items():
        extra = {}
        # one act per actuator with activation dynamics (MuJoCo's na): the Hill muscles, not the
        # path actuators' motors
        n_hill = sum(m.hill for m in model.muscles.values())
        if n_hill:
            extra = {"act": vec([activation] * n_hill)}
        motors = written_motors(model)
        if model.muscles or motors:
            extra["ctrl"] = vec(_rest_controls(model, activation) + [0.0] * len(motors))
        sub(keys, "key", name=name, qpos=vec(q), **extra)
    write(root, path, comment=f"generated by mbuild from recipe '{model.name}'; do not edit")


def default_state(model: Model) -> dict[str, float] | None:
    """MuJoCo's qpos0 of a reference model: its default state (the `rest` keyframe, every coupling
    satisfied), so that a model loaded without a keyframe starts where OpenSim does instead of
    snapping its coupled and locked joints there from zero; None for a recipe's model (qpos0 = 0,
    the zero pose)."""
    if not is_world(model):
        return None
    q = model.apply_couplings(model.pose_vector(model.poses.get("rest", {}))[None])[0]
    return {n: float(v) for n, v in zip(model.dof_names(), q)}


def rest_frame(j, qpos0: dict[str, float] | None):
    """(R, p) of the child body in the parent with every DoF at its qpos0, the DoFs' axes in the body
    frame and their `ref` (= qpos0) values.

    MuJoCo turns a body by its joints in order, each by (qpos - ref) about its axis in the frame the
    previous ones left, from the body frame as written. With the body written at the rest rotations
    R_1 ... R_n (the joint frame times them, times the inverse child offset), the motion from there
    is R_1 D_1 R_2 D_2 ... R_n D_n (D_k the rotation by qpos_k - ref_k) exactly when joint k's axis
    is stated as (R_{k+1} ... R_n)^T a_k, and a slide's (before every rotation) as (R_1 ... R_n)^T a:
    exact at every pose, and qpos0 = the default state."""
    refs = [0.0 if qpos0 is None else qpos0[d.name] for d in j.dofs]
    hinge_seen = False
    ordered = True  # slides first, as OpenSim's SpatialTransform (a slide after a rotation: no refs)
    for d in j.dofs:
        hinge_seen |= d.kind == "hinge"
        ordered &= not (hinge_seen and d.kind == "slide")
    if not any(refs) or not ordered:
        Rb, pb = body_frame(j)
        return Rb, pb, [j.child_rotation @ d.axis for d in j.dofs], [0.0] * len(j.dofs)
    t = np.zeros(3)
    Rs = []
    for d, r in zip(j.dofs, refs):
        if d.kind == "slide":
            t = t + np.asarray(d.axis, float) * r
        else:
            Rs.append(axis_angle_matrices(np.asarray(d.axis, float), np.array([r]))[0])
    after = [np.eye(3)] * (len(Rs) + 1)  # after[k] = R_{k+1} ... R_n
    for k in range(len(Rs) - 1, -1, -1):
        after[k] = Rs[k] @ after[k + 1]
    R_rest = after[0]
    axes, k = [], 0
    for d in j.dofs:
        if d.kind == "slide":
            axes.append(j.child_rotation @ (R_rest.T @ d.axis))
        else:
            axes.append(j.child_rotation @ (after[k + 1].T @ d.axis))
            k += 1
    R = j.rotation @ R_rest @ j.child_rotation.T
    p = j.position + j.rotation @ t - R @ j.child_position
    return R, p, axes, refs


def held_fixed(model: Model, j) -> bool:
    """Every DoF of `j` held at a constant (locked coordinates, constant axes)."""
    return bool(j.dofs) and all(d.name in model.couplings and model.couplings[d.name].driver is None
                                for d in j.dofs)


def written_dofs(model: Model) -> list[str]:
    """The DoFs the MJCF has a joint for, in qpos order (those of a held-fixed joint have none)."""
    world = is_world(model)
    return [d.name for j in model.ordered_joints() if not (world and held_fixed(model, j)) for d in j.dofs]


def written_motors(model: Model) -> list:
    """The motors the MJCF has: those on a DoF without a joint (held fixed) act on nothing."""
    written = set(written_dofs(model))
    return [m for m in model.motors if m.dof is None or m.dof in written]


def shifted(coefs: np.ndarray, x0: float, y0: float) -> np.ndarray:
    """Coefficients of P(u) = p(x0 + u) - y0: MuJoCo's joint equality is about qpos0,
    q1 - q1_0 = P(q2 - q2_0)."""
    c = np.zeros(5)
    c[: len(coefs)] = coefs
    if x0 == 0.0 and y0 == 0.0:
        return c
    out = np.polynomial.polynomial.Polynomial(c)(np.polynomial.polynomial.Polynomial([x0, 1.0])).coef
    out = np.r_[out, np.zeros(5)][:5]
    out[0] -= y0
    return out


def body_frame(j) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the child body in the parent at the zero pose: joint frame times inverse child offset."""
    if not np.any(j.child_position) and np.array_equal(j.child_rotation, np.eye(3)):
        return j.rotation, j.position
    R = j.rotation @ j.child_rotation.T
    return R, j.position - R @ j.child_position


def _equalities(root, model: Model, qpos0: dict[str, float] | None = None) -> None:
    """Each coupled DoF as MuJoCo's joint equality: q1 = sum_k c_k q2^k, stated about qpos0
    (`shifted`); a held DoF (no driver) as joint1 alone, which MuJoCo holds at qpos0 + polycoef[0]."""
    # as stiff as MuJoCo allows (a time constant of two timesteps): a driven DoF follows its driver
    # also under muscle forces on light bodies (a patella)
    cfg = settings(model)
    solref = vec([MIN_TIMECONST_STEPS * cfg["timestep"], cfg["equality_dampratio"]])
    solimp = vec(cfg["equality_solimp"])
    eq = sub(root, "equality")
    written = set(written_dofs(model))
    for c in model.couplings.values():
        if c.dof not in written:
            continue
        driver = c.driver if c.driver in written else None
        if driver is None and c.driver is not None:
            # its driver is held fixed (no joint): it is held at its value there, qpos0's
            coefs = np.zeros(5)
        else:
            x0 = qpos0[c.driver] if qpos0 is not None and c.driver is not None else 0.0
            coefs = shifted(c.coefs, x0, qpos0[c.dof] if qpos0 is not None else 0.0)
        attrs = {"joint2": driver} if driver is not None else {}
        sub(eq, "joint", name=f"{c.dof}_coupling", joint1=c.dof, polycoef=vec(coefs), solref=solref, solimp=solimp,
            **attrs)


MUJOCO_LMAX = 1.6  # MuJoCo's default upper end of the active force-length band (l_opt)


# a muscle's path sites, hidden by default (MuJoCo shows groups 0-2) and toggled per limb in the
# viewer; its tendon is what shows, coloured by group and wide enough to see in a whole-body view
SITE_GROUP = {"forelimb": "4", "hindlimb": "5", "": "4"}
TENDON_WIDTH = "0.0003"
LIMB_VIEWS = ("forelimb", "hindlimb")
SIDES = {"R": ("right", 1.0), "L": ("left", -1.0)}


def _cameras(el, model: Model) -> None:
    """Cameras in the root body's frame (the model's +y rostral, +x right, z up at rest), sized to the
    skeleton's body origins at the rest pose: `side` (from the right) and `top` follow the centre of
    mass; one per limb (`right_forelimb` ...) looks at the limb's top bone from its side."""
    kin = Kinematics(model)
    _, p = kin.forward(model.pose_vector(model.poses.get("rest", {})))
    p = p[0]
    lo, hi = p.min(0), p.max(0)
    c, size = (lo + hi) / 2, float(np.max(hi - lo))
    sub(el, "camera", name="side", mode="trackcom", pos=vec(c + [1.4 * size, 0.0, 0.1 * size]),
        xyaxes="0 1 0 -0.05 0 1")
    sub(el, "camera", name="top", mode="trackcom", pos=vec(c + [0.0, 0.0, 1.4 * size]), xyaxes="1 0 0 0 1 0")
    for group in LIMB_VIEWS:
        for prefix, (side, sign) in SIDES.items():
            bones = [b for b in kin.bodies if model.bodies[b].group == group and b.startswith(prefix)]
            if not bones:
                continue
            q = p[[kin.index[b] for b in bones]]
            lc, lsize = (q.min(0) + q.max(0)) / 2, max(float(np.max(q.max(0) - q.min(0))), 0.1 * size)
            sub(el, "camera", name=f"{side}_{group}", mode="targetbody", target=bones[0],
                pos=vec(lc + [sign * 2.5 * lsize, 0.0, 0.3 * lsize]))


def site_name(muscle: str, i: int) -> str:
    return f"{muscle}_p{i}"


def _muscles(root, model: Model, wrap_plan, dynamics: str = "muscle") -> None:
    """Spatial tendons through the waypoint sites and MuJoCo muscle actuators on them.

    MuJoCo's muscle has no l_opt or l_slack of its own: it derives them from the tendon's
    `lengthrange` [l0, l1] and the normalised operating `range` [r0, r1] as
    L0 = (l1 - l0) / (r1 - r0) and LT = l0 - r0 L0. Choosing r = (l - l_slack) / l_opt makes
    L0 = l_opt and LT = l_slack exactly. lengthrange is the muscle's l_mt range over the DoFs it
    spans, computed by mbuild's kinematics (a wrapped muscle's: by MuJoCo on the wrapped tendon, see
    `wrapping`). MuJoCo's fibre lies along the tendon (no pennation) and
    its force-length-velocity curves are its own; F_max is `force`."""
    tendons = sub(root, "tendon")
    actuators = sub(root, "actuator")
    ranges = length_ranges(model)
    fpmax = model.mujoco_fpmax
    if fpmax is None and any(m.hill for m in model.muscles.values()):
        raise MbuildError("the muscles' MuJoCo fpmax is not set: run the pipeline's late passes "
                          "(stages.pipeline.finish, or prepare_writers) before writing the MJCF")
    for m in model.muscles.values():
        t = sub(tendons, "spatial", name=m.name, width=TENDON_WIDTH,
                rgba=vec(MUSCLE_RGBA.get(m.group, OTHER_MUSCLE_RGBA)))
        if m.name in wrap_plan.tendons:
            # wrapped: its l_mt range is the wrapped path's, as MuJoCo measures it
            plan_tendon(t, wrap_plan, m.name)
            l0, l1 = wrap_plan.tendons[m.name].lengthrange
        else:
            for i in range(len(m.waypoints)):
                sub(t, "site", site=site_name(m.name, i))
            l0, l1 = ranges.get(m.name, (0.0, 0.0))
        if not m.hill:
            _path_motor(actuators, m)
            continue
        # MuJoCo needs 0 < r0 < r1; a muscle that goes slack inside its range gets its lower end
        # moved up, which leaves L0 = l_opt and LT = l_slack exactly as they were
        l0 = max(l0, m.l_slack + 0.05 * m.l_opt)
        l1 = max(l1, l0 + 0.05 * m.l_opt)
        r0, r1 = (l0 - m.l_slack) / m.l_opt, (l1 - m.l_slack) / m.l_opt
        tau_act, tau_deact = m.timeconst or (hill.TAU_ACT, hill.TAU_ACT)
        if dynamics == "filterexact":
            # eq. 4 exactly (one time constant, no activation dependence: the activation one), MuJoCo's
            # muscle curves
            prm = vec([r0, r1, m.f_max, MUJOCO_MUSCLE_SCALE, MUJOCO_MUSCLE_LMIN, MUJOCO_LMAX, m.v_max / m.l_opt,
                       fpmax, MUJOCO_MUSCLE_FVMAX])
            sub(actuators, "general", name=m.name, tendon=m.name, lengthrange=f"{num(l0)} {num(l1)}",
                dyntype="filterexact", dynprm=num(tau_act), gaintype="muscle", gainprm=prm,
                biastype="muscle", biasprm=prm, ctrllimited="true", ctrlrange="0 1")
            continue
        sub(actuators, "muscle", name=m.name, tendon=m.name, force=num(m.f_max),
            lengthrange=f"{num(l0)} {num(l1)}", range=f"{num(r0)} {num(r1)}",
            vmax=num(m.v_max / m.l_opt), fpmax=num(fpmax), lmax=num(MUJOCO_LMAX),
            timeconst=f"{num(tau_act)} {num(tau_deact)}", ctrllimited="true", ctrlrange="0 1")


def _path_motor(actuators, m) -> None:
    """A PathActuator's motor on its tendon: OpenSim's tension is control x optimal force, pulling
    (shortening) for a positive control; a MuJoCo motor's force control x gear acts along the tendon's
    lengthening, so gear is minus the optimal force (the generalized force is then OpenSim's)."""
    attrs = {"ctrllimited": "false"} if m.ctrlrange is None else \
        {"ctrllimited": "true", "ctrlrange": vec(m.ctrlrange)}
    sub(actuators, "motor", name=m.name, tendon=m.name, gear=num(-m.f_max), **attrs)


def _rest_controls(model: Model, activation: float) -> list[float]:
    """The keyframes' ctrl of the muscle actuators, in their order: a Hill muscle's at the model's
    activation, a path actuator's at no force (0, or its control range's end nearest 0)."""
    out = []
    for m in model.muscles.values():
        lo, hi = m.ctrlrange or (-math.inf, math.inf)
        out.append(activation if m.hill else min(max(0.0, lo), hi))
    return out


# ---------------------------------------------------------------------------------- the wrap plan
GEOM_GROUP = "3"  # MuJoCo hides groups 3-5 by default: wrapping geoms are not bones
GEOM_RGBA = "0.4 0.6 0.9 0.3"


def plan_body(el, plan: Plan, body: str) -> None:
    """The wrapping geoms and extra sites fixed to `body` (MJCF body element `el`)."""
    for g in plan.geoms.values():
        if g.body == body:
            geom_xml(el, g)
    for s in plan.sites.values():
        if s.body == body:
            sub(el, "site", name=s.name, pos=vec(s.pos), size="0.0002", group=GEOM_GROUP)


def plan_tendon(t, plan: Plan, muscle: str) -> None:
    for item in plan.tendons[muscle].path:
        if item[0] == "site":
            sub(t, "site", site=item[1])
        else:
            sub(t, "geom", geom=item[1], **({"sidesite": item[2]} if item[2] else {}))


def geom_xml(el, g: Geom) -> None:
    x, y, z, w = Rotation.from_matrix(g.rot).as_quat()
    size = num(g.radius) if g.kind == "sphere" else f"{num(g.radius)} {num(g.half_length)}"
    sub(el, "geom", name=g.name, type=g.kind, size=size, pos=vec(g.pos), quat=vec([w, x, y, z]),
        contype="0", conaffinity="0", group=GEOM_GROUP, rgba=GEOM_RGBA)


# ---------------------------------------------- contact, actuators, springs, body constraints
# The MJCF elements of a reference model's contact, actuators, passive springs and body
# constraints (the IR's contact_geoms, contact_pairs, motors, dof_springs, equalities), written by
# `backends.mjcf`.
# 
# Contact geometry collides only through the pairs its forces declare (contype = conaffinity = 0,
# `<contact><pair>` with the pair's solref, solimp, friction). A half-space on the world is a plane; on
# a moving body (MuJoCo allows planes only on static bodies) a box HALFSPACE_BOX deep and wide whose top
# face is the boundary. Constraints use site-based equalities (MuJoCo holds the two sites' frames, or
# points, together, whatever qpos0 is); a constant distance is a spatial tendon through two sites held
# at the distance by a tendon equality (MuJoCo's is relative to the tendon's length at qpos0, which is
# computed here by the IR's kinematics at MuJoCo's qpos0).
HALFSPACE_BOX = 10.0  # m, half-size of the box standing in for a half-space on a moving body
CONTACT_RGBA = "0.1 0.8 0.8 0.5"
SITE_SIZE = "0.002"


def _quat(R) -> str:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return vec([w, x, y, z])


def contact_mesh_name(g: ContactGeom) -> str:
    return f"contact_{g.name}"


def _forces_assets(asset, model: Model) -> None:
    for g in model.contact_geoms.values():
        if g.kind == "mesh":
            sub(asset, "mesh", name=contact_mesh_name(g), file=f"{contact_mesh_name(g)}.stl")


def _forces_body_items(el, model: Model, body: str, world: bool) -> None:
    """The contact geoms, actuator sites and constraint sites fixed to `body` (MJCF element `el`)."""
    for g in model.contact_geoms.values():
        if g.body != body:
            continue
        common = {"name": g.name, "contype": "0", "conaffinity": "0", "rgba": CONTACT_RGBA, "group": "1"}
        if g.kind == "halfspace":
            if world:
                sub(el, "geom", type="plane", size="0 0 1", pos=vec(g.position), quat=_quat(g.rotation), **common)
            else:
                centre = g.position - HALFSPACE_BOX * g.rotation[:, 2]
                sub(el, "geom", type="box", size=vec([HALFSPACE_BOX] * 3), pos=vec(centre),
                    quat=_quat(g.rotation), **common)
        elif g.kind == "mesh":
            sub(el, "geom", type="mesh", mesh=contact_mesh_name(g), pos=vec(g.position), quat=_quat(g.rotation),
                **common)
        else:
            sub(el, "geom", type=g.kind, size=vec(g.size), pos=vec(g.position), quat=_quat(g.rotation), **common)
    for m in model.motors:
        if m.body == body:
            sub(el, "site", name=f"{m.name}_site", pos=vec(m.point), size=SITE_SIZE, group="4")
        if m.body is not None and (m.ref_body or None) == body:
            sub(el, "site", name=f"{m.name}_ref", pos="0 0 0", size=SITE_SIZE, group="4")
    for e in model.equalities:
        for k, (b, p, R) in enumerate(((e.body1, e.point1, e.rotation1), (e.body2, e.point2, e.rotation2)), 1):
            if b == body:
                attrs = {} if np.allclose(R, np.eye(3)) else {"quat": _quat(R)}
                sub(el, "site", name=f"{e.name}_site{k}", pos=vec(p), size=SITE_SIZE, group="4", **attrs)


def _forces_joint_attrs(model: Model, dof: str) -> dict:
    s = model.dof_springs.get(dof)
    if s is None:
        return {}
    return {"stiffness": num(s.stiffness), "damping": num(s.damping), "springref": num(s.springref)}


def _forces_contact(root, model: Model) -> None:
    if not model.contact_pairs:
        return
    el = sub(root, "contact")
    for p in model.contact_pairs:
        sub(el, "pair", geom1=p.geom1, geom2=p.geom2, condim="3", friction=vec(p.friction),
            solref=vec(p.solref), solimp=vec(p.solimp))


def _forces_motors(actuators, model: Model) -> None:
    for m in written_motors(model):
        attrs = {"ctrllimited": "false"} if m.ctrlrange is None else \
            {"ctrllimited": "true", "ctrlrange": vec(m.ctrlrange)}
        if m.dof is not None:
            sub(actuators, "motor", name=m.name, joint=m.dof, gear=vec(m.gear), **attrs)
        else:
            extra = {"refsite": f"{m.name}_ref"} if m.ref_body is not None else {}
            sub(actuators, "motor", name=m.name, site=f"{m.name}_site", gear=vec(m.gear), **extra, **attrs)


def _forces_tendons(root, model: Model):
    """The constant-distance constraints' tendons (a `<tendon>` element, made when needed)."""
    held = [e for e in model.equalities if e.kind == "distance"]
    if not held:
        return
    el = root.find("tendon")
    if el is None:
        el = sub(root, "tendon")
    for e in held:
        t = sub(el, "spatial", name=f"{e.name}_tendon", width="0.0005")
        sub(t, "site", site=f"{e.name}_site1")
        sub(t, "site", site=f"{e.name}_site2")


def _forces_equalities(root, model: Model, solref: str, qpos0: dict[str, float] | None, solimp: str) -> None:
    if not model.equalities:
        return
    eq = root.find("equality")
    if eq is None:
        eq = sub(root, "equality")
    lengths = _forces_lengths_at_qpos0(model, qpos0)
    for e in model.equalities:
        s1, s2 = f"{e.name}_site1", f"{e.name}_site2"
        if e.kind == "weld":
            sub(eq, "weld", name=e.name, site1=s1, site2=s2, solref=solref, solimp=solimp)
        elif e.kind == "connect":
            sub(eq, "connect", name=e.name, site1=s1, site2=s2, solref=solref, solimp=solimp)
        else:
            sub(eq, "tendon", name=e.name, tendon1=f"{e.name}_tendon",
                polycoef=vec([e.length - lengths[e.name], 0, 0, 0, 0]), solref=solref, solimp=solimp)


def _forces_lengths_at_qpos0(model: Model, qpos0: dict[str, float] | None) -> dict[str, float]:
    """Each constant-distance pair's distance in MuJoCo's qpos0 (the joints at qpos0, the couplings
    not applied: MuJoCo's tendon equality is relative to it)."""
    held = [e for e in model.equalities if e.kind == "distance"]
    if not held:
        return {}
    raw = dataclasses.replace(model, couplings={})
    kin = Kinematics(raw)
    q = np.array([0.0 if qpos0 is None else qpos0[n] for n in kin.dof_names])
    R, p = kin.forward(q)
    out = {}
    for e in held:
        a = R[0, kin.index[e.body1]] @ e.point1 + p[0, kin.index[e.body1]]
        b = R[0, kin.index[e.body2]] @ e.point2 + p[0, kin.index[e.body2]]
        out[e.name] = float(np.linalg.norm(a - b))
    return out
