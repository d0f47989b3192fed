"""Carry the Charles muscles onto this model's bones, and map Charles poses onto this model's DoFs.

Points: a Charles path point on body b is expressed (at the zero pose) in the frame of the Charles
bone whose registration carries b, mapped by that registration into this model's bone frame, then
attached to the nearest of the bones it may land on (the foot's points to the tarsus or one of the
metatarsals, ...), in that bone's frame, the bones of one muscle kept on one chain of the skeleton
(`on_one_chain`).

Poses: a Charles pose puts each registered Charles bone at some orientation relative to its parent;
the same anatomical posture here is the one whose joint angles give the registered child bone the
same orientation relative to the registered parent, R_m(theta) = Q_parent R_c Q_child^T, with Q the
rotation part of each registration. Each joint's angles are solved by least squares (with a tiny
pull towards zero, which settles the ankle's two parallel DoFs)."""

from __future__ import annotations

import numpy as np
import trimesh

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics, axis_angle_matrices
from mbuild.core.model import Model, Muscle, Waypoint
from mbuild.core.kinematics import frame_in as _in_frame
from mbuild.core.kinematics import zero_pose_frames as _zero_pose_frames
from mbuild.stages import surface
from mbuild.stages.register import Registration


def rotation_part(A: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(A)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R


def transfer_muscles(mouse: Model, charles: Model, regs: dict[str, Registration], cfg: dict,
                     side: str = "R", on_surface: bool = False) -> tuple[list[Muscle], dict]:
    """The muscles carried over, and per muscle the distance of its origin and insertion to the
    surface of the bone it lands on as registered (before any projection). With `on_surface`, the
    origin and insertion are then moved to the closest point of that surface; via points stay
    where the registration puts them."""
    mf, cf = _zero_pose_frames(mouse), _zero_pose_frames(charles)
    surfaces = {}

    def closest(body, ref, x):
        if (body, ref) not in surfaces:
            surfaces[body, ref] = trimesh.proximity.ProximityQuery(surface.union(mouse, [body], mf, ref))
        Y, d, _ = surfaces[body, ref].on_surface(x[None])
        return Y[0], float(d[0])

    out, distances = [], {}
    for m in charles.muscles.values():
        placed = []  # per path point: its candidate bones, each with (closest surface point, distance)
        for w in m.waypoints:
            reg = regs[cfg["carried_by"][w.body]]
            R, p = _in_frame(cf, w.body, reg.charles_body)
            x = reg.apply(R @ w.point + p)  # in reg.frame_body's frame
            placed.append((reg, x, {b: closest(b, reg.frame_body, x) for b in cfg["targets"][w.body]}))
        bones = on_one_chain(mouse, [{b: d for b, (_, d) in near.items()} for _, _, near in placed], m.name)
        wps, ends = [], []
        for k, ((reg, x, near), body) in enumerate(zip(placed, bones)):
            if k in (0, len(m.waypoints) - 1):
                ends.append(near[body][1])
                if on_surface:
                    x = near[body][0]
            Rb, pb = _in_frame(mf, body, reg.frame_body)
            wps.append(Waypoint(body, Rb.T @ (x - pb)))
        distances[f"{side}_{m.name}"] = {"origin_m": ends[0], "insertion_m": ends[1],
                                         "origin_body": wps[0].body, "insertion_body": wps[-1].body}
        out.append(Muscle(f"{side}_{m.name}", m.f_max, m.l_opt, m.l_slack, m.pennation, m.v_max, wps,
                          group="hindlimb", wraps=list(m.wraps)))
    return out, distances


def on_one_chain(mouse: Model, distances: list[dict[str, float]], what: str = "") -> list[str]:
    """The bone of each path point (from its candidates, with their distances), nearest in total
    under one constraint: consecutive points lie on the same bone or on bones of which one is the
    other's ancestor. Charles's foot and toes are one rigid body each and this model's are five
    rays: nearest-bone placement alone threaded FDL's and EDL's tendons from digit 3 to digit 4
    and back (and PDQI's over three metatarsals), a tendon between neighbouring toes whose tiny
    inertias made OpenSim's explicit integrator take steps 15x shorter. Solved exactly by dynamic
    programming over the points (Viterbi)."""
    def ancestors(b):
        out = {b}
        while b in mouse.joints:
            b = mouse.joints[b].parent
            out.add(b)
        return out

    lines = {b: ancestors(b) for d in distances for b in d}

    def linked(a, b):
        return a in lines[b] or b in lines[a]

    cost = [dict(distances[0])]
    back: list[dict[str, str]] = []
    for d in distances[1:]:
        prev, step, arg = cost[-1], {}, {}
        for b, db in d.items():
            options = [(c, a) for a, c in prev.items() if linked(a, b)]
            if options:
                c, a = min(options)
                step[b], arg[b] = c + db, a
        if not step:
            raise MbuildError(f"{what}: no bones on one chain of the skeleton among {sorted(prev)} and {sorted(d)} "
                              "(the landmarks file's `targets`)")
        cost.append(step)
        back.append(arg)
    bone = min(cost[-1], key=lambda b: (cost[-1][b], b))
    chosen = [bone]
    for arg in reversed(back):
        bone = arg[bone]
        chosen.append(bone)
    return chosen[::-1]


class PoseMap:
    """Charles coordinates -> this model's DoFs for the registered hindlimb chain."""

    # this model's joint (child body) <- (Charles child body, Charles parent body) whose relative
    # orientation it reproduces
    def __init__(self, mouse: Model, charles: Model, regs: dict[str, Registration], cfg: dict):
        self.mouse, self.charles = mouse, charles
        self.ckin = Kinematics(charles)
        self.mnames = mouse.dof_names()
        carried = cfg["carried_by"]
        mf, cf = _zero_pose_frames(mouse), _zero_pose_frames(charles)
        # rotation part of each Charles body's registration, from the body's own frame (which may sit
        # rotated in the registered bone's frame at the zero pose)
        Q = {body: rotation_part(regs[carried[body]].A) @ _in_frame(cf, body, regs[carried[body]].charles_body)[0]
             for body in carried}
        self.joints = []
        for mchild, cchild, cparent in cfg["pose_chain"]:
            j = mouse.joints[mchild]
            # the registrations map Charles bone frames to mouse frames of reg.frame_body; a mouse
            # body whose frame differs from it at the zero pose (the phalanges vs the tarsus) is
            # related through the zero-pose offset
            Rp0 = _in_frame(mf, j.parent, regs[carried[cparent]].frame_body)[0]
            Rc0 = _in_frame(mf, mchild, regs[carried[cchild]].frame_body)[0]
            self.joints.append((j, cchild, cparent, Rp0.T @ Q[cparent], Rc0.T @ Q[cchild]))
        self.cindex = {b: i for i, b in enumerate(self.ckin.bodies)}

    def __call__(self, qc: np.ndarray) -> np.ndarray:
        """(P, Charles DoFs) -> (P, mouse DoFs); DoFs outside the chain stay zero."""
        qc = np.atleast_2d(qc)
        Rc, _ = self.ckin.forward(qc)
        out = np.zeros((len(qc), len(self.mnames)))
        for j, cchild, cparent, Qp, Qc in self.joints:
            rel = np.swapaxes(Rc[:, self.cindex[cparent]], 1, 2) @ Rc[:, self.cindex[cchild]]
            target = j.rotation.T @ Qp @ rel @ Qc.T
            th = solve_angles([d.axis for d in j.dofs], target)
            for i, d in enumerate(j.dofs):
                out[:, self.mnames.index(d.name)] = th[:, i]
        return out

    def check(self, qc: np.ndarray) -> dict:
        """Per joint, over the Charles poses qc: how far (deg) this model's child bone, at the mapped
        angles, is turned from the registered Charles child bone relative to the parent (what a
        joint with fewer DoFs than Charles's cannot follow), and the mapped DoFs' ranges."""
        qc = np.atleast_2d(qc)
        qm = self(qc)
        Rc, _ = self.ckin.forward(qc)
        out = {}
        for j, cchild, cparent, Qp, Qc in self.joints:
            rel = np.swapaxes(Rc[:, self.cindex[cparent]], 1, 2) @ Rc[:, self.cindex[cchild]]
            target = j.rotation.T @ Qp @ rel @ Qc.T
            R = np.broadcast_to(np.eye(3), target.shape)
            for d in j.dofs:
                R = R @ axis_angle_matrices(d.axis, qm[:, self.mnames.index(d.name)])
            cos = np.clip((np.trace(np.swapaxes(R, 1, 2) @ target, axis1=1, axis2=2) - 1) / 2, -1, 1)
            err = np.degrees(np.arccos(cos))
            out[j.child] = {"charles": f"{cparent} -> {cchild}", "median_deg": float(np.median(err)),
                            "max_deg": float(err.max()),
                            "ranges_deg": {d.name: [float(np.degrees(qm[:, self.mnames.index(d.name)].min())),
                                                    float(np.degrees(qm[:, self.mnames.index(d.name)].max()))]
                                           for d in j.dofs}}
        return out

    def jacobian(self, qc: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """d(mouse DoFs)/d(Charles DoFs) at one pose, (mouse DoFs, Charles DoFs)."""
        return self.jacobians(np.atleast_2d(qc), h)[0]

    def jacobians(self, Qc: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """d(mouse DoFs)/d(Charles DoFs) at P poses, (P, mouse DoFs, Charles DoFs), by central
        differences of one batched call."""
        P, n = Qc.shape
        steps = h * np.eye(n)
        Q = np.concatenate([(Qc[:, None, :] + steps[None]).reshape(-1, n), (Qc[:, None, :] - steps[None]).reshape(-1, n)])
        M = self(Q)
        plus, minus = M[: P * n].reshape(P, n, -1), M[P * n:].reshape(P, n, -1)
        return np.swapaxes((plus - minus) / (2 * h), 1, 2)


# the pull towards zero that settles parallel DoFs (the ankle's two), as a weight on the angles
_PULL = 1e-4


def solve_angles(axes: list[np.ndarray], target: np.ndarray, iterations: int = 50) -> np.ndarray:
    """Angles th (P, n) about successive axes with R_1(th_1)...R_n(th_n) closest to each target
    (P, 3, 3), by least squares on the matrix entries plus a tiny pull of th to zero: Gauss-Newton
    from zero for all poses at once (analytic Jacobian dR/dth_i = R_1..R_i [a_i]x..R_n)."""
    P, n = len(target), len(axes)
    K = [np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]) for a in axes]
    th = np.zeros((P, n))
    for _ in range(iterations):
        Rs = [axis_angle_matrices(a, th[:, i]) for i, a in enumerate(axes)]
        left = [np.broadcast_to(np.eye(3), (P, 3, 3))]
        for R in Rs:
            left.append(left[-1] @ R)
        right = [np.broadcast_to(np.eye(3), (P, 3, 3))]
        for R in reversed(Rs):
            right.insert(0, R @ right[0])
        r = np.concatenate([(left[-1] - target).reshape(P, 9), _PULL * th], axis=1)
        J = np.stack([(left[i + 1] @ K[i] @ right[i + 1]).reshape(P, 9) for i in range(n)], axis=2)
        J = np.concatenate([J, np.broadcast_to(_PULL * np.eye(n), (P, n, n))], axis=1)
        step = np.linalg.solve(np.swapaxes(J, 1, 2) @ J, -(np.swapaxes(J, 1, 2) @ r[..., None]))[..., 0]
        th = th + step
        if np.abs(step).max() < 1e-13:
            break
    return th
