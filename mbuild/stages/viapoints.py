"""Wrapping -> via points (paper §III-A: the paper placed extra waypoints by hand where Charles et
al.'s muscles wrap, "when necessary"). Here per muscle: the wrapped path's tangent points on its wrap
surfaces (OpenSim, at a pose where the muscle wraps) are carried onto this model's bones as
initial via points, then moved (within a bound, per coordinate) so that the polyline's moment arms
about every Charles coordinate the muscle spans match Charles's, scaled by the thigh-length ratio,
over sweeps of each coordinate's range. The recipe may free Charles's own intermediate path points
as well (they are constraints on the path, as the tangent points are, and the registration moves
them like any other point) and place one more via point beside a path's end where the carried
geometry cannot give Charles's moment arms (`via_point_fit`). Origins and insertions stay where the
transfer put them, on the bone. The residual per muscle is reported before and after.

The fit is a bounded least squares with the exact Jacobian (`PathMoments`): the frames at the
sweep poses are computed once per muscle, and each evaluation is a few array operations.

A fixed via point has no tissue to rest on where the mouse has none: with `off_bone`, each fitted
point's distance to its host bone's surface beyond an allowed soft-tissue depth (per bone, recipe
data) is one more residual (`OffBone`), so that the moment arms are not bought with a loop through
the air under the foot."""

from __future__ import annotations

from fnmatch import fnmatchcase

import numpy as np
from scipy.optimize import least_squares

from mbuild.core.kinematics import Kinematics, MusclePaths, sweep
from mbuild.core.model import Model, Muscle, Waypoint
from mbuild.core.kinematics import frame_in as _in_frame
from mbuild.core.kinematics import zero_pose_frames as _zero_pose_frames
from mbuild.core import meshes
from mbuild.engines.opensim import quiet_opensim
from mbuild.stages.surface import Surface


def charles_sweeps(charles: Model, dofs: list[str], n: int) -> tuple[np.ndarray, list[tuple[str, int]]]:
    names = charles.dof_names()
    Q = np.concatenate([sweep(charles, dof, n) for dof in dofs])
    return Q, [(dof, names.index(dof)) for dof in dofs for _ in range(n)]


class OpenSimReference:
    """The Charles model in OpenSim: wrapped lengths, moment arms and wrap tangent points."""

    def __init__(self, path):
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
# where an extra via point (`extra`) starts: this far (m) from the path's end, towards its neighbour
EXTRA_START = 5e-4


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross's own axis handling costs more than the products here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


class PathMoments:
    """One polyline's moment arms about each pose's own Charles coordinate (the chain rule through
    the pose map, dl/dq_charles = sum_d dl/dq_d dq_d/dq_charles) and its lengths, with their exact
    derivatives with respect to the body-frame positions of its waypoints. The frames are computed
    once: a waypoint x moves with the Charles coordinate at g = omega x X + k (X = R x + t, its world
    position; omega and k summed over the mouse DoFs that move its bone), the moment arm is
    sum_s u_s . (g_(s+1) - g_s) over the segments' unit vectors u_s, and its gradient follows in
    closed form, so that the fit needs no finite differences."""

    def __init__(self, model: Model, bodies: list[str], Qm: np.ndarray, Jr: np.ndarray):
        kin = Kinematics(model, only=sorted(set(bodies)))
        R, p, w, c = kin.forward(Qm, dof_axes=True)
        b = np.array([kin.index[x] for x in bodies])
        Jw = Jr[:, None, :] * kin.ancestry()[b].astype(float)[None]  # (P, W, D)
        self.R, self.t = R[:, b], p[:, b]
        self.omega = np.einsum("pwd,pdi->pwi", Jw, w)
        self.k = -np.einsum("pwd,pdi->pwi", Jw, _cross(w, c))

    def __call__(self, local: np.ndarray, grad: bool = True):
        """Moment arms (P,) and lengths (P,); with `grad`, also their derivatives (P, W, 3) with
        respect to each waypoint's body-frame position."""
        X = np.einsum("pwij,wj->pwi", self.R, local) + self.t
        G = _cross(self.omega, X) + self.k
        d = X[:, 1:] - X[:, :-1]
        seg = np.linalg.norm(d, axis=-1)
        u = d / seg[..., None]
        dG = G[:, 1:] - G[:, :-1]
        ud = np.einsum("psi,psi->ps", u, dG)
        if not grad:
            return ud.sum(1), seg.sum(1)
        e = (dG - u * ud[..., None]) / seg[..., None]  # d(u . dG)/d(segment vector)
        pad = np.zeros_like(X[:, :1])
        v = np.concatenate([pad, u], 1) - np.concatenate([u, pad], 1)  # dl/dX
        dm = np.concatenate([pad, e], 1) - np.concatenate([e, pad], 1) + _cross(v, self.omega)
        return (ud.sum(1), seg.sum(1), np.einsum("pwji,pwj->pwi", self.R, dm),
                np.einsum("pwji,pwj->pwi", self.R, v))


def depth_of(depth: dict, body: str) -> float:
    """A bone's soft-tissue depth (`off_bone.depth`): the first pattern (fnmatch, in the recipe's
    order) matching the body, else the default."""
    for pattern, d in (depth.get("bones") or {}).items():
        if fnmatchcase(body, pattern):
            return float(d)
    return float(depth["default"])


class OffBone:
    """How far each fitted point lies beyond its host bone's allowed soft-tissue depth, with the
    gradient: the distance to the nearest point of a dense sample of the bone's surface (k-d tree,
    `surface.Surface`), in the bone's own frame, as the waypoints are. The gradient is the unit
    vector from that sample point, exact for the sampled distance (the sample is `spacing` apart,
    well under the depths)."""

    def __init__(self, model: Model, cfg: dict):
        self.model = model
        self.depth = cfg["depth"]
        self.weight = float(cfg.get("weight", 1.0))
        self.spacing = float(cfg.get("spacing", 1e-4))
        self._surfaces = {}

    def surface(self, body: str):
        if body not in self._surfaces:
            b = self.model.bodies[body]
            self._surfaces[body] = Surface(meshes.load(b.mesh.path, b.mesh.scale), self.spacing)
        return self._surfaces[body]

    def excess(self, bodies: list[str], X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per point: its distance beyond its bone's depth (0 within it), and the gradient (unit
        vector away from the surface; 0 within the depth)."""
        out, grad = np.zeros(len(X)), np.zeros_like(X)
        for body in sorted(set(bodies)):
            k = np.array([i for i, b in enumerate(bodies) if b == body])
            Y, d = self.surface(body).nearest(X[k], workers=1)
            beyond = d - depth_of(self.depth, body)
            on = beyond > 0
            out[k[on]] = beyond[on]
            grad[k[on]] = (X[k[on]] - Y[on]) / d[on, None]
        return out, grad


def fit(mouse: Model, charles: Model, muscle: Muscle, ref: OpenSimReference, sweeps: Sweeps, regs, cfg,
        scale: float, bound: float = 0.002, length_weight: float = 1.0, path_points: bool = False,
        extra: list[str] = (), off_bone: OffBone | None = None) -> dict:
    """Insert and fit via points for one transferred muscle (in place); return residuals (m).

    Free, each within `bound` (m, per coordinate) of where the registration put it: the tangent
    points of Charles's wraps carried over (muscles that wrap in his model), and with `path_points`
    Charles's own intermediate path points too (the origin and insertion stay on the bone).
    `extra`: bodies on which one more via point is placed beside the muscle's end on that body,
    starting EXTRA_START up the path from it, free like the others. `off_bone`: the fitted points
    held within their bones' soft-tissue depths (a residual per point, `OffBone`)."""
    cname = muscle.name.split("_", 1)[1]
    cm = charles.muscles[cname]
    dofs = [d for d in charles.spanned_dofs([w.body for w in cm.waypoints]) if d in sweeps.dofs]
    rows = sweeps.rows(dofs)
    Qc = sweeps.Qc[rows]
    tags = [sweeps.tags[k] for k in rows]
    cnames = charles.dof_names()
    Lc, dLc = ref.length_and_dl(cname, cnames, Qc, dofs)
    target = scale * np.array([dLc[k, dofs.index(t[0])] for k, t in enumerate(tags)])
    Qm = sweeps.Qm[rows]
    Jr = sweeps.J[rows][np.arange(len(rows)), :, [t[1] for t in tags]]  # (P, mouse DoFs)
    # the length the path should keep: Charles's wrapped length scaled by this muscle's own
    # geometric scale (its transferred polyline against Charles's, over the same poses), not the
    # thigh ratio: the bones do not scale alike (this model's ilium is 0.6 of Charles's x the thigh
    # ratio), and a path held to the thigh ratio would be stretched or shrunk by its via points
    plain = PathMoments(mouse, [w.body for w in muscle.waypoints], Qm, Jr)
    m0, L0 = plain(np.array([w.point for w in muscle.waypoints]), grad=False)
    geometric_scale = float(np.mean(L0 / MusclePaths(Kinematics(charles), [cm]).lengths(Qc)[:, 0]))
    target_length = geometric_scale * Lc

    def rms(x):
        return float(np.sqrt(np.mean(x ** 2)))

    before = m0 - target
    result = {"muscle": muscle.name, "dofs": dofs, "via_points": 0, "rms_before_m": rms(before),
              "target_rms_m": rms(target), "geometric_scale": geometric_scale}
    result["length_rms_before_m"] = result["length_rms_after_m"] = rms(L0 - target_length)
    result["rms_after_m"] = result["rms_before_m"]
    wps, inserted = list(muscle.waypoints), []
    mf = _zero_pose_frames(mouse)
    if cm.wraps:
        wraps = ref.wrap_points(cname, cnames, np.concatenate([np.zeros((1, len(cnames))), Qc]))
        if not wraps:
            result["note"] = "never wraps over the sweeps"
        cf = _zero_pose_frames(charles)
        # carry the tangent points like any other point; keep them on the bone of the path point they follow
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
        for offset, (after, w) in enumerate(sorted(inserted, key=lambda a: a[0])):
            wps.insert(after + 1 + offset, w)
    for body in extra:
        # beside the end on that body (the insertion's if both ends are on it), towards its neighbour
        end = len(wps) - 1 if wps[-1].body == body else 0
        if wps[end].body != body:
            raise ValueError(f"{muscle.name}: an extra via point on {body}, where neither end of the path is")
        nb = end - 1 if end else 1
        Rb, pb = _in_frame(mf, wps[nb].body, body)
        step = Rb @ wps[nb].point + pb - wps[end].point
        w = Waypoint(body, wps[end].point + EXTRA_START * step / np.linalg.norm(step))
        inserted.append((end - 1 if end else 0, w))
        wps.insert(end if end else 1, w)
    via_idx = [i for i, w in enumerate(wps) if any(w is v for _, v in inserted)]
    free = [i for i in range(len(wps)) if i in via_idx or (path_points and 0 < i < len(wps) - 1)]
    if not free:
        return result
    local0 = np.array([w.point for w in wps], float)
    paths = PathMoments(mouse, [w.body for w in wps], Qm, Jr)

    def local_of(s):
        x = local0.copy()
        x[free] = x[free] + s.reshape(-1, 3)
        return x

    # the moment arms (scaled from Charles's by the thigh ratio), and the muscle-tendon length kept
    # within LENGTH_TOLERANCE of its target on average: moment arms alone let the via points lengthen
    # a path by up to a half (QF, OI, ILI), which the scaling then puts into l_opt and l_slack. Only
    # the mean is held, and only outside the band: the length's variation over the poses is the
    # moment arms', and a tighter hold costs them (VI's Fig. 6 RMS 0.007 -> 0.039 held exactly)
    tol = LENGTH_TOLERANCE * float(np.mean(target_length))
    w_len = length_weight * np.sqrt(len(Qm))

    def excess(L):
        dev = float(np.mean(L - target_length))
        return np.sign(dev) * max(abs(dev) - tol, 0.0)

    # the off-bone residuals weighed like the moment arms' RMS: at weight 1, a point 1 mm beyond its
    # depth costs what 1 mm of RMS moment-arm error over the poses does
    free_bodies = [wps[i].body for i in free]
    w_off = (off_bone.weight if off_bone else 0.0) * np.sqrt(len(Qm))

    def off(x):
        if off_bone is None:
            return np.zeros(0), np.zeros((0, 3 * len(free)))
        e, g = off_bone.excess(free_bodies, x[free])
        J = np.zeros((len(free), len(free), 3))
        J[np.arange(len(free)), np.arange(len(free))] = g
        return w_off * e, w_off * J.reshape(len(free), -1)

    def f(s, hold=True):
        x = local_of(s)
        m, L = paths(x, grad=False)
        return np.r_[m - target, w_len * excess(L) if hold else 0.0, off(x)[0]]

    def jac(s, hold=True):
        x = local_of(s)
        _, L, dm, dL = paths(x)
        on = hold and excess(L) != 0.0
        return np.r_[dm[:, free].reshape(len(Qm), -1), (w_len * dL[:, free].mean(0).reshape(1, -1)) if on else
                     np.zeros((1, 3 * len(free))), off(x)[1]]

    # the moment arms first, then (only if the length strayed beyond the band) both from there.
    # Stopped at a relative change of 1e-5: scipy's default 1e-8 took twice the iterations and moved
    # no Fig. 6 RMS in its third decimal (the 42 muscles' residuals sum to 15.408 mm against 15.419)
    opts = dict(bounds=(-bound, bound), x_scale=1e-4, jac=jac, ftol=1e-5, xtol=1e-5)
    sol = least_squares(f, np.zeros(3 * len(free)), kwargs={"hold": False}, **opts)
    if f(sol.x)[len(Qm)] != 0.0:
        sol = least_squares(f, sol.x, **opts)
    x = local_of(sol.x)
    m, L = paths(x, grad=False)
    after = m - target
    if rms(after) < rms(before):
        muscle.waypoints = [Waypoint(w.body, x[i].copy()) for i, w in enumerate(wps)]
        result["via_points"] = len(via_idx)
        result["path_points_fitted"] = len(free) - len(via_idx)
        result["rms_after_m"] = rms(after)
        result["length_rms_after_m"] = rms(L - target_length)
    else:
        result["note"] = "via points did not improve the fit; left out"
    return result
