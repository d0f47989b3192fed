"""Stance stage: the standing `rest` pose, derived from the paper's posture so that the animal stands on
its paws on a floor.

The paper's posture (the SDF's default_pose) fixes the joint angles but not how the body sits on a
floor: with the pelvis frame level, the mouse's forepaws touch the floor and its hind paws hang 13 mm
above it. This stage finds the pose closest to the paper's (least squares over the limb DoFs, each
deviation measured in units of its DoF's range) together with the trunk's pitch for which

  - every paw's lowest point lies on one plane, the floor (equality constraints),
  - every other bone stays at least `body_clearance` above that plane,
  - every DoF stays within its range,

and then places the root so that the paws' lowest points are `clearance` above z = 0. Both sides are
solved: the bone meshes are not mirror images (at the paper's pose the left and right forepaws' lowest
points differ by 0.23 mm), so mirrored angles cannot put all four paws on one plane without a roll of
the trunk. The result goes into the IR: `model.poses['rest']` (joint angles) and `model.placements['rest']` (the
root's position and orientation), which every writer reads.

Recipe (`stance:`):

    stance:
      dofs: "^[LR](Scapula|Shoulder|Elbow|Wrist|Hip|Knee|Ankle)_"   # the solved DoFs
      paws: {LF: "^L(Carpus|MetaCarpus[0-9]+|FPhalange[0-9]+)$", ...}
      clearance: 0.0005                    # m, paws' lowest point above the floor
      body_clearance: 0.002                # m, every other bone above the paws' plane
"""

from __future__ import annotations

import re

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics
from mbuild.core.model import Model
from mbuild.core.placement import _hull

MAX_PITCH = np.radians(45.0)  # the trunk's pitch is searched within this (a standing animal, not a rearing one)
STARTS = np.radians([0.0])  # trunk pitches the search starts from (0, 10 and 20 deg all reached cost 0.0293)
MM = 1e3  # constraints in mm: of the order of the cost (deviations in units of range), which SLSQP needs
SOFT = 2e-5  # m: the lowest points are soft minima over the hull vertices, smooth on this scale
FTOL = 1e-6  # on the cost (~0.03): its last digits move the pose by well under 0.1 deg
INSIDE = 1e-3  # rad: solved values stay this far inside their range (MuJoCo's limits are soft)


def _soft_min(z: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Soft minimum (within SOFT of the lowest value) of each segment of z (P, V) that starts at
    `starts`: (P, segments). Smooth where the lowest vertex changes, which SLSQP needs."""
    low = np.minimum.reduceat(z, starts, axis=1)
    seg = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, z.shape[1]]))
    w = np.add.reduceat(np.exp(-(z - low[:, seg]) / SOFT), starts, axis=1)
    return low - SOFT * np.log(w)


class _Problem:
    """Kinematics of the whole skeleton for batches of candidate stances x = [pitch, solved DoFs]."""

    def __init__(self, model: Model, q_paper: np.ndarray, solved: list[int], paws: dict[str, str]):
        self.model, self.q_paper, self.solved = model, q_paper, np.array(solved)
        dofs = model.dofs()
        self.lo = np.array([dofs[i].lower for i in solved])
        self.hi = np.array([dofs[i].upper for i in solved])
        self.paw_names = list(paws)
        # bones that no solved DoF moves stay put in the root frame: their hull vertices are
        # transformed once, and the kinematics run for the limbs alone
        names = model.dof_names()
        moved = {names[i] for i in solved}
        moving = [b for b in model.order()
                  if any(d.name in moved for a in model.ancestors(b) if a in model.joints for d in model.joints[a].dofs)]
        self.kin = Kinematics(model, only=moving)
        R0, p0 = Kinematics(model).forward(q_paper[None])[:2]
        bodies, verts, owner, paw_of, fixed = [], [], [], [], []
        for name, i in self.kin.index.items():
            b = model.bodies[name]
            if b.mesh is None:
                continue
            which = [k for k, (_, rx) in enumerate(paws.items()) if re.search(rx, name)]
            hull = _hull(str(b.mesh.path), b.mesh.scale)
            if name in moving:
                owner += [len(bodies)] * len(hull)
                bodies.append(i)
                verts.append(hull)
                paw_of.append(which[0] if which else -1)
            elif which:
                raise MbuildError(f"paw bone {name!r} is moved by no solved DoF", key="stance.dofs")
            else:
                fixed.append(hull @ R0[0, i].T + p0[0, i])
        # the moving bones' hull vertices in one array, grouped by bone (`starts`: each bone's first)
        self.bodies, self.owner, self.paw_of = np.array(bodies), np.array(owner), np.array(paw_of)
        self.verts = np.vstack(verts)
        self.starts = np.r_[0, np.cumsum([len(v) for v in verts])[:-1]]
        # the fixed bones' lowest point can only be a vertex of their joint convex hull
        self.fixed = np.vstack(fixed) if fixed else np.zeros((0, 3))
        if len(self.fixed) > 4:
            self.fixed = self.fixed[ConvexHull(self.fixed).vertices]
        for k, paw in enumerate(self.paw_names):
            if not np.any(self.paw_of == k):
                raise MbuildError(f"no bone with a mesh matches paw {paw!r}", key=f"stance.paws.{paw}")
        self._memo: dict[bytes, tuple] = {}

    def pose(self, x: np.ndarray) -> np.ndarray:
        """Full pose vectors (P, D) from candidates (P, 1 + n)."""
        x = np.atleast_2d(x)
        q = np.tile(self.q_paper, (len(x), 1))
        q[:, self.solved] = x[:, 1:]
        return q

    def lows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lowest z of each paw (P, paws) and of every other bone (P,), the root at the origin pitched by x[0]."""
        x = np.atleast_2d(x)
        R, p = self.kin.forward(self.pose(x))[:2]
        tilt = Rotation.from_euler("x", x[:, :1]).as_matrix()[:, 2, :]  # (P, 3): world z row
        zrow = np.einsum("pj,pbjk->pbk", tilt, R[:, self.bodies])  # (P, B, 3)
        z0 = np.einsum("pj,pbj->pb", tilt, p[:, self.bodies])  # (P, B)
        z = np.einsum("vk,pvk->pv", self.verts, zrow[:, self.owner]) + z0[:, self.owner]  # (P, V)
        low = _soft_min(z, self.starts)  # (P, B)
        paws = np.stack([low[:, self.paw_of == k].min(axis=1) if np.any(self.paw_of == k) else low[:, 0]
                         for k in range(len(self.paw_names))], axis=1)
        others = [low[:, self.paw_of < 0]] if np.any(self.paw_of < 0) else []
        if len(self.fixed):
            others.append(_soft_min((self.fixed @ tilt.T).T, np.array([0])))
        other = np.min(np.hstack(others), axis=1) if others else np.full(len(x), np.inf)
        return paws, other

    def evaluate(self, x: np.ndarray, h: float = 1e-6):
        """(paws, other) at x and their forward-difference Jacobians, all in one batch."""
        key = np.asarray(x, float).tobytes()
        if key not in self._memo:
            X = np.vstack([x, x + h * np.eye(len(x))])
            paws, other = self.lows(X)
            self._memo = {key: (paws[0], other[0], (paws[1:] - paws[0]).T / h, (other[1:] - other[0]) / h)}
        return self._memo[key]


def solve(model: Model, cfg: dict, file: str | None = None, log=lambda s: None) -> dict:
    """Put the standing pose into `model.poses['rest']` and the root's placement into
    `model.placements['rest']`; returns what was found, for the report."""
    paper = dict(model.poses.get("rest", {}))
    q_paper = model.pose_vector(paper)
    names = model.dof_names()
    rx = re.compile(cfg["dofs"])
    solved = [i for i, n in enumerate(names) if rx.search(n)]
    if not solved:
        raise MbuildError(f"no DoF matches {cfg['dofs']!r}", file=file, key="stance.dofs")
    prob = _Problem(model, q_paper, solved, cfg["paws"])
    clearance = float(cfg.get("clearance", 0.0005))
    body_clearance = float(cfg.get("body_clearance", 0.002))
    span = prob.hi - prob.lo

    def cost(x):
        return float(np.sum(((x[1:] - q_paper[solved]) / span) ** 2))

    def cost_grad(x):
        return np.r_[0.0, 2 * (x[1:] - q_paper[solved]) / span ** 2]

    def level(x):  # every paw at the first paw's height
        paws = prob.evaluate(x)[0]
        return MM * (paws[1:] - paws[0])

    def level_jac(x):
        J = prob.evaluate(x)[2]
        return MM * (J[1:] - J[0])

    def above(x):
        paws, other = prob.evaluate(x)[:2]
        return MM * np.array([other - paws.min() - body_clearance])

    def above_jac(x):
        paws, _, J, Jo = prob.evaluate(x)
        return MM * (Jo - J[int(np.argmin(paws))])[None]

    lo = np.clip(q_paper[solved], prob.lo + INSIDE, prob.hi - INSIDE)
    bounds = [(-MAX_PITCH, MAX_PITCH)] + list(zip(prob.lo + INSIDE, prob.hi - INSIDE))
    # the lowest point of a paw is a minimum over hull vertices, so the problem has local minima:
    # started from the paper's joint angles at a few trunk pitches, the best feasible answer is kept
    best = None
    for pitch in STARTS:
        res = minimize(cost, np.r_[pitch, lo], jac=cost_grad, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": level, "jac": level_jac},
                                    {"type": "ineq", "fun": above, "jac": above_jac}],
                       options={"maxiter": 200, "ftol": FTOL})
        paws, other = prob.lows(res.x)
        feasible = float(paws[0].max() - paws[0].min()) < 1e-5 and other[0] - paws[0].min() > body_clearance - 1e-5
        log(f"stance: from a pitch of {np.degrees(pitch):.0f} deg: cost {res.fun:.4g} after {res.nit} iterations"
            + ("" if feasible else " (infeasible)"))
        if feasible and (best is None or res.fun < best[0].fun):
            best = (res, paws[0], float(other[0]))
    if best is None:
        raise MbuildError("no standing pose found near the paper's posture (from every start, the paws could not "
                          "be put on one plane with the other bones above it)", file=file, key="stance")
    res, paws, other = best
    x = res.x
    q = prob.pose(x)[0]
    pose = {n: float(q[i]) for i, n in enumerate(names) if q[i] != 0.0 or n in paper}
    model.poses["rest"] = pose
    quat = Rotation.from_euler("x", x[0]).as_quat()  # x, y, z, w
    z0 = clearance - float(paws.min())
    model.placements["rest"] = np.array([0.0, 0.0, z0, quat[3], quat[0], quat[1], quat[2]])
    R, p = Kinematics(model).forward(q[None])[:2]
    tilt = Rotation.from_euler("x", x[0]).as_matrix()

    def height(body):
        return float((tilt @ p[0, model.order().index(body)])[2] + z0)

    changed = {names[i]: {"paper_deg": float(np.degrees(q_paper[i])), "stance_deg": float(np.degrees(q[i]))}
               for i in range(len(names)) if abs(q[i] - q_paper[i]) > 1e-9}
    return {"pitch_deg": float(np.degrees(x[0])), "root_height_m": z0,
            "paw_heights_m": {k: float(v - paws.min() + clearance) for k, v in zip(prob.paw_names, paws)},
            "lowest_other_bone_m": other - float(paws.min()) + clearance,
            "heights_m": {b: height(b) for b in cfg.get("report_heights", []) if b in model.bodies},
            "cost": float(res.fun), "iterations": int(res.nit), "changed": changed}


def root_placement(model: Model, pose: str) -> np.ndarray | None:
    """[x, y, z, qw, qx, qy, qz] of the root over the floor in `pose` if a stage placed it, else None."""
    return model.placements.get(pose)
