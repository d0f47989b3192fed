"""Ligament-like joint limits for pybullet (paper §II-B3): the URDF says each DoF's range as a hard
<limit>; this runtime replaces the hard limit by OpenSim's CoordinateLimitForce law, a spring K and
damper B that engage beyond the range over a smooth transition, so that the three engines share
one limit model. Parameters come from the URDF's sidecar (`limits:`)."""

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


class LimitSprings:
    def __init__(self, pb, uid: int, sidecar_yaml, client: int = 0, names: list[str] | None = None):
        """Springs on the revolute joints (or only those in `names`; the others keep their hard
        limits). One K for every joint is stiff for the lightest bones: sqrt(K / I) of a phalanx is
        ~7e5 rad/s, so an explicit torque needs time steps well below 1e-6 s there."""
        self.pb, self.uid, self.client = pb, uid, client
        cfg = yaml.safe_load(open(sidecar_yaml))["limits"]
        self.K, self.B, self.transition = cfg["stiffness"], cfg["damping"], cfg["transition_rad"]
        self.joints, lo, hi = [], [], []
        for i in range(pb.getNumJoints(uid, physicsClientId=client)):
            info = pb.getJointInfo(uid, i, physicsClientId=client)
            if info[2] == pb.JOINT_REVOLUTE and (names is None or info[1].decode() in names):
                self.joints.append(i)
                lo.append(info[8])
                hi.append(info[9])
                # the spring replaces the hard stop
                pb.changeDynamics(uid, i, jointLowerLimit=-1e3, jointUpperLimit=1e3, physicsClientId=client)
        self.lower, self.upper = np.array(lo), np.array(hi)
        pb.setJointMotorControlArray(uid, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.joints),
                                     physicsClientId=client)

    def step(self) -> np.ndarray:
        """Apply the limit torques for the coming pybullet step; return them."""
        states = self.pb.getJointStates(self.uid, self.joints, physicsClientId=self.client)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        tau = limit_torque(q, qd, self.lower, self.upper, self.K, self.B, self.transition)
        self.pb.setJointMotorControlArray(self.uid, self.joints, self.pb.TORQUE_CONTROL, forces=tau.tolist(),
                                          physicsClientId=self.client)
        return tau
