"""MJCF back end (MuJoCo): nested bodies, one hinge per DoF (MuJoCo composes a body's joints in order,
each about its axis in the frame the previous ones rotated), explicit inertias, mesh geoms.

Limits are MuJoCo's soft constraints: beyond the range the constraint behaves as a spring-damper whose
time constant and damping ratio come from `solreflimit`. The recipe's stiffness K and damping B are
torques; MuJoCo's solref works on accelerations, so the time constant is taken from K over the
joint's own inertia (see `limit_solref`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree
from scipy.spatial.transform import Rotation

from mbuild.core.figures import MUSCLE_RGBA, OTHER_MUSCLE_RGBA
from mbuild.core.kinematics import Kinematics, axis_inertias
from mbuild.core.model import Model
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
    cfg.setdefault("bone_contacts", "none")
    cfg.setdefault("floor", {})
    cfg["floor"] = {"size": 0.5, "friction": [1.0, 0.005, 0.0001], **cfg["floor"]}
    cfg.setdefault("rest_clearance", 0.001)
    return cfg


def keyframes(model: Model, clearance: float) -> dict[str, np.ndarray]:
    """qpos of the `rest` and `zero` keyframes: the free root (if any) placed so that the lowest bone
    point is `clearance` above the floor, unrotated; then every hinge in body order."""
    out = {}
    for name, pose in (("rest", model.poses.get("rest", {})), ("zero", {})):
        q = model.apply_couplings(model.pose_vector(pose))
        if model.floating:
            q = np.r_[0.0, 0.0, root_height(model, q, clearance), 1.0, 0.0, 0.0, 0.0, q]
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
    sub(root, "option", timestep=num(cfg["timestep"]), gravity=gravity, integrator=cfg["integrator"])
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
    world = sub(root, "worldbody")
    if model.floating:
        fl = cfg["floor"]
        sub(world, "geom", name="floor", type="plane", size=f"{num(fl['size'])} {num(fl['size'])} 0.01",
            contype="0", conaffinity="1", friction=vec(fl["friction"]), material="floor")
        sub(world, "light", name="sun", pos="0.1 -0.1 0.5", dir="-0.2 0.2 -1", directional="true", castshadow="true")
    elements = {}
    armature = armatures(model, cfg)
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
            Rb, pb = body_frame(j)
            attrs = {"name": name, "pos": vec(pb)}
            if not np.allclose(Rb, np.eye(3)):
                x, y, z, w = Rotation.from_matrix(Rb).as_quat()
                attrs["quat"] = vec([w, x, y, z])
            el = sub(elements[j.parent], "body", **attrs)
            for d in j.dofs:
                extra = {"armature": num(armature[d.name])} if armature[d.name] != cfg["armature"] else {}
                if not d.limited:
                    extra["limited"] = "false"
                sub(el, "joint", name=d.name, type=d.kind, pos=vec(j.child_position),
                    axis=vec(j.child_rotation @ d.axis), range=f"{num(d.lower)} {num(d.upper)}", **extra)
        elements[name] = el
        if body.inertial is not None:
            I = body.inertial.inertia
            sub(el, "inertial", pos=vec(body.inertial.com), mass=num(body.inertial.mass),
                fullinertia=vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))
        if body.mesh is not None:
            sub(el, "geom", name=f"{name}_geom", type="mesh", mesh=name)
        for m in model.muscles.values():
            for i, w in enumerate(m.waypoints):
                if w.body == name:
                    sub(el, "site", name=site_name(m.name, i), pos=vec(w.point), size="0.0002",
                        group=SITE_GROUP.get(m.group, SITE_GROUP[""]))
        plan_body(el, wrap_plan, name)
    if model.floating and not is_world(model):
        _cameras(elements[model.root], model)
    if model.couplings:
        _equalities(root, model)
    if model.muscles:
        _muscles(root, model, wrap_plan)
    keys = sub(root, "keyframe")
    activation = float(model.simulation.get("activation", 0.0))
    for name, q in keyframes(model, cfg["rest_clearance"]).items():
        extra = {}
        if model.muscles:
            extra = {"act": vec([activation] * len(model.muscles)), "ctrl": vec([activation] * len(model.muscles))}
        sub(keys, "key", name=name, qpos=vec(q), **extra)
    write(root, path, comment=f"generated by mbuild from recipe '{model.name}'; do not edit")


def body_frame(j) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the child body in the parent at the zero pose: joint frame times inverse child offset."""
    if not np.any(j.child_position) and np.array_equal(j.child_rotation, np.eye(3)):
        return j.rotation, j.position
    R = j.rotation @ j.child_rotation.T
    return R, j.position - R @ j.child_position


def _equalities(root, model: Model) -> None:
    """Each coupled DoF as MuJoCo's joint equality: q1 = sum_k c_k q2^k (both about qpos0 = 0); a held
    DoF (no driver) as joint1 alone, which MuJoCo holds at polycoef[0]."""
    # as stiff as MuJoCo allows (a time constant of two timesteps): a driven DoF follows its driver
    # also under muscle forces on light bodies (a patella)
    solref = vec([MIN_TIMECONST_STEPS * settings(model)["timestep"], 1.0])
    eq = sub(root, "equality")
    for c in model.couplings.values():
        coefs = np.zeros(5)
        coefs[: len(c.coefs)] = c.coefs
        attrs = {"joint2": c.driver} if c.driver is not None else {}
        sub(eq, "joint", name=f"{c.dof}_coupling", joint1=c.dof, polycoef=vec(coefs), solref=solref, **attrs)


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


def _muscles(root, model: Model, wrap_plan) -> None:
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
    if fpmax is None:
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
            l0, l1 = ranges[m.name]
        # MuJoCo needs 0 < r0 < r1; a muscle that goes slack inside its range gets its lower end
        # moved up, which leaves L0 = l_opt and LT = l_slack exactly as they were
        l0 = max(l0, m.l_slack + 0.05 * m.l_opt)
        l1 = max(l1, l0 + 0.05 * m.l_opt)
        r0, r1 = (l0 - m.l_slack) / m.l_opt, (l1 - m.l_slack) / m.l_opt
        sub(actuators, "muscle", name=m.name, tendon=m.name, force=num(m.f_max),
            lengthrange=f"{num(l0)} {num(l1)}", range=f"{num(r0)} {num(r1)}",
            vmax=num(m.v_max / m.l_opt), fpmax=num(fpmax), lmax=num(MUJOCO_LMAX),
            timeconst=f"{num(hill.TAU_ACT)} {num(hill.TAU_ACT)}", ctrllimited="true", ctrlrange="0 1")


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
