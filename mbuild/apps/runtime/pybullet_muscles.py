"""mbuild's pybullet muscle runtime: the paper's Hill muscles (mbuild.core.muscle) acting along their
polylines on a URDF loaded in pybullet. Each step it reads the links' frames and velocities in one
batched query, computes every muscle's l_mt and its rate (from the links' velocities, not a finite
difference, so the fibre damping acts on the current speed), the tendon force at the current
activation, and applies equal and opposite forces at consecutive waypoints along each segment.

Vectorised over all muscles and segments (numpy). The forces on a link are summed into one force at
its centre of mass and one torque, so a step costs two pybullet calls per loaded link, not two per
segment. Segments whose both ends lie on one link exert no net force or torque on it (the pair of
forces is collinear) and are skipped.

pybullet 3.2.7 answers no state query on a multibody of 128 links or more (the whole mouse has 225),
so the runtime works on a part of the mouse cut out of the URDF (`mbuild.backends.urdf.subtree`) or on the
whole reduced mouse (recipes/mouse-pybullet.yaml). The sidecar gives every waypoint in the frame of
the URDF link that carries it, so bones merged into another link need nothing here."""

from __future__ import annotations

import numpy as np

from mbuild.core import muscle as hill
from mbuild.backends import sidecar


def _rotations(quats: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions (x, y, z, w) -> (n, 3, 3) rotation matrices."""
    x, y, z, w = quats.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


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
        # flat tables: every waypoint (its link's slot in `used`, its point in the link frame) and
        # every segment (its muscle, its two waypoints)
        self.used = sorted({k for ls in self.links for k in ls})
        slot = {k: i for i, k in enumerate(self.used)}
        self._wp_slot = np.array([slot[k] for ls in self.links for k in ls], int)
        self._wp_point = np.concatenate(self.points) if self.points else np.zeros((0, 3))
        start = np.cumsum([0] + [len(ls) for ls in self.links])
        a = np.concatenate([np.arange(s, e - 1) for s, e in zip(start[:-1], start[1:])]) if self.muscles \
            else np.zeros(0, int)
        self._seg_a, self._seg_b = a, a + 1
        self._seg_muscle = np.repeat(np.arange(len(self.muscles)), [len(ls) - 1 for ls in self.links])
        self._links_rest = [k for k in self.used if k != -1]
        dyn = pb.getDynamicsInfo(uid, -1, physicsClientId=client)
        self._base_inertial = (dyn[3], dyn[4])  # the base's inertial frame in its link frame

    def state(self):
        """Link frames (p (n, 3), R (n, 3, 3)), centres of mass (n, 3), linear and angular velocities
        (n, 3) of the links in `self.used`, from one batched query (and the base's)."""
        pb, n = self.pb, len(self.used)
        p, q, c, v, w = (np.zeros((n, 3)), np.zeros((n, 4)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))
        i0 = 0
        if self.used and self.used[0] == -1:
            pos, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=self.client)
            lin, ang = pb.getBaseVelocity(self.uid, physicsClientId=self.client)
            fp, fo = pb.multiplyTransforms(pos, orn, *pb.invertTransform(*self._base_inertial))
            p[0], q[0], c[0], v[0], w[0] = fp, fo, pos, lin, ang
            i0 = 1
        if self._links_rest:
            states = pb.getLinkStates(self.uid, self._links_rest, computeLinkVelocity=1, computeForwardKinematics=1,
                                      physicsClientId=self.client)
            arr = np.array([s[0] + s[4] + s[5] + s[6] + s[7] for s in states])
            c[i0:], p[i0:], q[i0:], v[i0:], w[i0:] = arr[:, 0:3], arr[:, 3:6], arr[:, 6:10], arr[:, 10:13], arr[:, 13:16]
        return p, _rotations(q), c, v, w

    def frames(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """(position, rotation) of every link the muscles use, in one batched query."""
        p, R, _, _, _ = self.state()
        return {k: (p[i], R[i]) for i, k in enumerate(self.used)}

    def _world(self, p, R):
        s = self._wp_slot
        return np.einsum("nij,nj->ni", R[s], self._wp_point) + p[s]

    def waypoints(self) -> list[np.ndarray]:
        """World positions of every muscle's waypoints."""
        p, R, _, _, _ = self.state()
        world = self._world(p, R)
        bounds = np.cumsum([len(ls) for ls in self.links])[:-1]
        return np.split(world, bounds)

    def lengths(self):
        """(l_mt, dl_mt/dt, and the geometry the forces need) at the current state."""
        p, R, c, v, w = self.state()
        x = self._world(p, R)
        s = self._wp_slot
        xd = v[s] + np.cross(w[s], x - c[s])  # waypoint velocities
        d = x[self._seg_b] - x[self._seg_a]
        seg_len = np.linalg.norm(d, axis=1)
        u = d / np.maximum(seg_len, 1e-12)[:, None]
        seg_rate = np.einsum("ni,ni->n", u, xd[self._seg_b] - xd[self._seg_a])
        m = len(self.muscles)
        length = np.bincount(self._seg_muscle, seg_len, minlength=m)
        rate = np.bincount(self._seg_muscle, seg_rate, minlength=m)
        return length, rate, (x, u, c)

    def step(self, excitation, dt: float) -> np.ndarray:
        """Advance activations by dt, apply the muscle forces for the coming pybullet step, return them."""
        self.activation = hill.activation_step(self.activation, np.broadcast_to(excitation, self.activation.shape), dt)
        if not self.muscles:
            return np.zeros(0)
        length, rate, (x, u, c) = self.lengths()
        self._last_length = length
        P = self.params
        force = hill.tendon_force(self.activation, length, rate, P["f_max"], P["l_opt"], P["l_slack"],
                                  P["pennation"], P["v_max"])
        force = np.maximum(force, 0.0)  # a muscle pulls, never pushes
        self.apply(force, x, u, c)
        return force

    def apply(self, force, x, u, c):
        """Each segment pulls its two ends towards each other with its muscle's force; the forces on a
        link are summed into one force at its centre of mass and one torque."""
        a, b = self._seg_a, self._seg_b
        sa, sb = self._wp_slot[a], self._wp_slot[b]
        cross = sa != sb
        F = force[self._seg_muscle][cross, None] * u[cross]
        a, b, sa, sb = a[cross], b[cross], sa[cross], sb[cross]
        n = len(self.used)
        net_f, net_t = np.zeros((n, 3)), np.zeros((n, 3))
        np.add.at(net_f, sa, F)
        np.add.at(net_f, sb, -F)
        np.add.at(net_t, sa, np.cross(x[a] - c[sa], F))
        np.add.at(net_t, sb, np.cross(x[b] - c[sb], -F))
        pb = self.pb
        for i, k in enumerate(self.used):
            pb.applyExternalForce(self.uid, k, net_f[i].tolist(), c[i].tolist(), pb.WORLD_FRAME,
                                  physicsClientId=self.client)
            pb.applyExternalTorque(self.uid, k, net_t[i].tolist(), pb.WORLD_FRAME, physicsClientId=self.client)
