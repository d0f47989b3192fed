"""Ligament-like joint limits for pybullet (paper §II-B3): the URDF says each DoF's range as a hard
<limit>; this runtime replaces the hard limit by OpenSim's CoordinateLimitForce law, a spring K and
damper B that engage beyond the range over a smooth transition, so that the three engines share
one limit model. Parameters come from the URDF's sidecar (`limits:`; `simulation:` for which DoFs are
too light for an explicit spring at the time step)."""

from __future__ import annotations

import numpy as np
import yaml


def smoothstep(x: np.ndarray) -> np.ndarray:
    """Simbody's Function::Step (quintic), which CoordinateLimitForce fades its spring in with."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)


def limit_torque(q, qd, lower, upper, stiffness, damping, transition):
    """Restoring torque beyond [lower, upper]: zero inside, K (distance) + B (speed) outside, both
    faded in over `transition` radians like OpenSim's CoordinateLimitForce."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    over = q - upper
    under = lower - q
    s_up, s_lo = smoothstep(over / transition), smoothstep(under / transition)
    return -s_up * (stiffness * over + damping * qd) + s_lo * (stiffness * under - damping * qd)


def effective_inertias(pb, uid: int, joints: list[int], client: int = 0) -> np.ndarray:
    """An estimate of the inertia each revolute joint's spring acts on, at the current state: the
    subtree below the joint (I_sub) and the rest of the body (I_rest), both about the joint's axis,
    in series, I_sub I_rest / (I_sub + I_rest), as two free bodies joined by the hinge."""
    n = pb.getNumJoints(uid, physicsClientId=client)
    parent = {i: pb.getJointInfo(uid, i, physicsClientId=client)[16] for i in range(n)}
    states = pb.getLinkStates(uid, list(range(n)), computeForwardKinematics=1, physicsClientId=client)
    mass, com, inertia = {}, {}, {}
    for i in range(-1, n):
        dyn = pb.getDynamicsInfo(uid, i, physicsClientId=client)
        if i == -1:
            pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
        else:
            pos, orn = states[i][0], states[i][1]
        R = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        mass[i], com[i], inertia[i] = dyn[0], np.array(pos), R @ np.diag(dyn[2]) @ R.T
    below: dict[int, set[int]] = {i: {i} for i in range(n)}
    for i in range(n - 1, -1, -1):  # children come after their parents in pybullet's order
        if parent[i] >= 0:
            below[parent[i]] |= below[i]
    out = []
    for j in joints:
        info = pb.getJointInfo(uid, j, physicsClientId=client)
        Rl = np.array(pb.getMatrixFromQuaternion(states[j][5])).reshape(3, 3)
        a = Rl @ np.array(info[13])
        a = a / np.linalg.norm(a)
        x = np.array(states[j][4])

        def about(links):
            return sum(a @ inertia[k] @ a + mass[k] * float(np.sum(np.cross(a, com[k] - x) ** 2)) for k in links)

        sub = about(below[j])
        rest = about(set(range(-1, n)) - below[j])
        out.append(sub * rest / (sub + rest))
    return np.array(out)


class LimitSprings:
    def __init__(self, pb, uid: int, sidecar_yaml, client: int = 0, names: list[str] | None = None,
                 max_omega_dt: float | None = None, timestep: float | None = None):
        """Springs on the revolute joints (or only those in `names`; the others keep their hard
        limits). One K for every joint is stiff for the lightest bones: sqrt(K / I) of a phalanx is
        ~7e5 rad/s, so an explicit torque needs time steps well below 1e-6 s there.

        With `max_omega_dt` (or the sidecar's `simulation.spring_max_omega_dt`), a joint gets the spring
        only if sqrt(K / I_eff) * timestep <= max_omega_dt, I_eff from `effective_inertias` at the
        current state (so construct after posing the model); the others keep pybullet's hard URDF
        <limit>, which its constraint solver enforces implicitly. `self.hard` lists them."""
        self.pb, self.uid, self.client = pb, uid, client
        doc = yaml.safe_load(open(sidecar_yaml))
        cfg = doc["limits"]
        sim = doc.get("simulation", {})
        if max_omega_dt is None:
            max_omega_dt = sim.get("spring_max_omega_dt")
        if timestep is None:
            timestep = sim.get("timestep", 0.001)
        self.K, self.B, self.transition = cfg["stiffness"], cfg["damping"], cfg["transition_rad"]
        candidates, lo, hi = [], [], []
        for i in range(pb.getNumJoints(uid, physicsClientId=client)):
            info = pb.getJointInfo(uid, i, physicsClientId=client)
            if info[2] == pb.JOINT_REVOLUTE and (names is None or info[1].decode() in names):
                candidates.append(i)
                lo.append(info[8])
                hi.append(info[9])
        keep = np.ones(len(candidates), bool)
        self.omega_dt = np.zeros(len(candidates))
        if max_omega_dt is not None and candidates:
            I_eff = effective_inertias(pb, uid, candidates, client)
            # explicit spring: stable for omega dt < 2; explicit damper: for B dt / I < 2; both kept
            # within max_omega_dt of their bound's scale
            self.omega_dt = np.maximum(np.sqrt(self.K / np.maximum(I_eff, 1e-300)) * timestep,
                                       self.B * timestep / np.maximum(I_eff, 1e-300))
            keep = self.omega_dt <= max_omega_dt
        self.joints = [j for j, k in zip(candidates, keep) if k]
        self.hard = [pb.getJointInfo(uid, j, physicsClientId=client)[1].decode()
                     for j, k in zip(candidates, keep) if not k]
        self.lower, self.upper = np.array(lo)[keep], np.array(hi)[keep]
        for i in self.joints:
            # the spring replaces the hard stop
            pb.changeDynamics(uid, i, jointLowerLimit=-1e3, jointUpperLimit=1e3, physicsClientId=client)
        pb.setJointMotorControlArray(uid, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.joints),
                                     physicsClientId=client)

    def step(self) -> np.ndarray:
        """Apply the limit torques for the coming pybullet step; return them."""
        if not self.joints:
            return np.zeros(0)
        states = self.pb.getJointStates(self.uid, self.joints, physicsClientId=self.client)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        tau = limit_torque(q, qd, self.lower, self.upper, self.K, self.B, self.transition)
        self.pb.setJointMotorControlArray(self.uid, self.joints, self.pb.TORQUE_CONTROL, forces=tau.tolist(),
                                          physicsClientId=self.client)
        return tau
