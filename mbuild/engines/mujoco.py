"""The MuJoCo adapter for the stages and checks: compile a model, look up ids, and evaluate what
muscle paths need (kinematics and tendons only: no collisions, no mass matrix)."""

from __future__ import annotations

import mujoco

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
