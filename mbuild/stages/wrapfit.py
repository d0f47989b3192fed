"""Native muscle wrapping in MuJoCo: OpenSim's wrap objects as wrapping geoms with side sites.

The OpenSim back end writes wrap objects as the IR holds them (`io/osim.py`: each body's
WrapObjectSet, each muscle's PathWrapSet). MuJoCo fixes in the model what OpenSim decides at run
time, so this module decides, per wrapped muscle, its spatial tendon:

- **segment**: the path segment OpenSim's own wrapped path puts the wrap on (its PathWrap range
  limits the candidates), by majority over sweeps of the muscle's coordinates; then whichever
  segment gives MuJoCo moment arms closest to OpenSim's. A wrap OpenSim never engages may be left
  out if that fits better (reported).
- **two wraps on one segment**: MuJoCo needs a site between any two geoms; one is placed where
  OpenSim's path runs between them (mean over the poses where both engage) on either wrap's body,
  whichever fits better, and fitted.
- **side site** from the OpenSim quadrant: `-y` puts a site on the object's -y side, three radii
  out; MuJoCo then wraps on that side (also when the straight line passes the other side, as the
  quadrant forces in OpenSim). A side site inside a sphere or cylinder would force MuJoCo's
  "inside" wrap instead, so it is always outside. Quadrant `all`: no side site (MuJoCo wraps only
  when the straight segment cuts the surface, on the shorter side, as OpenSim does), or one on the
  side OpenSim's path passes, if that fits better.
- **shapes MuJoCo cannot wrap**: an ellipsoid becomes a cylinder along one of its two axes across
  the quadrant's, or a sphere, each touching the ellipsoid's pole toward the quadrant, its radius
  the semi-axis there or the ellipsoid's curvature radius there (for `all`: centred, radius the
  mean of the semi-axes across the axis, or their geometric mean), whichever fits best; the radius
  is then fitted with the pole held. A torus (the path threads its hole) becomes a site at its
  centre, where a path through a hole small against the muscle runs.

Fit: MuJoCo's moment arms (and, weighted lightly, lengths) against OpenSim's `computeMomentArm` over
21-pose sweeps of each unlocked coordinate the muscle spans, the others at zero (DoFs driven by
couplings follow their drivers), and at random combined poses of all of them against OpenSim's
-dL/dq by central differences (`wrap_poses.N_COMBINED`; each pair's combined rows weigh as its
sweep, with a bar of their own; reported per pair as `pairs_combined`). A candidate whose MuJoCo
length steps along dense lines between random combined poses where OpenSim's does not (MuJoCo going
the long way round a geom over a band of poses) is passed over for the next best
(`wrap_poses.Jumps`; `mujoco_step_m` per muscle). Bar per muscle x coordinate: RMS error <= max(5 %
of OpenSim's peak |moment arm|, 0.1 mm); the objective is soft-l1 in bars, so poses where OpenSim's
own path jumps (reported per pair: `opensim_jump_m`) do not dominate. MuJoCo uses a side site only
to pick between discrete solutions (no gradient), so side sites are chosen by search (quadrant
direction, turned by +-30 degrees, none for a sphere, and OpenSim's observed side); for muscles
still off the bar a least-squares fit then moves the approximated shapes' radii and the in-between
sites, and retries left-out wraps.

API:
    plan(model, reference=None) -> Plan   reference: an .osim with the IR's body frames, coordinate
                                          and muscle names (default: the IR through io/osim.export)
    plan_for(model) -> Plan               plan() if some muscle has wraps, else Plan() (empty)
    mirrored(w, name, body, frames)       a wrap object reflected onto the other side (as muscles are)
    mjcf.export(model, path, wrap_plan=None)   calls plan_for itself; pass a Plan to reuse one
    Plan.report                           per muscle the choices and per coordinate rms_m, bar_m,
                                          within; Plan.report["summary"] the counts
A model whose muscles have no wraps gets Plan() and exports byte-identically to before.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from mbuild.backends import mjcf, osim
from mbuild.backends.mjcf import site_name
from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import BAR_FLOOR, BAR_FRACTION, sample_poses, span, zero_pose_frames
from mbuild.core.model import Model, Muscle, PathWrap, WrapObject
from mbuild.core.wrapplan import Geom, Plan, Site, Tendon
from mbuild.engines import mujoco as mj
from mbuild.engines.opensim import Reference
from mbuild.stages import wrap_poses as poses

SIDE_DISTANCE = 3.0  # side sites this many radii from the centre: outside even after the radius fit
RADIUS_BOUNDS = (0.5, 2.0)  # fitted radius of an approximated shape, times its initial one
LENGTH_WEIGHT = 0.3  # lengths count less than moment arms: 2 % of l_mt weighs as 0.3 bar
ROBUST_SCALE = 0.3  # residuals beyond about one bar per pose count linearly (soft l1)
MAX_NFEV = 30  # least-squares iterations per fit (each costs a Jacobian by finite differences)
MAX_TRIES = 16  # candidates of one muscle checked along the lines, best first, before the least step is kept


def plan_for(model: Model, **kw) -> Plan:
    return plan(model, **kw) if any(m.wraps for m in model.muscles.values()) else Plan()


def mirrored(w: WrapObject, name: str, body: str, frames: dict | None = None) -> WrapObject:
    """Wrap object `w` reflected in the sagittal plane x = 0, as `stages.muscles.mirror` reflects a
    muscle's points: in the body frame onto the paired bone `body`, or (a midline bone, `body` ==
    w.body) in the model frame at the zero pose (`frames` from `zero_pose_frames`). The reflected
    frame is made a rotation again by turning its x axis round, so an x quadrant changes sign."""
    M = np.diag([-1.0, 1.0, 1.0])
    p, R = np.asarray(w.position, float), np.asarray(w.rotation, float)
    if body == w.body:
        Rb, pb = frames[body]
        p, R = Rb.T @ (M @ (Rb @ p + pb) - pb), Rb.T @ M @ Rb @ R @ M
    else:
        p, R = M @ p, M @ R @ M
    q = (w.quadrant or "all").strip()
    if q.lstrip("+-").lower() == "x":
        q = "x" if q.startswith("-") else "-x"
    return WrapObject(name, body, w.kind, p, R, q, np.array(w.dimensions, float))


# ----------------------------------------------------------------------------------------------------
# shapes and sides


@dataclass
class Shape:
    kind: str  # sphere | cylinder | site
    pos: np.ndarray
    rot: np.ndarray  # cylinder axis: third column
    radius: float
    half_length: float
    exact: bool
    note: str
    # an approximated shape keeps the ellipsoid's surface point toward the quadrant (`pole`) while its
    # radius is fitted: centre = pole - radius * direction
    pole: np.ndarray | None = None
    direction: np.ndarray | None = None

    def centre(self, radius: float) -> np.ndarray:
        return self.pos if self.pole is None else self.pole - radius * self.direction


def quadrant_axis(q: str) -> tuple[int, int] | None:
    """OpenSim's quadrant ('x', '+x', '-y', 'all') as (axis index, sign), None for all."""
    q = (q or "all").strip().lower()
    if q in ("all", ""):
        return None
    return "xyz".index(q.lstrip("+-")), (-1 if q.startswith("-") else 1)


def shapes(w: WrapObject) -> list[Shape]:
    """MuJoCo stand-ins for wrap object `w`, body frame; exact for spheres and cylinders."""
    d = np.ravel(w.dimensions).astype(float)
    pos, rot = np.asarray(w.position, float), np.asarray(w.rotation, float)
    try:
        q = quadrant_axis(w.quadrant)
    except ValueError:
        raise MbuildError(f"quadrant {w.quadrant!r} is not supported (all, x, +x, -x, y, +y, -y, z, +z, -z)",
                          key=f"{w.kind} {w.name}") from None
    if not (np.all(np.isfinite(d)) and np.all(d > 0)):
        raise MbuildError(f"sizes {d.tolist()} must be positive", key=f"{w.kind} {w.name}")
    if w.kind == "WrapSphere":
        return [Shape("sphere", pos, rot, d[0], 0.0, True, "sphere")]
    if w.kind == "WrapCylinder":
        return [Shape("cylinder", pos, rot, d[0], d[1] / 2, True, "cylinder")]
    if w.kind == "WrapTorus":
        return [Shape("site", pos, rot, 0.0, 0.0, False, "torus as a site at its centre (the path threads its hole)")]
    if w.kind != "WrapEllipsoid":
        raise MbuildError(f"wrap object kind {w.kind} is not supported (WrapSphere, WrapCylinder, "
                          "WrapEllipsoid, WrapTorus)", key=f"{w.kind} {w.name}")
    out = []
    pole = direction = None
    if q is not None:
        direction = rot[:, q[0]] * q[1]
        pole = pos + d[q[0]] * direction
    for c in range(3):
        if q is not None and c == q[0]:
            continue
        others = [k for k in range(3) if k != c]
        P = np.eye(3)[:, [others[0], others[1], c]]
        if np.linalg.det(P) < 0:
            P[:, 0] *= -1
        if q is None:
            r = float(np.mean(d[others]))
            out.append(Shape("cylinder", pos, rot @ P, r, d[c], False,
                             f"ellipsoid as a cylinder along its {'xyz'[c]} axis, radius {r:.3g} m"))
            continue
        j = next(k for k in others if k != q[0])
        # the semi-axis toward the quadrant, or the ellipsoid's curvature radius at that pole in the
        # plane the path wraps in (a_j^2 / a_q): both touch the ellipsoid's pole
        for r, how in ((d[q[0]], "semi-axis"), (d[j] ** 2 / d[q[0]], "curvature at the pole")):
            out.append(Shape("cylinder", pole - r * direction, rot @ P, float(r), d[c], False,
                             f"ellipsoid as a cylinder along its {'xyz'[c]} axis, radius {r:.3g} m ({how})",
                             pole, direction))
    if q is None:
        r = float(np.exp(np.mean(np.log(d))))
        out.append(Shape("sphere", pos, rot, r, 0.0, False, f"ellipsoid as a sphere, radius {r:.3g} m"))
        return out
    a, b = [d[k] for k in range(3) if k != q[0]]
    # the geometric mean of the two principal curvature radii at the pole: a b / a_q
    for r, how in ((d[q[0]], "semi-axis"), (a * b / d[q[0]], "mean curvature at the pole")):
        out.append(Shape("sphere", pole - r * direction, rot, float(r), 0.0, False,
                         f"ellipsoid as a sphere, radius {r:.3g} m ({how})", pole, direction))
    return out


def _turn(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).apply(v)


def sides(w: WrapObject, s: Shape, observed: np.ndarray | None) -> list[tuple[np.ndarray | None, str]]:
    """Side-site directions (body frame, unit) to try for shape `s`, with labels; None: no side site."""
    if s.kind == "site":
        return [(None, "none")]
    q = quadrant_axis(w.quadrant)
    out: list[tuple[np.ndarray | None, str]] = []
    axis = s.rot[:, 2]
    if q is not None:
        base = np.asarray(w.rotation, float)[:, q[0]] * q[1]
        if s.kind == "cylinder" and abs(base @ axis) > 0.9:
            out.append((None, "none (quadrant along the axis)"))
        else:
            if s.kind == "cylinder":
                base = base - (base @ axis) * axis
                base /= np.linalg.norm(base)
                turns = [axis]
            else:
                rot = np.asarray(w.rotation, float)
                turns = [rot[:, (q[0] + 1) % 3], rot[:, (q[0] + 2) % 3]]
            out.append((base, f"quadrant {w.quadrant}"))
            for t in turns:
                for a in (-30.0, 30.0):
                    out.append((_turn(base, t, math.radians(a)), f"quadrant {w.quadrant} turned {a:+.0f} deg"))
    else:
        out.append((None, "none (quadrant all)"))
    if q is not None and s.kind == "sphere":
        # no side site: MuJoCo wraps the shorter way, and only where the straight path cuts the
        # sphere. A side site decides the side by the wrapping plane through the path's ends and the
        # centre, which turns over where the path passes near the centre (`wrap_poses.Jumps`)
        out.append((None, "none (the shorter way)"))
    if observed is not None and np.linalg.norm(observed) > 0:
        v = observed / np.linalg.norm(observed)
        if s.kind == "cylinder":
            v = v - (v @ axis) * axis
        if np.linalg.norm(v) > 1e-6:
            out.append((v / np.linalg.norm(v), "side OpenSim's path passes"))
    return out


# ----------------------------------------------------------------------------------------------------
# the OpenSim reference


# ----------------------------------------------------------------------------------------------------
# MuJoCo trials


def _base(model: Model, tmp: Path):
    """The model's MJCF with polyline tendons, as an MjSpec stripped to what path evaluation needs
    (`engines.mujoco.path_spec`)."""
    path = tmp / "base.xml"
    if model.mujoco_fpmax is None:  # what the MJCF writer needs (the pipeline's late passes set it too)
        model.mujoco_fpmax = mj.fitted_fpmax()
    mjcf.export(model, path, wrap_plan=Plan())
    return mj.path_spec(path.read_text())


class Trial:
    """One MuJoCo model holding many candidate tendons: compile once, evaluate all at once."""

    def __init__(self, base, model: Model):
        self.base, self.model = base, model
        self.geoms: dict[str, Geom] = {}
        self.sites: dict[str, Site] = {}
        self.tendons: dict[str, list] = {}

    def compile(self):
        self.mj, self.data = mj.trial_model(self.base, self.model.root, self.geoms.values(), self.sites.values(),
                                            self.tendons, int(mjcf.GEOM_GROUP))
        self._index = {}  # tendon names -> (ids, Jacobian indices), for `run`
        jid = [mj.object_id(self.mj, "joint", n) for n in self.model.dof_names()]
        # a DoF the writer made no joint of (every DoF of its joint held: the body is fixed) stays put
        self.present = np.array([j >= 0 for j in jid], bool)
        self.qadr = self.mj.jnt_qposadr[[j for j in jid if j >= 0]]
        self.vadr = [int(self.mj.jnt_dofadr[j]) if j >= 0 else -1 for j in jid]
        return self

    def id(self, kind: str, name: str) -> int:
        return mj.object_id(self.mj, kind, name)

    def run(self, Q: np.ndarray, tags: np.ndarray | None, tendons: list[str], chain=False):
        """Lengths (P, T) and moment arms about each row's DoF `tags` (P, T): -dl/dq. `chain`: the
        rows' `_coupling_weights`, if already known (False: computed here). The fit calls this
        thousands of times on the same tendons: their ids and Jacobian indices are kept."""
        if chain is False:
            chain = _coupling_weights(self.model, Q, tags) if tags is not None else None
        m, d = self.mj, self.data
        tid, where = self._indexed(tendons)
        L = np.empty((len(Q), len(tid)))
        MA = np.zeros((len(Q), len(tid)))
        Qp = Q[:, self.present]
        J = np.zeros(d.ten_J.size + 1)  # ten_J and, after it, the zero an absent entry points at
        d.qpos[:] = m.qpos0
        for r in range(len(Q)):
            d.qpos[self.qadr] = Qp[r]
            mj.tendon_kinematics(m, d)
            L[r] = d.ten_length[tid]
            if tags is not None:
                J[:-1] = d.ten_J
                MA[r] = -J[where[:, tags[r]]] if chain is None else -(J[where] @ chain[r])
        return L, MA

    def run_many(self, Q: np.ndarray, tags: np.ndarray | None, jobs: dict) -> dict:
        """{key: (L, MA)} as `run` gives them for each job {key: (rows of Q, tendon names, chain)}, in
        one pass over the rows the jobs need: a pose's kinematics and tendons are computed once for
        every job at it (all the trial's tendons are computed at every pose anyway)."""
        m, d = self.mj, self.data
        out, at = {}, {}
        for key, (rows, tendons, chain) in jobs.items():
            tid, where = self._indexed(tendons)
            L = np.empty((len(rows), len(tid)))
            MA = np.zeros((len(rows), len(tid)))
            out[key] = (L, MA)
            for k, r in enumerate(rows):
                at.setdefault(int(r), []).append((k, tid, where, chain, L, MA))
        J = np.zeros(d.ten_J.size + 1)  # ten_J and, after it, the zero an absent entry points at
        d.qpos[:] = m.qpos0
        for r in sorted(at):
            d.qpos[self.qadr] = Q[r][self.present]
            # what tendon lengths and Jacobians need, and no more (no collisions, no mass matrix)
            mj.tendon_kinematics(m, d)
            if tags is not None:
                J[:-1] = d.ten_J
            for k, tid, where, chain, L, MA in at[r]:
                L[k] = d.ten_length[tid]
                if tags is not None:
                    MA[k] = -J[where[:, tags[r]]] if chain is None else -(J[where] @ chain[k])
        return out

    def _indexed(self, tendons: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """The tendons' ids and `_jacobian_index`, kept per tendon list for the trial's life."""
        names = tuple(tendons)
        if names not in self._index:
            tid = np.array([self.id("tendon", n) for n in names])
            self._index[names] = (tid, self._jacobian_index(tid))
        return self._index[names]

    def _jacobian_index(self, tid: np.ndarray) -> np.ndarray:
        """Where dl/dq of each tendon about each IR DoF sits in MuJoCo's sparse ten_J (a row's
        nonzeros at ten_J_rowadr, columns in ten_J_colind: fixed by the model), or at the zero
        appended after it."""
        m = self.mj
        nnz = self.data.ten_J.size
        out = np.full((len(tid), len(self.vadr)), nnz, dtype=int)
        for k, t in enumerate(tid):
            if hasattr(m, "ten_J_rowadr"):
                a, n = int(m.ten_J_rowadr[t]), int(m.ten_J_rownnz[t])
                cols = {int(c): a + i for i, c in enumerate(m.ten_J_colind[a:a + n])}
            else:
                cols = {c: t * m.nv + c for c in range(m.nv)}
            for j, v in enumerate(self.vadr):
                out[k, j] = cols.get(int(v), nnz)
        return out


def _coupling_weights(model: Model, Q: np.ndarray, tags: np.ndarray) -> np.ndarray | None:
    """d q / d q_tag for every DoF at every row (P, D), where some DoFs follow others (a model's
    `couplings`): a moment arm about a driver counts the DoFs it drives. None without couplings."""
    if not getattr(model, "couplings", None):
        return None
    h = 1e-6
    rows = np.arange(len(Q))
    up, down = np.array(Q, float), np.array(Q, float)
    up[rows, tags] += h
    down[rows, tags] -= h
    return (model.apply_couplings(up) - model.apply_couplings(down)) / (2 * h)


# ----------------------------------------------------------------------------------------------------
# the plan


@dataclass
class Choice:
    wrap: str
    segment: int
    shape: int
    side: int
    order: float
    omit: bool = False
    # after another wrap on the same segment: the site between them rides on this wrap's body
    # (else on the other's)
    via_here: bool = False


class _Muscle:
    """One wrapped muscle's candidates, reference and current choice."""

    def __init__(self, model: Model, m: Muscle, rows, tags, ref, frames, Q, combined):
        self.m, self.model = m, model
        # a pose where OpenSim's own path has no length (its wrap solver fails there: MoBL-ARMS's
        # FDSR and EIP at wrist deviations of many radians, the coordinate's stated range) is no
        # reference: left out, as a NaN there would leave the fit nothing finite to minimise
        ok = np.isfinite(ref["L"]) & np.isfinite(ref["MA"])
        if not ok.all():
            rows, combined = rows[ok], combined[ok]
            ref = {"L": ref["L"][ok], "MA": ref["MA"][ok],
                   "events": [e for e, keep in zip(ref["events"], ok) if keep]}
        self.rows, self.tags = rows, tags[rows]
        self.combined = combined  # per row: a combined pose (else a sweep's)
        # d q / d q_tag at the rows, the same for every trial: computed once
        self.chain = _coupling_weights(model, Q[rows], self.tags)
        self.ref_L, self.ref_MA = ref["L"], ref["MA"]
        self.dofs = sorted(set(self.tags.tolist()))
        # per (DoF, combined) group of rows its bar, from OpenSim's peak there
        self.bars = {}
        for t in self.dofs:
            for c in (False, True):
                sel = (self.tags == t) & (self.combined == c)
                peak = float(np.max(np.abs(self.ref_MA[sel]))) if sel.any() else 0.0
                self.bars[(t, c)] = max(BAR_FRACTION * peak, BAR_FLOOR)
        self.L_scale = 0.02 * float(np.mean(np.abs(self.ref_L)))
        self.jumps = self._jumps(Q)
        n = len(m.waypoints)
        counts, orders, observed, between = {}, {}, {}, {}
        for rec in ref["events"]:
            for it in rec:
                counts.setdefault(it["wrap"], {}).setdefault(it["segment"], 0)
                counts[it["wrap"]][it["segment"]] += 1
                orders.setdefault(it["wrap"], []).append(it["order"])
                w = model.wrap_objects[it["wrap"]]
                observed.setdefault(it["wrap"], []).append(it["mid"] - np.asarray(w.position))
                if "between" in it:
                    between.setdefault((it["between"][0], it["wrap"]), []).append(it["between"][1:])
        self.engaged = {w: sum(c.values()) for w, c in counts.items()}
        # (in the first wrap's body frame, in the second's)
        self.between = {k: tuple(np.mean([x[i] for x in v], axis=0) for i in range(2)) for k, v in between.items()}
        self.frames = frames
        self.shapes, self.sides, self.segments = {}, {}, {}
        choices = []
        for k, wname in enumerate(dict.fromkeys(m.wraps)):
            w = model.wrap_objects[wname]
            obs = np.mean(observed[wname], axis=0) if wname in observed else None
            self.shapes[wname] = shapes(w)
            self.sides[wname] = [sides(w, s, obs) for s in self.shapes[wname]]
            pw = m.path_wraps.get(wname, PathWrap())
            lo, hi = (1, n) if pw.range[0] < 1 or pw.range[1] < 1 else (max(1, pw.range[0]), min(n, pw.range[1]))
            segs = list(range(lo - 1, max(lo, hi - 1)))
            self.segments[wname] = segs or [0]
            if wname in counts:
                seg = max(counts[wname], key=lambda s: (counts[wname][s], -s))
                order = float(np.mean(orders[wname]))
            else:
                seg = self._closest_segment(w, self.segments[wname])
                order = 1e3 + k
            choices.append(Choice(wname, seg, 0, 0, order))
        self.choices = choices

    def _closest_segment(self, w: WrapObject, segs: list[int]) -> int:
        """The segment passing closest to the wrap object's centre at the zero pose."""
        def world(body, p):
            R, t = self.frames[body]
            return R @ p + t

        c = world(w.body, np.asarray(w.position))
        best, arg = np.inf, segs[0]
        for s in segs:
            a = world(self.m.waypoints[s].body, self.m.waypoints[s].point)
            b = world(self.m.waypoints[s + 1].body, self.m.waypoints[s + 1].point)
            u = np.clip((c - a) @ (b - a) / max((b - a) @ (b - a), 1e-30), 0, 1)
            dist = np.linalg.norm(a + u * (b - a) - c)
            if dist < best:
                best, arg = dist, s
        return arg

    def alternatives(self, i: int) -> list[list[Choice]]:
        cur = self.choices[i]
        out = [self.choices]
        for seg in self.segments[cur.wrap]:
            for si in range(len(self.shapes[cur.wrap])):
                for di in range(len(self.sides[cur.wrap][si])):
                    for here in (False, True):
                        c = replace(cur, segment=seg, shape=si, side=di, omit=False, via_here=here)
                        if c != cur and (not here or self._follows(c)):
                            out.append(self.choices[:i] + [c] + self.choices[i + 1:])
        out.append(self.choices[:i] + [replace(cur, omit=True)] + self.choices[i + 1:])
        return out

    def _follows(self, c: Choice) -> bool:
        """Whether some other kept wrap comes before `c` on its segment (so a site separates them)."""
        return any(o.wrap != c.wrap and not o.omit and o.segment == c.segment and o.order < c.order
                   for o in self.choices)

    def path(self, choices: list[Choice], tag: str, own: bool = False):
        """(tendon path, geoms, sites) for `choices`; names carry `tag` where they are per candidate.
        With `own`, every geom and in-between site is this muscle's (to be fitted)."""
        m = self.m
        geoms, sites, path = {}, {}, []
        for k in range(len(m.waypoints)):
            path.append(("site", site_name(m.name, k)))
            if k == len(m.waypoints) - 1:
                break
            placed = sorted([c for c in choices if c.segment == k and not c.omit], key=lambda c: c.order)
            prev = None
            for c in placed:
                w = self.model.wrap_objects[c.wrap]
                s = self.shapes[c.wrap][c.shape]
                if prev is not None:
                    vname = f"{m.name}_{tag}_via_{prev.wrap}_{c.wrap}"
                    host = c if c.via_here else prev
                    sites[vname] = Site(vname, self.model.wrap_objects[host.wrap].body, self._between(prev, c))
                    path.append(("site", vname))
                if s.kind == "site":
                    sname = f"{m.name}_{tag}_{c.wrap}" if own else f"{c.wrap}~s{c.shape}"
                    sites[sname] = Site(sname, w.body, s.pos)
                    path.append(("site", sname))
                    prev = None  # a site already separates what follows
                    continue
                gname = f"{c.wrap}~s{c.shape}~{m.name}~{tag}" if own else f"{c.wrap}~s{c.shape}"
                geoms[gname] = Geom(gname, w.body, s.kind, s.pos, s.rot, s.radius, max(s.half_length, 1e-4))
                direction = self.sides[c.wrap][c.shape][c.side][0]
                side = None
                if direction is not None:
                    side = f"{c.wrap}~s{c.shape}~d{c.side}" + (f"~{m.name}~{tag}" if own else "")
                    sites[side] = Site(side, w.body, s.pos + direction * SIDE_DISTANCE * s.radius)
                path.append(("geom", gname, side))
                prev = c
        return path, geoms, sites

    def _between(self, a: Choice, b: Choice) -> np.ndarray:
        """Where OpenSim's path runs between wraps a and b (in the host's body frame: a's, or b's if
        b.via_here); else between the two surfaces, at the zero pose."""
        if (a.wrap, b.wrap) in self.between:
            return self.between[(a.wrap, b.wrap)][1 if b.via_here else 0]
        if b.via_here:
            return self._between(replace(b, via_here=False), replace(a, via_here=False))
        wa, wb = self.model.wrap_objects[a.wrap], self.model.wrap_objects[b.wrap]
        Ra, ta = self.frames[wa.body]
        Rb, tb = self.frames[wb.body]
        cb = Ra.T @ (Rb @ np.asarray(wb.position) + tb - ta)
        ca = np.asarray(wa.position)
        ra, rb = self.shapes[a.wrap][a.shape].radius, self.shapes[b.wrap][b.shape].radius
        u = (cb - ca) / max(np.linalg.norm(cb - ca), 1e-12)
        gap = np.linalg.norm(cb - ca) - ra - rb
        return ca + u * (ra + max(gap, 0.0) / 2 + (0.0 if gap > 0 else 1.2 * max(ra, rb)))

    def residual(self, L: np.ndarray, MA: np.ndarray) -> np.ndarray:
        parts = []
        for t in self.dofs:
            for c, w in ((False, 1.0), (True, math.sqrt(poses.COMBINED_WEIGHT))):
                sel = (self.tags == t) & (self.combined == c)
                if sel.any():
                    parts.append(w * (MA[sel] - self.ref_MA[sel]) / self.bars[(t, c)] / math.sqrt(sel.sum()))
        parts.append(LENGTH_WEIGHT * (L - self.ref_L) / self.L_scale / math.sqrt(len(L)))
        return np.concatenate(parts)

    def pairs(self, L: np.ndarray, MA: np.ndarray, dof_names: list[str], combined: bool = False) -> dict:
        """Per DoF the sweep's (or with `combined`, the combined poses') RMS against its bar."""
        out = {}
        for t in self.dofs:
            sel = (self.tags == t) & (self.combined == combined)
            if not sel.any():
                continue
            rms = float(np.sqrt(np.mean((MA[sel] - self.ref_MA[sel]) ** 2)))
            bar = self.bars[(t, combined)]
            out[dof_names[t]] = {"rms_m": rms, "bar_m": bar, "peak_m": float(np.max(np.abs(self.ref_MA[sel]))),
                                 "within": bool(rms <= bar),
                                 "max_length_error_m": float(np.max(np.abs(L[sel] - self.ref_L[sel])))}
            if not combined:
                out[dof_names[t]]["opensim_jump_m"] = self.jumps.get(t, 0.0)
        return out

    def within(self, L: np.ndarray, MA: np.ndarray) -> bool:
        """Every pair within its bar, on its sweep and at the combined poses."""
        names = [str(k) for k in range(max(self.dofs) + 1)]
        return all(v["within"] for c in (False, True) for v in self.pairs(L, MA, names, c).values())

    def _jumps(self, Q: np.ndarray) -> dict[int, float]:
        """Per swept DoF, how far OpenSim's l_mt steps from the integral of its own moment arm
        (trapezoid between sweep poses): a wrapped path that jumps (a wrap engaging or switching
        side at once) has no moment arm there for any smooth path to match."""
        out = {}
        for t in self.dofs:
            sel = np.flatnonzero((self.tags == t) & ~self.combined)
            q = Q[self.rows[sel], t]
            dL = np.diff(self.ref_L[sel])
            pred = -0.5 * (self.ref_MA[sel][1:] + self.ref_MA[sel][:-1]) * np.diff(q)
            out[t] = float(np.max(np.abs(dL - pred))) if len(dL) else 0.0
        return out


def plan(model: Model, reference: Path | None = None, n: int = 21, fit: bool = True, passes: int = 2,
         say=lambda s: None) -> Plan:
    """Decide every wrapped muscle's MuJoCo tendon (see the module's docstring)."""
    muscles = [m for m in model.muscles.values() if m.wraps]
    if not muscles:
        return Plan()
    missing = sorted({w for m in muscles for w in m.wraps if w not in model.wrap_objects})
    if missing:
        raise MbuildError(f"muscles wrap over undefined wrap objects: {', '.join(missing)}")
    Qs, ts, rs = poses.sweeps(model, muscles, n)
    Qc, tc, rc, down, up, apart, pose_of = poses.combined(model, muscles, poses.N_COMBINED, poses.COMBINED_SEED)
    names = model.dof_names()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if reference is None:
            reference = tmp / "reference.osim"
            osim.export(model, reference)
        say(f"wrapping: OpenSim's reference for {len(muscles)} muscles at {len(Qs)} sweep and {len(Qc)} combined poses")
        opensim = Reference(reference, model)
        ref = opensim.measure(muscles, Qs, ts, rs)
        Ld, Lu = (opensim.lengths(muscles, x, rc) for x in (down, up))
        # the length at a pose, once per pose (its first row)
        first = np.flatnonzero(np.r_[True, np.diff(pose_of) != 0])
        at = {k: np.unique(pose_of[rc[k]]) for k in rc}
        Lp = opensim.lengths(muscles, Qc[first], at)
        Lc = {k: Lp[k][np.searchsorted(at[k], pose_of[rc[k]])] for k in rc}
        base = _base(model, tmp)
    # one table of poses: the sweeps', then the combined ones
    Q, tags = np.vstack([Qs, Qc]), np.r_[ts, tc]
    combined = np.r_[np.zeros(len(Qs), bool), np.ones(len(Qc), bool)]
    rows = {}
    for m in muscles:
        k = m.name
        rows[k] = np.r_[rs[k], len(Qs) + rc[k]]
        ref[k] = {"L": np.r_[ref[k]["L"], Lc[k]], "MA": np.r_[ref[k]["MA"], -(Lu[k] - Ld[k]) / apart[rc[k]]],
                  "events": ref[k]["events"] + [[] for _ in rc[k]]}
    jumps = poses.Jumps(poses.lines(model, muscles, poses.N_LINES, poses.N_ALONG, poses.LINES_SEED), opensim, {m.name: m for m in muscles})
    frames = zero_pose_frames(model)
    ms = {m.name: _Muscle(model, m, rows[m.name], tags, ref[m.name], frames, Q, combined[rows[m.name]])
          for m in muscles}

    def score(trial, keyed):
        """Objective of every (muscle, candidate) in `keyed`: {muscle: [tendon names]}."""
        trial.compile()
        got = trial.run_many(Q, tags, {mname: (ms[mname].rows, tnames, ms[mname].chain)
                                       for mname, tnames in keyed.items()})
        return {mname: [objective(ms[mname].residual(L[:, k], MA[:, k])) for k in range(L.shape[1])]
                for mname, (L, MA) in got.items()}

    def pick(trial, keyed, scores):
        """Per muscle the candidate to keep: the best-scoring whose MuJoCo length does not step where
        OpenSim's does not (`wrap_poses.Jumps`), checked best first in a model of those alone (MuJoCo computes
        every tendon of a model at every pose); if none of MAX_TRIES does, the least step. Returns
        {muscle: (index, its step, whether the current candidate 0 was found to step)}."""
        order = {mn: sorted(range(len(sc)), key=lambda k: (sc[k], k)) for mn, sc in scores.items()}
        tried = {mn: [] for mn in scores}
        out, todo = {}, set(scores)
        for attempt in range(MAX_TRIES):
            if not todo:
                break
            check = Trial(base, model)
            names_ = {}
            for mn in todo:
                k = order[mn][attempt] if attempt < len(order[mn]) else None
                if k is None:
                    continue
                tname = keyed[mn][k]
                check.tendons[tname] = trial.tendons[tname]
                for item in trial.tendons[tname]:
                    if item[0] == "site" and item[1] in trial.sites:
                        check.sites[item[1]] = trial.sites[item[1]]
                    elif item[0] == "geom":
                        check.geoms[item[1]] = trial.geoms[item[1]]
                        if item[2]:
                            check.sites[item[2]] = trial.sites[item[2]]
                names_[mn] = (k, tname)
            if not names_:
                break
            steps = jumps.worst(check.compile(), {mn: [t] for mn, (_, t) in names_.items()})
            for mn, (k, _) in names_.items():
                tried[mn].append((steps[mn][0], k))
                if steps[mn][0] == 0.0:
                    todo.discard(mn)
        for mn in scores:
            step, k = min(tried[mn], key=lambda x: (x[0], scores[mn][x[1]])) if tried[mn] else (0.0, order[mn][0])
            out[mn] = (k, step, any(kk == 0 and st > 0 for st, kk in tried[mn]))
        return out

    most = max(len(mm.choices) for mm in ms.values())
    for p in range(passes):
        changed = False
        for i in range(most):
            trial, keyed, cands = Trial(base, model), {}, {}
            for mname, mm in ms.items():
                if i >= len(mm.choices):
                    continue
                cands[mname] = mm.alternatives(i)
                keyed[mname] = []
                for k, ch in enumerate(cands[mname]):
                    tname = f"{mname}~c{k}"
                    path, geoms, sites = mm.path(ch, f"c{k}")
                    trial.geoms.update(geoms)
                    trial.sites.update(sites)
                    trial.tendons[tname] = path
                    keyed[mname].append(tname)
            if not keyed:
                continue
            scores = score(trial, keyed)
            for mname, (best, step, current_steps) in pick(trial, keyed, scores).items():
                sc = scores[mname]
                if best != 0 and (current_steps or sc[best] < sc[0] * (1 - 1e-9)):
                    ms[mname].choices = cands[mname][best]
                    changed = True
            say(f"wrapping: pass {p + 1}, wrap {i + 1}/{most}: {sum(len(v) for v in keyed.values())} candidates")
        if not changed:
            break

    # the fit, for muscles still off the bar: the chosen configuration and, each in turn, every
    # left-out wrap OpenSim engages put back in each of its shapes, fitted (`_fit`); the best is kept.
    # Each such muscle gets a MuJoCo model of its own: the fit evaluates it thousands of times
    def candidates(trial, mname, configs):
        for k, choices in enumerate(configs):
            path, geoms, sites = ms[mname].path(choices, f"f{k}", own=True)
            trial.geoms.update(geoms)
            trial.sites.update(sites)
            trial.tendons[f"{mname}~f{k}"] = path
        return trial

    shared = Trial(base, model)
    for mname, mm in ms.items():
        candidates(shared, mname, [mm.choices])
    shared.compile()
    trial_of = {mname: shared for mname in ms}
    fitted, chosen = {}, {mname: "f0" for mname in ms}
    first = shared.run_many(Q, tags, {mname: (mm.rows, [f"{mname}~f0"], mm.chain) for mname, mm in ms.items()})
    for mname, mm in ms.items():
        L, MA = first[mname]
        if not fit or mm.within(L[:, 0], MA[:, 0]):
            continue
        say(f"wrapping: fitting {mname}")
        configs = [mm.choices]
        for i, c in enumerate(mm.choices):
            if c.omit and mm.engaged.get(c.wrap, 0):
                for si in range(len(mm.shapes[c.wrap])):
                    configs.append(mm.choices[:i] + [replace(c, omit=False, shape=si, side=0)] + mm.choices[i + 1:])
        trial = candidates(Trial(base, model), mname, configs).compile()
        best = None
        for k in range(len(configs)):
            r = _fit(trial, mm, mname, f"f{k}", Q, tags, jumps)
            if best is None or (r["mujoco_step_m"], r["objective_after"]) < (best[0]["mujoco_step_m"],
                                                                              best[0]["objective_after"]):
                best = (r, k)
        fitted[mname] = {**best[0], "configurations_tried": len(configs)}
        chosen[mname] = f"f{best[1]}"
        mm.choices = configs[best[1]]
        trial_of[mname] = trial
    say(f"wrapping: fitted {len(fitted)} muscles")

    # the plan, with final names, and its report
    out = Plan()
    summary = {"pairs": 0, "within": 0, "pairs_combined": 0, "within_combined": 0, "combined_poses": poses.N_COMBINED,
               "mujoco_steps": 0, "muscles": len(ms), "fitted": sorted(fitted)}
    last = shared.run_many(Q, tags, {mname: (mm.rows, [f"{mname}~f0"], mm.chain)
                                     for mname, mm in ms.items() if trial_of[mname] is shared})
    steps = jumps.worst(shared, {mname: [f"{mname}~f0"] for mname in ms if trial_of[mname] is shared})
    for mname, mm in ms.items():
        tname = f"{mname}~{chosen[mname]}"
        trial = trial_of[mname]
        L, MA = last[mname] if trial is shared else trial.run(Q[mm.rows], tags[mm.rows], [tname], mm.chain)
        pairs = mm.pairs(L[:, 0], MA[:, 0], names)
        pairs_combined = mm.pairs(L[:, 0], MA[:, 0], names, combined=True)
        step = steps[mname][0] if trial is shared else fitted[mname]["mujoco_step_m"]
        rename = {}
        tpath = []
        for item in trial.tendons[tname]:
            if item[0] == "site" and item[1] in trial.sites:
                rename.setdefault(item[1], f"{mname}_w{len(rename)}")
                s = trial.sites[item[1]]
                out.sites[rename[item[1]]] = Site(rename[item[1]], s.body, trial.mj.site_pos[trial.id("site", item[1])].copy())
                tpath.append(("site", rename[item[1]]))
            elif item[0] == "site":
                tpath.append(item)
            else:
                g = trial.geoms[item[1]]
                wrap, shape = item[1].split("~")[0], int(item[1].split("~")[1][1:])
                gid = trial.id("geom", item[1])
                # an exact shape is shared by the muscles that wrap over it, unless a fit resized it
                exact = mm.shapes[wrap][shape].exact and math.isclose(
                    float(trial.mj.geom_size[gid][0]), mm.shapes[wrap][shape].radius, rel_tol=1e-9)
                gname = wrap if exact else f"{wrap}_{mname}"
                out.geoms[gname] = replace(g, name=gname, radius=float(trial.mj.geom_size[gid][0]),
                                           pos=trial.mj.geom_pos[gid].copy())
                side = None
                if item[2]:
                    side = f"{mname}_{wrap}_side"
                    s = trial.sites[item[2]]
                    out.sites[side] = Site(side, s.body, trial.mj.site_pos[trial.id("site", item[2])].copy())
                tpath.append(("geom", gname, side))
        Ps = sample_poses(model, span(model, mm.m), n_random=128)
        Lr, _ = trial.run(Ps, None, [tname])
        out.tendons[mname] = Tendon(tpath, (float(Lr.min()), float(Lr.max())))
        choices = []
        for c in mm.choices:
            s = mm.shapes[c.wrap][c.shape]
            choices.append({"wrap": c.wrap, "segment": c.segment, "omitted": c.omit, "shape": s.note,
                            "side": mm.sides[c.wrap][c.shape][c.side][1], "engaged_poses": mm.engaged.get(c.wrap, 0)})
        out.report[mname] = {"choices": choices, "pairs": pairs, "pairs_combined": pairs_combined,
                             "mujoco_step_m": step, "fit": fitted.get(mname)}
        summary["mujoco_steps"] += step > 0
        summary["pairs"] += len(pairs)
        summary["within"] += sum(v["within"] for v in pairs.values())
        summary["pairs_combined"] += len(pairs_combined)
        summary["within_combined"] += sum(v["within"] for v in pairs_combined.values())
    worst = sorted(((v["rms_m"] / v["bar_m"], m, d) for m, r in out.report.items() for d, v in r["pairs"].items()),
                   reverse=True)
    summary["worst"] = [{"muscle": m, "dof": d, "rms_over_bar": x} for x, m, d in worst[:10]]
    out.report["summary"] = summary
    return out


def objective(res: np.ndarray) -> float:
    """Sum of soft-l1 costs (least_squares' loss): residuals are in bars / sqrt(poses), so a pose off
    by several bars (where OpenSim's own path jumps) counts linearly, not quadratically."""
    z = (res / ROBUST_SCALE) ** 2
    return float(np.sum(2 * (np.sqrt(1 + z) - 1)) * ROBUST_SCALE ** 2)


def _fit(trial: Trial, mm: _Muscle, mname: str, tag: str, Q, tags, jumps: poses.Jumps) -> dict:
    """Least squares over this muscle's shapes' radii (an approximated one keeping its pole, an exact
    one its centre; a side site follows) and its in-between and torus sites, in place in the trial
    model; kept only if it lowers the objective. The muscle then wraps over a copy of its own."""

    geoms, vias = [], []
    tname = f"{mname}~{tag}"
    for item in trial.tendons[tname]:
        if item[0] == "geom" and item[1].endswith(f"~{mname}~{tag}"):
            wrap, k = item[1].split("~")[0], int(item[1].split("~")[1][1:])
            side = trial.id("site", item[2]) if item[2] else None
            direction = None
            if item[2]:
                direction = mm.sides[wrap][k][int(item[2].split("~")[2][1:])][0]
            geoms.append((trial.id("geom", item[1]), mm.shapes[wrap][k], side, direction))
        elif item[0] == "site" and item[1].startswith(f"{mname}_{tag}_"):  # in-between and torus sites
            vias.append(trial.id("site", item[1]))
    if not geoms and not vias:
        L, MA = trial.run(Q[mm.rows], tags[mm.rows], [tname], mm.chain)
        obj = objective(mm.residual(L[:, 0], MA[:, 0]))
        return {"parameters": 0, "objective_before": obj, "objective_after": obj,
                "mujoco_step_m": jumps.worst(trial, {mname: [tname]})[mname][0],
                "note": "nothing to fit: exact shapes, side sites chosen by search"}
    m = trial.mj
    r0 = np.array([m.geom_size[g][0] for g, _, _, _ in geoms])
    p0 = np.array([m.site_pos[v].copy() for v in vias]).reshape(-1)
    unit = max(float(np.max(r0)) if len(r0) else 0.0, 1e-3) / 5  # in-between sites move in these steps
    Qm, tm = Q[mm.rows], tags[mm.rows]
    ng = len(geoms)
    # per approximated geom its log radius factor; then each in-between site moved in steps of `unit`

    def apply(x):
        for k, (g, shape, side, direction) in enumerate(geoms):
            r = r0[k] * math.exp(x[k])
            m.geom_size[g][0] = r
            m.geom_pos[g] = shape.centre(r)
            if side is not None:
                m.site_pos[side] = m.geom_pos[g] + direction * SIDE_DISTANCE * r
        if vias:
            m.site_pos[vias] = (p0 + unit * x[ng:]).reshape(-1, 3)

    def f(x):
        apply(x)
        L, MA = trial.run(Qm, tm, [tname], mm.chain)
        return mm.residual(L[:, 0], MA[:, 0])

    x0 = np.zeros(ng + len(p0))
    lo = np.r_[np.full(ng, math.log(RADIUS_BOUNDS[0])), np.full(len(p0), -10.0)]
    hi = np.r_[np.full(ng, math.log(RADIUS_BOUNDS[1])), np.full(len(p0), 10.0)]
    def step() -> float:  # MuJoCo's own length step along the lines, as the trial stands
        return jumps.worst(trial, {mname: [tname]})[mname][0]

    before = objective(f(x0))
    step_before = step()
    sol = least_squares(f, x0, bounds=(lo, hi), diff_step=1e-4, max_nfev=MAX_NFEV, loss="soft_l1",
                        f_scale=ROBUST_SCALE)
    after = objective(f(sol.x))
    step_after = step()
    # a fit that makes MuJoCo's path step where it did not is not kept, however well it fits
    if (step_after, after) >= (step_before, before):
        apply(x0)
        return {"parameters": len(x0), "objective_before": before, "objective_after": before, "kept": False,
                "mujoco_step_m": step_before}
    apply(sol.x)
    return {"parameters": len(x0), "objective_before": before, "objective_after": after, "kept": True,
            "mujoco_step_m": step_after,
            "radius_factors": [float(math.exp(v)) for v in sol.x[:ng]],
            "site_moves_m": [float(np.linalg.norm(unit * sol.x[ng + 3 * k: ng + 3 * k + 3])) for k in range(len(vias))]}
