"""Carry the Charles muscles onto this model's bones, and map Charles poses onto this model's DoFs.

Points: a Charles path point on body b is expressed (at the zero pose) in the frame of the Charles
bone whose registration carries b, mapped by that registration into this model's bone frame, then
attached to the nearest of the bones it may land on (the foot's points to the tarsus or one of the
metatarsals, ...), in that bone's frame.

Poses: a Charles pose puts each registered Charles bone at some orientation relative to its parent;
the same anatomical posture here is the one whose joint angles give the registered child bone the
same orientation relative to the registered parent, R_m(theta) = Q_parent R_c Q_child^T, with Q the
rotation part of each registration. Each joint's angles are solved by least squares (with a tiny
pull towards zero, which settles the ankle's two parallel DoFs)."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.optimize import least_squares

from ..io import meshes
from ..kinematics import Kinematics, axis_angle_matrices
from ..model import Model, Muscle, Waypoint
from ..kinematics import frame_in as _in_frame
from ..kinematics import zero_pose_frames as _zero_pose_frames
from .register import Registration


def rotation_part(A: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(A)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return R


def transfer_muscles(mouse: Model, charles: Model, regs: dict[str, Registration], cfg: dict,
                     side: str = "R") -> list[Muscle]:
    mf, cf = _zero_pose_frames(mouse), _zero_pose_frames(charles)
    queries = {}

    def query(body, ref):
        if (body, ref) not in queries:
            mesh = meshes.load(mouse.bodies[body].mesh.path, mouse.bodies[body].mesh.scale)
            R, p = _in_frame(mf, body, ref)
            queries[body, ref] = trimesh.proximity.ProximityQuery(
                trimesh.Trimesh(mesh.vertices @ R.T + p, mesh.faces, process=False))
        return queries[body, ref]

    out = []
    for m in charles.muscles.values():
        wps = []
        for w in m.waypoints:
            reg = regs[cfg["carried_by"][w.body]]
            R, p = _in_frame(cf, w.body, reg.charles_body)
            x = reg.apply(R @ w.point + p)  # in reg.frame_body's frame
            candidates = cfg["targets"][w.body]
            dists = [abs(query(b, reg.frame_body).signed_distance(x[None])[0]) for b in candidates]
            body = candidates[int(np.argmin(dists))]
            Rb, pb = _in_frame(mf, body, reg.frame_body)
            wps.append(Waypoint(body, Rb.T @ (x - pb)))
        out.append(Muscle(f"{side}_{m.name}", m.f_max, m.l_opt, m.l_slack, m.pennation, m.v_max, wps,
                          group="hindlimb", wraps=list(m.wraps)))
    return out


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
        for k in range(len(qc)):
            for j, cchild, cparent, Qp, Qc in self.joints:
                rel = Rc[k, self.cindex[cparent]].T @ Rc[k, self.cindex[cchild]]
                target = j.rotation.T @ Qp @ rel @ Qc.T
                axes = [d.axis for d in j.dofs]

                def resid(th):
                    R = np.eye(3)
                    for a, t in zip(axes, th):
                        R = R @ axis_angle_matrices(a, np.array([t]))[0]
                    return np.concatenate([(R - target).ravel(), 1e-4 * th])

                th = least_squares(resid, np.zeros(len(axes))).x
                for d, t in zip(j.dofs, th):
                    out[k, self.mnames.index(d.name)] = t
        return out

    def jacobian(self, qc: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """d(mouse DoFs)/d(Charles DoFs) at one pose, (mouse DoFs, Charles DoFs)."""
        base = self(qc)[0]
        J = np.zeros((len(base), len(qc)))
        for i in range(len(qc)):
            dq = np.zeros(len(qc))
            dq[i] = h
            J[:, i] = (self(qc + dq)[0] - self(qc - dq)[0]) / (2 * h)
        return J
