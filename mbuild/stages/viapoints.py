"""Wrapping -> via points (paper §III-A: the paper placed extra waypoints by hand where Charles et
al.'s muscles wrap). Here per wrapping muscle: the wrapped path's tangent points on its wrap
surfaces (OpenSim, at a pose where the muscle wraps) are carried onto this model's bones as
initial via points, then moved (within 2 mm) so that the polyline's moment arms about every Charles
coordinate the muscle spans match the wrapped Charles muscle's, scaled by the thigh-length ratio,
over sweeps of each coordinate's range. The residual per muscle is reported before and after."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from ..kinematics import Kinematics, MusclePaths, sweep
from ..model import Model, Muscle, Waypoint
from ..kinematics import frame_in as _in_frame
from ..kinematics import zero_pose_frames as _zero_pose_frames


def charles_sweeps(charles: Model, dofs: list[str], n: int) -> tuple[np.ndarray, list[tuple[str, int]]]:
    names = charles.dof_names()
    Q = np.concatenate([sweep(charles, dof, n) for dof in dofs])
    return Q, [(dof, names.index(dof)) for dof in dofs for _ in range(n)]


class OpenSimReference:
    """The Charles model in OpenSim: wrapped lengths, moment arms and wrap tangent points."""

    def __init__(self, path):
        from ..validate.crosssim import quiet_opensim

        self.osim = quiet_opensim()
        self.model = self.osim.Model(str(path))
        self.state = self.model.initSystem()
        self.coords = self.model.getCoordinateSet()
        self.names = None

    def set_pose(self, names: list[str], q: np.ndarray) -> None:
        for n, v in zip(names, q):
            c = self.coords.get(n)
            c.setLocked(self.state, False)
            c.setValue(self.state, float(v), False)
        self.model.realizePosition(self.state)

    def length_and_dl(self, muscle: str, names: list[str], Q: np.ndarray, dofs: list[str]):
        gp = self.model.getMuscles().get(muscle).getGeometryPath()
        L = np.empty(len(Q))
        dL = np.empty((len(Q), len(dofs)))
        for k, q in enumerate(Q):
            self.set_pose(names, q)
            L[k] = gp.getLength(self.state)
            for i, d in enumerate(dofs):
                dL[k, i] = -gp.computeMomentArm(self.state, self.coords.get(d))
        return L, dL

    def wrap_points(self, muscle: str, names: list[str], poses: np.ndarray):
        """Tangent points of the wrapped path at the first pose where it wraps: list of
        (index of the path point they follow, body, location)."""
        osim = self.osim
        gp = self.model.getMuscles().get(muscle).getGeometryPath()
        fixed = [gp.getPathPointSet().get(i).getName() for i in range(gp.getPathPointSet().getSize())]
        for q in poses:
            self.set_pose(names, q)
            cp = gp.getCurrentPath(self.state)
            out, last = [], -1
            for i in range(cp.getSize()):
                pp = cp.get(i)
                if osim.PathWrapPoint.safeDownCast(pp) is None:
                    last = fixed.index(pp.getName()) if pp.getName() in fixed else last
                    continue
                loc = pp.getLocation(self.state)
                out.append((last, pp.getParentFrame().getName(), np.array([loc.get(0), loc.get(1), loc.get(2)])))
            if out:
                return out
        return []


def moment_arm_residual(paths: MusclePaths, Qm: np.ndarray, J: np.ndarray, cols: list[int], target: np.ndarray,
                        with_lengths: bool = False):
    """Mouse dl/d(Charles coordinate) at the mapped poses minus the scaled Charles target (and the
    lengths, with `with_lengths`)."""
    L, dL = paths.lengths_and_derivatives(Qm)
    mine = np.einsum("pd,pd->p", dL[:, 0, :], J[np.arange(len(Qm)), :, cols])
    return (mine - target, L[:, 0]) if with_lengths else mine - target


class Sweeps:
    """Sweeps of every Charles coordinate over its range, mapped once onto this model's DoFs."""

    def __init__(self, charles: Model, pose_map, n: int = 11, skip=("zR_TorsoToPelvis",)):
        self.dofs = [d for d in charles.dof_names() if d not in skip]
        self.Qc, self.tags = charles_sweeps(charles, self.dofs, n)
        self.Qm = pose_map(self.Qc)
        self.J = pose_map.jacobians(self.Qc)  # (P, mouse DoFs, Charles DoFs)

    def rows(self, dofs: list[str]) -> np.ndarray:
        return np.array([k for k, t in enumerate(self.tags) if t[0] in dofs])


# how far (relative) a fitted path's mean length may stray from its target before it is held back
LENGTH_TOLERANCE = 0.10


def fit(mouse: Model, charles: Model, muscle: Muscle, ref: OpenSimReference, sweeps: Sweeps, regs, cfg,
        scale: float, bound: float = 0.002, length_weight: float = 1.0) -> dict:
    """Insert and fit via points for one transferred muscle (in place); return residuals (m)."""
    cname = muscle.name.split("_", 1)[1]
    cm = charles.muscles[cname]
    dofs = [d for d in charles.spanned_dofs([w.body for w in cm.waypoints]) if d in sweeps.dofs]
    rows = sweeps.rows(dofs)
    Qc = sweeps.Qc[rows]
    tags = [sweeps.tags[k] for k in rows]
    cnames = charles.dof_names()
    Lc, dLc = ref.length_and_dl(cname, cnames, Qc, dofs)
    target = scale * np.array([dLc[k, dofs.index(t[0])] for k, t in enumerate(tags)])
    Qm, J = sweeps.Qm[rows], sweeps.J[rows]
    cols = [t[1] for t in tags]
    kin = Kinematics(mouse, only=sorted({w.body for w in muscle.waypoints}))
    # the length the path should keep: Charles's wrapped length scaled by this muscle's own
    # geometric scale (its transferred polyline against Charles's, over the same poses), not the
    # thigh ratio: the bones do not scale alike (this model's ilium is 0.6 of Charles's x the thigh
    # ratio), and a path held to the thigh ratio would be stretched or shrunk by its via points
    own = MusclePaths(kin, [muscle]).lengths(Qm)[:, 0] / MusclePaths(Kinematics(charles), [cm]).lengths(Qc)[:, 0]
    geometric_scale = float(np.mean(own))
    target_length = geometric_scale * Lc

    def residual(m, paths=None):
        return moment_arm_residual(paths or MusclePaths(kin, [m]), Qm, J, cols, target)

    def both(paths):
        r, L = moment_arm_residual(paths, Qm, J, cols, target, with_lengths=True)
        return r, L - target_length

    def rms(x):
        return float(np.sqrt(np.mean(x ** 2)))

    before, before_l = both(MusclePaths(kin, [muscle]))
    result = {"muscle": muscle.name, "dofs": dofs, "via_points": 0, "rms_before_m": rms(before),
              "target_rms_m": rms(target), "geometric_scale": geometric_scale}
    result["length_rms_before_m"] = result["length_rms_after_m"] = rms(before_l)
    if not cm.wraps:
        result["rms_after_m"] = result["rms_before_m"]
        return result
    wraps = ref.wrap_points(cname, cnames, np.concatenate([np.zeros((1, len(cnames))), Qc]))
    if not wraps:
        result["rms_after_m"] = result["rms_before_m"]
        result["note"] = "never wraps over the sweeps"
        return result
    mf, cf = _zero_pose_frames(mouse), _zero_pose_frames(charles)
    # carry the tangent points like any other point; keep them on the bone of the path point they follow
    inserted = []
    for after, body, loc in wraps:
        reg = regs[cfg["carried_by"][body]]
        R, p = _in_frame(cf, body, reg.charles_body)
        x = reg.apply(R @ loc + p)
        # the via point rides on the bone of the path point before it, if the wrap's bone may carry it
        host = muscle.waypoints[max(after, 0)].body
        allowed = cfg["targets"].get(body, [host])
        if host not in allowed:
            host = allowed[0]
        Rb, pb = _in_frame(mf, host, reg.frame_body)
        inserted.append((after, Waypoint(host, Rb.T @ (x - pb))))
    wps = list(muscle.waypoints)
    for offset, (after, w) in enumerate(sorted(inserted, key=lambda a: a[0])):
        wps.insert(after + 1 + offset, w)
    trial = replace(muscle, waypoints=wps)
    via_idx = [i for i, w in enumerate(wps) if any(w is v for _, v in inserted)]
    x0 = np.concatenate([wps[i].point for i in via_idx])

    paths = MusclePaths(kin, [trial])

    # the moment arms (scaled from Charles's by the thigh ratio), and the muscle-tendon length kept
    # within LENGTH_TOLERANCE of its target on average: moment arms alone let the via points lengthen
    # a path by up to a half (QF, OI, ILI), which the scaling then puts into l_opt and l_slack. Only
    # the mean is held, and only outside the band: the length's variation over the poses is the
    # moment arms', and a tighter hold costs them (VI's Fig. 6 RMS 0.007 -> 0.039 held exactly)
    tol = LENGTH_TOLERANCE * float(np.mean(target_length))

    def excess(rl):
        dev = rl.mean()
        return length_weight * np.sqrt(len(rl)) * np.sign(dev) * max(abs(dev) - tol, 0.0)

    def f(x, hold=True):
        paths.local[via_idx] = x.reshape(-1, 3)
        r, rl = both(paths)
        return np.r_[r, excess(rl) if hold else 0.0]

    both_before = np.r_[before, excess(before_l)]
    # the moment arms first, then (only if the length strayed beyond the band) both from there
    sol = least_squares(f, x0, bounds=(x0 - bound, x0 + bound), x_scale=1e-4, diff_step=1e-3, kwargs={"hold": False})
    if f(sol.x)[-1] != 0.0:
        sol = least_squares(f, sol.x, bounds=(x0 - bound, x0 + bound), x_scale=1e-4, diff_step=1e-3)
    both_after = f(sol.x)
    after = both_after[: len(before)]
    for k, i in enumerate(via_idx):
        trial.waypoints[i] = Waypoint(trial.waypoints[i].body, sol.x[3 * k: 3 * k + 3].copy())
    if rms(after) < rms(before):
        muscle.waypoints = trial.waypoints
        result["via_points"] = len(via_idx)
        result["rms_after_m"] = rms(after)
        result["length_rms_after_m"] = rms(both(paths)[1])
    else:
        result["rms_after_m"] = result["rms_before_m"]
        result["note"] = "via points did not improve the fit; left out"
    return result
