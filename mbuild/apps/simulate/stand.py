"""The `stand` controller for MuJoCo: muscle excitations that hold the mouse on its four paws at its
rest posture, acting through the muscles' `ctrl` alone (no external force, no added actuator).

Two parts, both computed from the model at its rest keyframe:

- Static optimisation (feed-forward a0): the activations of least sum of squares whose muscle
  moments, with the passive forces and paw contact forces, balance gravity at the posture:

      min  sum a^2 + eps sum f^2   s.t.   G a + J_c^T f = bias - passive   (rows: the free root and
      the muscle-spanned DoFs), 0 <= a <= 1, f_z >= 0 and |f_x|, |f_y| <= mu f_z (as box bounds)

  G = M^T diag(gain) (nv x nu) is MuJoCo's actuator_moment times each muscle's active force per unit
  activation at the posture; J_c the translational Jacobians of the paws' contact-sphere bottoms;
  `bias` MuJoCo's gravity and Coriolis forces at rest (qvel 0). Solved as a bounded linear least
  squares (scipy's lsq_linear), the equality rows weighted heavily.
- Feedback on the joint angles, mapped to excitations through the moment arms (a reflex-like law):
  the PD torque tau = -Kp (q - q_rest) - Kd qdot on the limbs' hinge DoFs is mapped to activations
  by G's transpose (each DoF's row normalised by its squared norm), u = clip(a0 + G^T W tau, 0, 1):
  a muscle is excited by the errors it would correct. (A damped pseudo-inverse of G instead asked
  antagonists for negative activations, which the clip at 0 lost: the mouse sank to 30 % of its
  height in 2 s.)

The controller reads only the state (qpos, qvel) before each step, so a run is reproduced exactly
by replaying its ctrl rows from its initial state (`replay`)."""

from __future__ import annotations

import re

import numpy as np
from scipy.optimize import lsq_linear

# The feedback (chosen on 2-5 s standing runs of the mouse, recipes/mouse.yaml): each DoF's stiffness
# is ALPHA times its muscles' strength (the norm of its row of G: N m per unit activation), so that the
# Jacobian-transpose map below asks a change of ALPHA * error (rad) activation of the muscles that
# help; at least its static torque held within HOLD rad. ALPHA 1: the pelvis sank to 57 % of its
# height in 2 s, 10: 69 %, 30: 75 %, 100: 78 % over 5 s with the trunk 17 deg from its rest pitch.
ALPHA = 100.0
HOLD = 0.02  # rad
ZETA = 1.0  # damping ratio of each DoF's PD on its own inertia at rest
# the DoFs with feedback: the limbs' (not the digits'), each with a tenth of the median strength at least
FEEDBACK = r"^[LR](Hip|Knee|Ankle|Shoulder|Elbow|Wrist|Scapula)_"
WEAK = 0.1
EQ_WEIGHT = 1e3  # weight of the balance rows against the sum of squared activations
FRICTION = 0.8  # friction coefficient for the static contact forces' box bounds


def _dense_moment(m, d) -> np.ndarray:
    """MuJoCo's actuator_moment as a dense (nu, nv) array."""
    import mujoco

    out = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(out, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return out


class Stand:
    def __init__(self, m, d_rest, paw_bodies: dict[str, list[int]]):
        """`d_rest`: MjData at the rest keyframe (forward-computed); `paw_bodies`: paw -> body ids."""
        import mujoco

        self.m = m
        d = mujoco.MjData(m)
        d.qpos[:] = d_rest.qpos
        d.qvel[:] = 0.0
        d.act[:] = 0.0
        mujoco.mj_forward(m, d)
        mom = _dense_moment(m, d)
        passive_force = d.actuator_force.copy()  # act 0: the passive forces
        d.act[:] = 1.0
        mujoco.mj_forward(m, d)
        gain = d.actuator_force - passive_force  # active force per unit activation (negative: pulling)
        G = mom.T * gain[None, :]  # (nv, nu) generalized force per unit activation
        passive = mom.T @ passive_force + d.qfrc_passive  # muscles' passive forces, springs, damping (qvel 0)
        bias = d.qfrc_bias.copy()
        # contact points: the bottom of each paw's contact spheres
        pts = []
        for paw, bodies in paw_bodies.items():
            for g in range(m.ngeom):
                if m.geom_bodyid[g] in bodies and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE and m.geom_contype[g]:
                    p = d.geom_xpos[g].copy()
                    p[2] -= m.geom_size[g, 0]
                    pts.append((int(m.geom_bodyid[g]), p))
        Jc = []
        for b, p in pts:
            jacp = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jacp, None, p, b)
            Jc.append(jacp)
        Jc = np.vstack(Jc) if Jc else np.zeros((0, m.nv))  # (3k, nv)
        # the rows that must balance: the free root and every DoF a muscle spans
        spanned = np.abs(G).sum(axis=1) > 0
        rows = spanned.copy()
        rows[:6] = True
        A = np.hstack([G[rows], Jc[:, rows].T])
        b = (bias - passive)[rows]
        nu, nf = m.nu, Jc.shape[0]
        weight = 9.81 * float(np.sum(m.body_mass))
        # min ||W (A x - b)||^2 + ||a||^2 + eps ||f / W||^2 with bounds: stacked least squares
        scale = np.r_[np.ones(nu), np.full(nf, weight)]  # contact forces in units of body weight
        As = A * scale[None]
        lhs = np.vstack([EQ_WEIGHT * As, np.eye(nu + nf) * np.r_[np.ones(nu), np.full(nf, 1e-3)]])
        rhs = np.r_[EQ_WEIGHT * b, np.zeros(nu + nf)]
        lo = np.r_[np.zeros(nu), np.tile([-FRICTION, -FRICTION, 0.0], nf // 3)]
        hi = np.r_[np.ones(nu), np.tile([FRICTION, FRICTION, 1.0], nf // 3)]
        sol = lsq_linear(lhs, rhs, bounds=(lo, hi), lsmr_tol="auto", max_iter=2000)
        self.a0 = sol.x[:nu]
        self.contact_forces = sol.x[nu:] * weight
        self.residual = float(np.linalg.norm(As @ sol.x - b))
        self.balance_norm = float(np.linalg.norm(b))
        # feedback: PD on the limbs' hinge DoFs, mapped to the muscles through G's transpose
        hinge_dofs = np.array([m.jnt_dofadr[j] for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE])
        fb = np.array([i for i in hinge_dofs if spanned[i]])
        Gf = G[fb]  # (nf, nu)
        keep = re.compile(FEEDBACK)
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i])) for i in fb]
        strength = np.sqrt((Gf ** 2).sum(axis=1))
        sel = np.array([bool(keep.search(n)) for n in names])
        sel &= strength >= WEAK * np.median(strength[sel])
        fb, Gf, strength = fb[sel], Gf[sel], strength[sel]
        self.fb_dofs = fb
        self.fb_names = [n for n, k in zip(names, sel) if k]
        self.fb_qpos = np.array([m.jnt_qposadr[m.dof_jntid[i]] for i in fb])
        self.q_ref = d_rest.qpos[self.fb_qpos].copy()
        load = np.abs(Gf @ self.a0)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        self.kp = np.maximum(load / HOLD, ALPHA * strength)
        self.kd = 2.0 * ZETA * np.sqrt(self.kp * np.diag(M)[fb])
        # a muscle's excitation rises with the torques it would help make, each DoF's normalised by
        # its strength squared (so that a DoF's error moves its muscles' activations, not its torque)
        self.JT = (Gf / (strength ** 2)[:, None]).T  # (nu, nf)

    def ctrl(self, d) -> np.ndarray:
        """Excitations for the state in d (qpos, qvel only)."""
        err = d.qpos[self.fb_qpos] - self.q_ref
        tau = -self.kp * err - self.kd * d.qvel[self.fb_dofs]
        return np.clip(self.a0 + self.JT @ tau, 0.0, 1.0)


def replay(m, qpos0, qvel0, act0, ctrl, observe=None):
    """Step `m` from the initial state through the ctrl rows, the way the controller's run did:
    a fresh MjData, the state set, then per row ctrl and mj_step. `observe(d)` after every step."""
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    if m.na:
        d.act[:] = act0
    for row in ctrl:
        d.ctrl[:] = row
        mujoco.mj_step(m, d)
        if observe is not None:
            observe(d)
    return d
