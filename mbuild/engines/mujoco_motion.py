"""Inverse dynamics and muscle-tendon states along a motion, through MuJoCo: mj_inverse on the
smoothed pose, velocity and acceleration (constraints off: no contacts, no limit forces, so the
generalised force is what the muscles and the ground would have to supply), and per frame the
muscles' MTU lengths, lengthening speeds and moment arms (MuJoCo's tendon lengths and actuator
moments on the same model)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from scipy.signal import savgol_filter

from mbuild.engines.mujoco_markers import load


def smooth(m: mujoco.MjModel, Q: np.ndarray, rate: float, window: int, order: int = 3):
    """Savitzky-Golay smoothed qpos (each coordinate; the free root's quaternion component-wise after
    making consecutive quaternions agree in sign, then normalised), and from it qvel and qacc by
    central differences (mj_differentiatePos between frames f-1 and f+1 over 2 dt: exact for the
    root's rotation; one-sided at the ends)."""
    Q = np.array(Q, float)
    quats = [int(m.jnt_qposadr[j]) + (3 if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE) else 0)
             for j in range(m.njnt) if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL))]
    for a in quats:
        q = Q[:, a:a + 4]
        for f in range(1, len(q)):
            if q[f] @ q[f - 1] < 0:
                q[f] = -q[f]
    w = min(window, len(Q) - (1 - len(Q) % 2))
    if w > order + 1:
        Q = savgol_filter(Q, w if w % 2 else w - 1, order, axis=0, mode="interp")
    for a in quats:
        Q[:, a:a + 4] /= np.linalg.norm(Q[:, a:a + 4], axis=1, keepdims=True)
    dt = 1.0 / rate
    F = len(Q)
    V = np.zeros((F, m.nv))
    v = np.zeros(m.nv)
    for f in range(F):
        a, b = max(f - 1, 0), min(f + 1, F - 1)
        mujoco.mj_differentiatePos(m, v, (b - a) * dt, Q[a], Q[b])
        V[f] = v
    A = np.gradient(V, dt, axis=0)
    return Q, V, A


def along(xml: Path | str, Q: np.ndarray, V: np.ndarray, A: np.ndarray) -> dict:
    """Per frame: qfrc_inverse (nv), the actuators' (muscles') lengths, speeds and moment arms
    (nu x nv, m: d l / d q with the sign flipped, so a positive arm and tension give a positive
    generalised force), MuJoCo's warnings."""
    m = load(xml)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    F = len(Q)
    out = {"qfrc": np.zeros((F, m.nv)), "lmt": np.zeros((F, m.nu)), "vmt": np.zeros((F, m.nu)),
           "arm": np.zeros((F, m.nu, m.nv))}
    dense = np.zeros((m.nu, m.nv))
    for f in range(F):
        d.qpos[:], d.qvel[:], d.qacc[:] = Q[f], V[f], A[f]
        mujoco.mj_inverse(m, d)
        out["qfrc"][f] = d.qfrc_inverse
        out["lmt"][f] = d.actuator_length
        out["vmt"][f] = d.actuator_velocity
        mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        out["arm"][f] = -dense / m.actuator_gear[:, :1]
    out["warnings"] = {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning))
                       if d.warning[i].number}
    out["mass"] = float(m.body_mass.sum())
    out["gravity"] = float(np.linalg.norm(m.opt.gravity))
    out["muscles"] = [m.actuator(i).name for i in range(m.nu)]
    out["dofs"] = [m.joint(int(m.dof_jntid[i])).name + (f"[{i - int(m.jnt_dofadr[m.dof_jntid[i]])}]"
                   if int(m.jnt_type[m.dof_jntid[i]]) == int(mujoco.mjtJoint.mjJNT_FREE) else "") for i in range(m.nv)]
    free = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    out["root_dofs"] = list(range(int(m.jnt_dofadr[free[0]]), int(m.jnt_dofadr[free[0]]) + 6)) if free else []
    return out
