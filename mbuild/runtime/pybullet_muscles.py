"""mbuild's pybullet muscle runtime: the paper's Hill muscles (mbuild.muscle) acting along their
polylines on a URDF loaded in pybullet. Each step it reads the waypoints' world positions from the
links' frames, computes l_mt and its rate, the tendon force at the current activation, and applies
equal and opposite forces at consecutive waypoints along each segment.

pybullet 3.2.7 answers no state query on a multibody of 128 links or more (the whole mouse has 225),
so the runtime works on a part of the mouse cut out of the URDF (`mbuild.io.urdf.subtree`) or on the
whole reduced mouse (recipes/mouse-pybullet.yaml, 104 links). The sidecar gives every waypoint in the
frame of the URDF link that carries it, so bones merged into another link need nothing here."""

from __future__ import annotations

import numpy as np

from .. import muscle as hill
from ..io import sidecar


class MuscleRuntime:
    def __init__(self, pb, uid: int, muscles_yaml, client: int = 0, names: list[str] | None = None):
        self.pb, self.uid, self.client = pb, uid, client
        links = {pb.getBodyInfo(uid, physicsClientId=client)[0].decode(): -1}
        for i in range(pb.getNumJoints(uid, physicsClientId=client)):
            links[pb.getJointInfo(uid, i, physicsClientId=client)[12].decode()] = i
        all_muscles = sidecar.read(muscles_yaml)
        self.muscles = [m for m in all_muscles if (names is None or m.name in names)
                        and all(w.body in links for w in m.waypoints)]
        self.names = [m.name for m in self.muscles]
        self.links = [[links[w.body] for w in m.waypoints] for m in self.muscles]
        self.points = [np.array([w.point for w in m.waypoints]) for m in self.muscles]
        self.params = {k: np.array([getattr(m, k) for m in self.muscles])
                       for k in ("f_max", "l_opt", "l_slack", "pennation", "v_max")}
        self.activation = np.zeros(len(self.muscles))
        self._last_length = None

    def _frame(self, link: int):
        pb = self.pb
        if link == -1:
            pos, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=self.client)
            dyn = pb.getDynamicsInfo(self.uid, -1, physicsClientId=self.client)
            inv = pb.invertTransform(dyn[3], dyn[4])
            pos, orn = pb.multiplyTransforms(pos, orn, *inv)
        else:
            s = pb.getLinkState(self.uid, link, computeForwardKinematics=1, physicsClientId=self.client)
            pos, orn = s[4], s[5]
        return np.array(pos), np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)

    def frames(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """(position, rotation) of every link the muscles use, in one batched query."""
        used = sorted({k for links in self.links for k in links})
        out = {}
        if -1 in used:
            out[-1] = self._frame(-1)
        rest = [k for k in used if k != -1]
        if rest:
            states = self.pb.getLinkStates(self.uid, rest, computeForwardKinematics=1, physicsClientId=self.client)
            for k, s in zip(rest, states):
                out[k] = (np.array(s[4]), np.array(self.pb.getMatrixFromQuaternion(s[5])).reshape(3, 3))
        return out

    def waypoints(self) -> list[np.ndarray]:
        frames = self.frames()
        out = []
        for links, pts in zip(self.links, self.points):
            world = []
            for link, p in zip(links, pts):
                if link not in frames:
                    frames[link] = self._frame(link)
                pos, R = frames[link]
                world.append(R @ p + pos)
            out.append(np.array(world))
        return out

    def step(self, excitation, dt: float) -> np.ndarray:
        """Advance activations by dt, apply the muscle forces for the coming pybullet step, return them."""
        self.activation = hill.activation_step(self.activation, np.broadcast_to(excitation, self.activation.shape), dt)
        pts = self.waypoints()
        lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in pts])
        speed = np.zeros_like(lengths) if self._last_length is None else (lengths - self._last_length) / dt
        self._last_length = lengths
        P = self.params
        force = hill.tendon_force(self.activation, lengths, speed, P["f_max"], P["l_opt"], P["l_slack"],
                                  P["pennation"], P["v_max"])
        force = np.maximum(force, 0.0)  # a muscle pulls, never pushes
        for F, p, links in zip(force, pts, self.links):
            for k in range(len(p) - 1):
                u = p[k + 1] - p[k]
                u = u / np.linalg.norm(u)
                self.pb.applyExternalForce(self.uid, links[k], (F * u).tolist(), p[k].tolist(),
                                           self.pb.WORLD_FRAME, physicsClientId=self.client)
                self.pb.applyExternalForce(self.uid, links[k + 1], (-F * u).tolist(), p[k + 1].tolist(),
                                           self.pb.WORLD_FRAME, physicsClientId=self.client)
        return force
