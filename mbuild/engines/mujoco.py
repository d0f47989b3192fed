"""The MuJoCo adapter for the stages and checks: compile a model, look up ids, and evaluate what
muscle paths need (kinematics and tendons only: no collisions, no mass matrix)."""

from __future__ import annotations

import mujoco
import numpy as np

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


def fitted_fpmax() -> float:
    """MuJoCo's `fpmax` (its passive force at lmax, default 1.3 F_max) fitted by least squares to the
    paper's De Groote passive curve over [1, lmax]: MuJoCo's default gives 1.52 F_max at 1.5 l_opt
    where the paper's curve gives 0.50. MuJoCo's curve is linear in fpmax, so the fit is closed form."""
    L = np.linspace(1.0, MUJOCO_LMAX, 121)
    shape = _mujoco_passive(L, 1.0)
    return float(shape @ hill.passive_force_length(L) / (shape @ shape))
