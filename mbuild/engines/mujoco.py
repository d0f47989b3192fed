"""The MuJoCo adapter for the stages and checks: compile a model, look up ids, and evaluate what
muscle paths need (kinematics and tendons only: no collisions, no mass matrix)."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from mbuild.core import muscle as hill

MUJOCO_LMAX = 1.6  # MuJoCo's default upper end of the active force-length band (l_opt)

OBJECTS = {"tendon": mujoco.mjtObj.mjOBJ_TENDON, "geom": mujoco.mjtObj.mjOBJ_GEOM,
           "site": mujoco.mjtObj.mjOBJ_SITE, "joint": mujoco.mjtObj.mjOBJ_JOINT,
           "body": mujoco.mjtObj.mjOBJ_BODY, "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR}


def from_xml_string(xml: str):
    """(MjModel, MjData) of an MJCF document given as text."""
    m = mujoco.MjModel.from_xml_string(xml)
    return m, mujoco.MjData(m)


def object_id(m, kind: str, name: str) -> int:
    return mujoco.mj_name2id(m, OBJECTS[kind], name)


def tendon_kinematics(m, d) -> None:
    """Body frames, then tendon lengths and Jacobians at d.qpos."""
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_tendon(m, d)


def _mujoco_passive(L: np.ndarray, fpmax: float, lmax: float = MUJOCO_LMAX) -> np.ndarray:
    """MuJoCo's own passive force-length curve (mju_muscleBias, F_max = 1) at normalised lengths L."""
    prm = np.array([0.5, 1.5, 1.0, 200.0, 0.5, lmax, 1.5, fpmax, 1.2])
    lr = np.array([0.5, 1.5])  # with this lengthrange and range, MuJoCo's normalised length is l itself
    return np.array([-mujoco.mju_muscleBias(float(x), lr, 1.0, prm) for x in np.ravel(L)]).reshape(np.shape(L))


def fitted_fpmax(fit_range: tuple[float, float] | None = None) -> float:
    """MuJoCo's `fpmax` (its passive force at lmax, default 1.3 F_max) fitted by least squares to the
    paper's passive curve over `fit_range` (normalised fibre lengths; by default [1, lmax]): MuJoCo's
    default gives 1.52 F_max at 1.5 l_opt where the paper's curve gives 0.50. MuJoCo's curve is
    quadratic up to (1 + lmax) / 2 and linear beyond, the paper's exponential, so the fit depends on
    the range it is made over (the recipe's simulation.mujoco.fpmax_fit_range). MuJoCo's curve is
    linear in fpmax, so the fit is closed form."""
    lo, hi = (1.0, MUJOCO_LMAX) if fit_range is None else fit_range
    L = np.linspace(float(lo), float(hi), 121)
    shape = _mujoco_passive(L, 1.0)
    return float(shape @ hill.passive_force_length(L) / (shape @ shape))


# ------------------------------------------------------------------------ trial models on MjSpec
# The wrap fit compiles many trial models that differ only in their candidate tendons: one base spec
# (the writer's MJCF, stripped to what muscle paths need) copied and extended per trial, in MjSpec.

GEOM_TYPES = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
_UNSET_FULLINERTIA = [float("nan")] * 6


def path_spec(mjcf_text: str):
    """The model's MJCF as an MjSpec holding only what tendon paths need: bodies, joints, sites (no
    assets, bone or floor geoms, tendons, actuators, keyframes or contact pairs); every inertia the
    same valid unit inertia (paths need kinematics only), and ten_J kept dense (a MuJoCo before 3.3)."""
    spec = mujoco.MjSpec.from_string(mjcf_text)
    for kind in ("actuators", "tendons", "keys", "pairs", "excludes"):
        for el in list(getattr(spec, kind)):
            spec.delete(el)
    for g in list(spec.geoms):
        if g.type in (mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_PLANE):
            spec.delete(g)
    for kind in ("meshes", "materials", "textures"):
        for el in list(getattr(spec, kind)):
            spec.delete(el)
    for b in spec.bodies:
        if b.explicitinertial:
            b.mass, b.ipos, b.iquat = 1.0, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
            b.inertia, b.fullinertia = [1.0, 1.0, 1.0], _UNSET_FULLINERTIA
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    return spec


def _clean(v) -> list[float]:
    """Plain floats with -0.0 made 0.0, as the MJCF writer's numbers are (`backends.xmlfmt.num`)."""
    return [float(x) + 0.0 for x in np.ravel(v)]


def trial_model(base, root: str, geoms, sites, tendons, group: int):
    """(MjModel, MjData) of `base` (a `path_spec`, left unchanged) plus wrapping geoms and sites on
    their bodies (`root`'s on the world when it has no body of its own) and spatial tendons, each
    a path of ("site", name) / ("geom", name, side site or None)."""
    spec = base.copy()
    body = {b.name: b for b in spec.bodies}
    body.setdefault(root, spec.worldbody)
    for g in geoms:
        x, y, z, w = Rotation.from_matrix(g.rot).as_quat()
        size = [g.radius, 0.0, 0.0] if g.kind == "sphere" else [g.radius, g.half_length, 0.0]
        body[g.body].add_geom(name=g.name, type=GEOM_TYPES[g.kind], size=_clean(size), pos=_clean(g.pos),
                              quat=_clean([w, x, y, z]), contype=0, conaffinity=0, group=group)
    for s in sites:
        body[s.body].add_site(name=s.name, pos=_clean(s.pos), size=[0.0002, 0.005, 0.005])
    for name, path in tendons.items():
        t = spec.add_tendon(name=name)
        for item in path:
            if item[0] == "site":
                t.wrap_site(item[1])
            else:
                t.wrap_geom(item[1], item[2] or "")
    m = spec.compile()
    return m, mujoco.MjData(m)
