"""A converted model proven against OpenSim: body frames at random poses, and every muscle's length
and moment arm over each coordinate that moves it.

Moment arm r = -dL/dq, OpenSim's sign (a muscle that shortens as q grows has r > 0). OpenSim's is
`Muscle.computeMomentArm`, which follows coupled coordinates through their constraints; MuJoCo's is
-ten_J . dqvel/dq, where dqvel/dq carries the chain rule through every `<equality joint>` polynomial
that moves with q (the coupled joints move in MuJoCo too).

The bar for a muscle x coordinate pair: RMS(r_mujoco - r_opensim) <= max(5 % of the pair's peak
|r_opensim|, 0.1 mm). Beside it, MyoConverter's own check (myoconverter/optimization/utils/
UtilsLengthOpt.py, getMomentArmDiff): a sample is off when |dr| > 1 mm AND |dr| / max(|r_opensim|,
1 mm) > 5 %; a pair passes when no sample is off."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core.kinematics import BAR_FLOOR, BAR_FRACTION
from mbuild.inputs.osim_forces import owned
from mbuild.stages import wrap_poses
from mbuild.validate.continuity import continuity_bounds, line_jumps
from mbuild.validate.twin import Twin, rotation_angle

# random combined poses: 8 left a pair's within-or-not to chance (Gait2354: 149/158 at 8 poses, 146 at
# 32, 145 at 64), and the poses cost little (OpenSim's lengths, two per coordinate and pose)
N_COMBINED = 32
# the continuity bound (validate.continuity) bisects along a line through each pose for every failing
# pair, most of the validation's time at 32 poses (24 of 27 s for Gait2354): its lines go through the
# first poses only, an estimate of the same mean square jump
N_BOUND_LINES = 8

BAR_RELATIVE, BAR_ABSOLUTE = BAR_FRACTION, BAR_FLOOR  # the one bar (core.kinematics), under this report's names
MYO_ABSOLUTE = 1e-3  # m, MyoConverter's
MYO_RELATIVE = 0.05
MYO_FLOOR = 1e-3  # m, MyoConverter's floor on the relative error's denominator
# a coordinate "moves" a muscle when OpenSim's moment arm reaches 1 micrometre somewhere in the
# range: below that the wrapping solver's noise and a moment arm that matters cannot be told apart
MOVES = 1e-6
LENGTH_CHANGES = 1e-10  # m: a length change above round-off
LENGTH_OFF = 1e-3  # m: a mean length difference worth naming as a cause
STEP = 1e-6  # rad or m: central differences of the MuJoCo pose mapping (polynomials, quaternions)


def compare(osim_path, mjcf_path, n_poses: int = 20, n_sweep: int = 21, seed: int = 0,
            conversion_time: float | None = None, notes: dict[str, str] | None = None,
            progress=None, n_combined: int = N_COMBINED, progress_combined=None) -> tuple[dict, dict]:
    """Compare `mjcf_path` with OpenSim's `osim_path`: (summary and tables as a dict, the same content
    as validation.json; the swept curves for the report's figures). `report.conversion` writes them."""
    twin = Twin(osim_path, mjcf_path)
    frames = compare_frames(twin, n_poses, seed)
    muscles = compare_muscles(twin, n_sweep, notes or {}, progress, frames["coupling"])
    result = summarise(twin, frames, muscles, conversion_time, n_poses, n_sweep, seed)
    combined = compare_combined(twin, muscles["pairs"], n_combined, seed, progress_combined)
    result["combined"] = combined
    result["counts"]["pairs_combined"] = len(combined["pairs"])
    result["counts"]["pairs_within_bar_combined"] = combined["pairs_within_bar"]
    result["counts"]["pairs_out_of_reach_combined"] = combined["pairs_out_of_reach"]
    return result, muscles["curves"]


# --- frames ---------------------------------------------------------------------------------------
def _finite_range(c) -> bool:
    """A coordinate with a range to sample (an unbounded or empty one stays at its default)."""
    return bool(np.isfinite(c.lower) and np.isfinite(c.upper) and c.upper > c.lower)


def sample_poses(twin: Twin, n: int, seed: int) -> list[dict[str, float]]:
    """`n` poses, each independent unlocked coordinate uniform in its range (the first pose is the
    default pose)."""
    rng = np.random.default_rng(seed)
    free = [c for c in twin.coords.values() if not c.locked and not c.dependent and _finite_range(c)]
    poses = [{}]
    for _ in range(max(n - 1, 0)):
        poses.append({c.name: float(rng.uniform(c.lower, c.upper)) for c in free})
    return poses[:n]


def compare_frames(twin: Twin, n_poses: int, seed: int) -> dict:
    import opensim

    names = [b.getName() for b in owned(opensim, twin.os, "Body")]  # BodySet's, then <components>
    present = [b for b in names if twin.body_id(b) >= 0]
    dp = {b: 0.0 for b in present}
    dR = {b: 0.0 for b in present}
    coupling = {}  # dependent MuJoCo joint named after an OpenSim coordinate -> max |q_mj - q_os|
    for values in sample_poses(twin, n_poses, seed):
        twin.pose(values)
        q = twin.qpos()
        twin.mj_pose(q)
        for b in present:
            p, R = twin.osim_body(b)
            i = twin.body_id(b)
            dp[b] = max(dp[b], float(np.linalg.norm(twin.md.xpos[i] - p)))
            dR[b] = max(dR[b], rotation_angle(R, twin.md.xmat[i].reshape(3, 3)))
        vals = twin.values()
        for j in twin.dep_order:
            name = twin.jname[j]
            if name in vals:
                err = abs(float(q[twin.mj.jnt_qposadr[j]]) - vals[name])
                coupling[name] = max(coupling.get(name, 0.0), err)
    return {"bodies": [{"body": b, "max_dp_m": dp[b], "max_dR_rad": dR[b], "coupled": coupled_chain(twin, b)}
                       for b in present],
            "missing_bodies": [b for b in names if b not in present], "coupling": coupling}


def coupled_chain(twin: Twin, body: str) -> bool:
    """Whether a joint driven by another through an `<equality joint>` polynomial moves the body (a
    fitted coupling may then place it only approximately)."""
    m = twin.mj
    b = twin.body_id(body)
    while b > 0:
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            if j in twin.dependents and twin.dependents[j][0] >= 0:
                return True
        b = int(m.body_parentid[b])
    return False


# --- muscles --------------------------------------------------------------------------------------
def path_features(twin: Twin, muscle) -> dict:
    """What in the OpenSim path may make MuJoCo's differ: wrap objects, conditional and moving points."""
    import opensim

    out = {"wraps": [], "conditional": [], "moving": []}
    gp = opensim.GeometryPath.safeDownCast(muscle.getPath())
    if gp is None:
        out["other_path"] = muscle.getPath().getConcreteClassName()
        return out
    pps = gp.getPathPointSet()
    for i in range(pps.getSize()):
        pp = pps.get(i)
        cp = opensim.ConditionalPathPoint.safeDownCast(pp)
        if cp is not None:
            out["conditional"].append(cp.getCoordinate().getName())
        mp = opensim.MovingPathPoint.safeDownCast(pp)
        if mp is not None:
            names = set()
            for get in ("getXCoordinate", "getYCoordinate", "getZCoordinate"):
                try:
                    names.add(getattr(mp, get)().getName())
                except RuntimeError:  # that axis follows no coordinate
                    pass
            out["moving"].extend(sorted(names))
    ws = gp.getWrapSet()
    for i in range(ws.getSize()):
        w = ws.get(i).getWrapObject()
        out["wraps"].append(f"{w.getConcreteClassName()} {w.getName()}")
    return out


def _jumps_possible(twin: Twin, muscle) -> bool:
    """A path whose OpenSim length can jump (validate.continuity): of points, one of them conditional."""
    f = path_features(twin, muscle)
    return bool(f["conditional"]) and not f["wraps"] and "other_path" not in f


def sweep_grid(c, n: int) -> np.ndarray:
    return np.linspace(c.lower, c.upper, n)


def compare_muscles(twin: Twin, n_sweep: int, notes: dict[str, str], progress=None,
                    coupling_error: dict[str, float] | None = None) -> dict:
    names = list(twin.paths)
    muscles = [twin.paths[n] for n in names]
    tid = {n: twin.tendon_id(n) for n in names}
    swept = [c for c in twin.coords.values() if not c.locked and not c.dependent and _finite_range(c)]
    pairs, curves, spurious = [], {}, []
    for ci, c in enumerate(swept):
        grid = sweep_grid(c, n_sweep)
        L_os = np.empty((n_sweep, len(names)))
        L_mj = np.full((n_sweep, len(names)), np.nan)
        r_mj = np.full((n_sweep, len(names)), np.nan)
        x = np.empty(n_sweep)
        for k, v in enumerate(grid):
            twin.pose({c.name: float(v)})
            vals = twin.values()
            x[k] = vals[c.name]
            L_os[k] = [m.getLength(twin.state) for m in muscles]
            q = twin.qpos()
            twin.mj_pose(q)
            ten_len = twin.md.ten_length.copy()
            J = twin.tendon_jacobian()
            dqdc = _pose_derivative(twin, c.name, vals, q)
            for i, n in enumerate(names):
                if tid[n] >= 0:
                    L_mj[k, i] = ten_len[tid[n]]
                    if dqdc is not None:
                        r_mj[k, i] = -float(J[tid[n]] @ dqdc)
        # only muscles whose length changes at all are asked for moment arms (OpenSim's solver is slow)
        moved = [i for i in range(len(names)) if np.ptp(L_os[:, i]) > LENGTH_CHANGES]
        r_os = np.zeros((n_sweep, len(names)))
        if moved:
            for k, v in enumerate(grid):
                twin.pose({c.name: float(v)})
                for i in moved:
                    r_os[k, i] = muscles[i].computeMomentArm(twin.state, twin.coord_obj[c.name])
        for i, n in enumerate(names):
            if np.max(np.abs(np.nan_to_num(r_os[:, i]))) < MOVES:
                if np.nanmax(np.abs(np.nan_to_num(r_mj[:, i]))) >= MOVES:
                    spurious.append({"muscle": n, "coordinate": c.name,
                                     "peak_mujoco_m": float(np.nanmax(np.abs(r_mj[:, i])))})
                continue
            pair = pair_metrics(r_os[:, i], r_mj[:, i], L_os[:, i], L_mj[:, i])
            pair.update(muscle=n, coordinate=c.name)
            if tid[n] < 0:
                pair["problem"] = "no MuJoCo tendon of this name"
            elif c.name not in twin.coord_joint and _ball_free_count(twin) == 0:
                pair["problem"] = "no MuJoCo joint named after the coordinate"
            if not pair["within_bar"] and path_features(twin, muscles[i])["wraps"]:
                pair["rms_vs_dLdq_m"] = _rms_vs_dLdq(twin, muscles[i], c, grid, r_mj[:, i])
            if not pair["within_bar"]:
                pair["continuity_bound_m"] = None
                if _jumps_possible(twin, muscles[i]):
                    # along the sweep, the line through the default pose: its own samples, bisected
                    # where they jump
                    def at(v, _k, m=muscles[i]):
                        twin.pose({c.name: float(v)})
                        return m.getLength(twin.state), m.computeMomentArm(twin.state, twin.coord_obj[c.name])

                    J = line_jumps(at, x, L_os[:, [i]], r_os[:, [i]])[0]
                    pair["continuity_bound_m"] = float(abs(J) / (c.upper - c.lower))
            pair["reason"] = "" if pair["within_bar"] else failure_reason(twin, muscles[i], c.name, pair,
                                                                         notes.get(n, ""), coupling_error)
            pairs.append(pair)
            curves[(n, c.name)] = {"x": x.copy(), "rotational": c.rotational, "r_os": r_os[:, i].copy(),
                                   "r_mj": r_mj[:, i].copy(), "L_os": L_os[:, i].copy(), "L_mj": L_mj[:, i].copy()}
        if progress:
            progress(ci + 1, len(swept), c.name)
    pairs.sort(key=lambda p: (p["muscle"], p["coordinate"]))
    spurious.sort(key=lambda p: (p["muscle"], p["coordinate"]))
    missing = sorted(n for n in names if tid[n] < 0)
    return {"pairs": pairs, "curves": curves, "spurious": spurious, "missing_tendons": missing}


def _rms_vs_dLdq(twin: Twin, muscle, c, grid: np.ndarray, r_mj: np.ndarray) -> float:
    """RMS of MuJoCo's moment arm against OpenSim's own -dL/dq (its lengths by central differences,
    inside the range): on a wrapped path OpenSim's computeMomentArm need not equal it, and where the
    two differ MuJoCo's -dL/dq can only follow the latter."""
    h = dLdq_step(c)
    r = np.empty(len(grid))
    for k, v in enumerate(grid):
        a, b = max(v - h, c.lower), min(v + h, c.upper)
        L = []
        for x in (a, b):
            twin.pose({c.name: float(x)})
            L.append(muscle.getLength(twin.state))
        r[k] = -(L[1] - L[0]) / (b - a)
    return float(np.sqrt(np.mean((r_mj - r) ** 2)))


def _ball_free_count(twin: Twin) -> int:
    return sum(t in (twin.FREE, twin.BALL) for t in twin.jtype)


def _pose_derivative(twin: Twin, coord: str, vals: dict[str, float], q: np.ndarray):
    """dqvel/dq_coord at the current pose, or None when the coordinate moves nothing in MuJoCo that
    can be found. A coordinate on a MuJoCo hinge or slide: that joint plus its coupled joints through
    their polynomials. Otherwise (e.g. one of a ball's angles): OpenSim posed either side and mapped."""
    if coord in twin.coord_joint:
        qp = twin.qpos({**vals, coord: vals[coord] + STEP}, solve_balls=False)
        qm = twin.qpos({**vals, coord: vals[coord] - STEP}, solve_balls=False)
        twin.md.qpos[:] = q
        return twin.velocity(qm, qp, 2 * STEP)
    if _ball_free_count(twin) == 0:
        return None
    sides = []
    for s in (-STEP, STEP):
        twin.pose({**{k: v for k, v in vals.items() if not twin.coords[k].dependent}, coord: vals[coord] + s})
        sides.append(twin.qpos())
    twin.pose({k: v for k, v in vals.items() if not twin.coords[k].dependent})
    twin.mj_pose(q)
    return twin.velocity(sides[0], sides[1], 2 * STEP)


def pair_metrics(r_os, r_mj, L_os, L_mj) -> dict:
    # where OpenSim's own moment arm is undefined (NaN: a path of zero length, its origin and
    # insertion meeting at the end of the range) there is nothing to compare: those samples are left
    # out and counted; a MuJoCo NaN where OpenSim has a value still fails the pair
    ok = np.isfinite(r_os)
    undefined = int(np.count_nonzero(~ok))
    r_os, r_mj, L_os, L_mj = (np.asarray(a, float)[ok] for a in (r_os, r_mj, L_os, L_mj))
    if not len(r_os):
        return {"peak_m": 0.0, "rms_m": float("inf"), "max_dr_m": float("inf"), "bar_m": BAR_ABSOLUTE,
                "within_bar": False, "myoconverter_pass": False, "max_dL_m": float("inf"),
                "mean_dL_m": float("inf"), "problem": "OpenSim's moment arm is undefined at every sample",
                "undefined_samples": undefined}
    d = r_mj - r_os
    peak = float(np.max(np.abs(r_os)))
    finite = bool(np.all(np.isfinite(d)))
    rms = float(np.sqrt(np.mean(d ** 2))) if finite else float("inf")
    bar = max(BAR_RELATIVE * peak, BAR_ABSOLUTE)
    if finite:
        off = (np.abs(d) > MYO_ABSOLUTE) & (np.abs(d) / np.maximum(np.abs(r_os), MYO_FLOOR) > MYO_RELATIVE)
        myo = not bool(np.any(off))
        dL = L_mj - L_os
        len_max = float(np.max(np.abs(dL)))
        len_offset = float(np.mean(dL))
        max_dr = float(np.max(np.abs(d)))
    else:
        myo, len_max, len_offset, max_dr = False, float("inf"), float("inf"), float("inf")
    return {"peak_m": peak, "rms_m": rms, "max_dr_m": max_dr, "bar_m": bar, "within_bar": rms <= bar,
            "myoconverter_pass": myo, "max_dL_m": len_max, "mean_dL_m": len_offset, "problem": "",
            "undefined_samples": undefined}


FITTED = 1e-9  # a coupled joint further than this from OpenSim's coordinate is fitted, not exact


def failure_reason(twin: Twin, muscle, coord: str, pair: dict, note: str,
                   coupling_error: dict[str, float] | None = None) -> str:
    """The likely cause of a pair outside the bar, from what its OpenSim path holds."""
    if pair.get("problem"):
        return pair["problem"]
    f = path_features(twin, muscle)
    why = []
    bound = pair.get("continuity_bound_m")
    if bound is not None and bound > pair["bar_m"]:
        why.append(f"out of reach of any continuous path: OpenSim's length jumps where a conditional path "
                   f"point switches (RMS >= {bound * 1e3:.2f} mm over the range)")
    if note:
        why.append(note)
    if f["wraps"]:
        why.append("wrapping (" + ", ".join(f["wraps"]) + ")")
        if "rms_vs_dLdq_m" in pair:
            to_dL = pair["rms_vs_dLdq_m"]
            why.append(f"against OpenSim's own -dL/dq RMS {to_dL * 1e3:.3f} mm"
                       + (" (within the bar: OpenSim's computeMomentArm is not -dL/dq here)"
                          if to_dL <= pair["bar_m"] else ""))
    # a conditional or moving point changes the path over its own coordinate's range but, converted to
    # a fixed via point, misplaces it at every pose: named whichever coordinate is swept
    swept = {coord} | {dep for dep, indeps, _ in twin.couplers if coord in indeps}  # with what it couples
    for kind in ("moving", "conditional"):
        if f[kind]:
            on = sorted(set(f[kind]))
            carrier = (" (a carrier on polynomials of it, which cannot switch a point off)"
                       if kind == "conditional" else "")
            why.append(f"{kind} path point on {', '.join(on)}" + ("" if swept & set(on) else ", not the swept one")
                       + carrier)
    if np.isfinite(pair["mean_dL_m"]) and abs(pair["mean_dL_m"]) > LENGTH_OFF:
        dL = pair["mean_dL_m"] * 1e3
        why.append(f"MuJoCo's path {abs(dL):.1f} mm {'longer' if dL > 0 else 'shorter'} on average")
    # coupled coordinates that follow the swept one only approximately (a path point's carrier
    # slides are named above as its point)
    errors = coupling_error or {}
    coupled = [twin.jname[j] for j in twin.dep_order
               if twin.dependents[j][0] >= 0 and twin.jname[twin.dependents[j][0]] == coord
               and twin.body_name(int(twin.mj.jnt_bodyid[j])) in twin.osim_bodies()
               and errors.get(twin.jname[j], np.inf) > FITTED]
    if coupled:
        known = [errors[n] for n in coupled if n in errors]  # measured on the joints named after coordinates
        why.append("coupled joints " + ", ".join(coupled) + " (polynomial couplings"
                   + (f"; the coordinates off by up to {max(known):.2g})" if known else ")"))
    if f.get("other_path"):
        why.append(f"path type {f['other_path']}")
    return "; ".join(why) or "unknown"


def loose_coordinates(twin: Twin) -> dict[str, str]:
    """OpenSim coordinates that MuJoCo lets move on their own although OpenSim does not: a coupled
    coordinate whose joint no `<equality joint>` drives, a locked one neither held by an equality nor
    given a zero range. (The poses compared set such joints to OpenSim's values, so their frames look
    right; a simulation would not keep them there.)"""
    out = {}
    m = twin.mj
    for name, j in twin.coord_joint.items():
        c = twin.coords[name]
        if j in twin.dependents:
            continue
        if c.dependent:
            out[name] = "coupled in OpenSim, free in MuJoCo"
        elif c.locked and not (m.jnt_limited[j] and m.jnt_range[j][1] - m.jnt_range[j][0] <= 1e-12):
            out[name] = "locked in OpenSim, free in MuJoCo"
    return out


# --- summary --------------------------------------------------------------------------------------
def summarise(twin: Twin, frames: dict, muscles: dict, conversion_time, n_poses, n_sweep, seed) -> dict:
    pairs = muscles["pairs"]
    n = len(pairs)
    within = sum(p["within_bar"] for p in pairs)
    myo = sum(p["myoconverter_pass"] for p in pairs)
    bodies = frames["bodies"]
    g_os = np.array([twin.os.getGravity().get(i) for i in range(3)])
    return {
        "model": twin.os.getName(),
        "osim": twin.osim_path.name,
        "mjcf": twin.mjcf_path.name,
        "counts": {"bodies": len(twin.osim_bodies()), "coordinates": len(twin.coords),
                   "muscles": twin.os.getMuscles().getSize(), "path_actuators": len(twin.paths) - twin.os.getMuscles().getSize(), "mujoco_joints": twin.mj.njnt,
                   "mujoco_tendons": twin.mj.ntendon, "pairs": n, "pairs_within_bar": within,
                   "pairs_myoconverter_pass": myo},
        "settings": {"n_poses": n_poses, "n_sweep": n_sweep, "seed": seed, "bar_relative": BAR_RELATIVE,
                     "bar_absolute_m": BAR_ABSOLUTE, "moves_threshold_m": MOVES},
        "conversion_time_s": conversion_time,
        "gravity": {"opensim": g_os.tolist(), "mujoco": [float(v) for v in twin.mj.opt.gravity]},
        "frames": {"max_dp_m": max((b["max_dp_m"] for b in bodies), default=0.0),
                   "max_dR_rad": max((b["max_dR_rad"] for b in bodies), default=0.0),
                   "max_dp_uncoupled_m": max((b["max_dp_m"] for b in bodies if not b["coupled"]), default=0.0),
                   "max_dR_uncoupled_rad": max((b["max_dR_rad"] for b in bodies if not b["coupled"]), default=0.0),
                   "bodies": bodies, "missing_bodies": frames["missing_bodies"],
                   "coupling_error": dict(sorted(frames["coupling"].items()))},
        "unmapped_mujoco_joints": twin.unmapped,
        "loose_coordinates": loose_coordinates(twin),
        # where the model states no range: swept and sampled over its splines' knots instead
        **({"ranges_from_splines": {n: list(r) for n, r in twin.narrowed.items()}} if twin.narrowed else {}),
        "missing_tendons": muscles["missing_tendons"],
        "pairs": pairs,
        "spurious_pairs": muscles["spurious"],
    }


# --- random combined poses -----------------------------------------------------------------------
# Moment arms at random combined poses: every free coordinate drawn in its range at once (the
# sweeps of `validate.conversion` move one coordinate with the others at their defaults), OpenSim's
# oracle its own -dL/dq by central differences of its path lengths (its `computeMomentArm` is not
# -dL/dq on wrapped paths), MuJoCo's -ten_J . dqvel/dq as in the sweeps. The bar is the sweeps':
# RMS over the poses <= max(5 % of the pair's peak |r| over the poses, 0.1 mm).
STEP_FRACTION = 1e-5  # of the coordinate's range: OpenSim's central difference step (as the sweeps')
# ... at most this (rad or m): OpenSim 2.x writes a coordinate of no range as -999999.9..999999.9
# (P2PBallJointMomentArmTest's ball angles), where 1e-5 of it is a 20 rad "difference"
STEP_MAX = 1e-3


def dLdq_step(c) -> float:
    """OpenSim's central difference step for -dL/dq along coordinate `c`."""
    return min(STEP_FRACTION * (c.upper - c.lower), STEP_MAX)


def _quaternion_slices(m) -> list[slice]:
    """Where in qpos each ball or free joint keeps its quaternion."""
    import mujoco

    out = []
    for j in range(m.njnt):
        a = int(m.jnt_qposadr[j])
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(a, a + 4))
        elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(a + 3, a + 7))
    return out


N_STEP_ALONG = 200  # MuJoCo samples along each line between consecutive combined poses
STEP_TOL = wrap_poses.JUMP_TOL  # m: a tendon length step between neighbouring samples, the wrap fit's bar


def mujoco_steps(twin: Twin, muscles: list[str], poses: list[dict], qs: list[np.ndarray]) -> list[dict]:
    """Where a MuJoCo tendon's length steps (MuJoCo going the long way round a wrapping geom over a
    band of poses: stages.wrap_poses), along the lines between consecutive combined poses (`poses`:
    every coordinate's value, `Twin.values`; `qs`: MuJoCo's qpos there), at N_STEP_ALONG samples each:
    the coordinates move linearly and the joints their equalities drive follow them (`Twin.qpos`;
    a ball or free joint's quaternion moves linearly, normalised), so that every sample is a pose the
    model can take. Per muscle its largest step above STEP_TOL, the line and where on it."""
    tid = {n: twin.tendon_id(n) for n in muscles if twin.tendon_id(n) >= 0}
    if not tid or len(qs) < 2:
        return []
    cols = np.array(list(tid.values()))
    quats = _quaternion_slices(twin.mj)
    worst: dict[str, dict] = {}
    t = np.linspace(0.0, 1.0, N_STEP_ALONG)
    for line in range(len(qs) - 1):
        a, b = poses[line], poses[line + 1]
        L = np.empty((N_STEP_ALONG, len(cols)))
        for i, x in enumerate(t):
            q = qs[line] + x * (qs[line + 1] - qs[line])
            for sl in quats:
                q[sl] /= np.linalg.norm(q[sl])
            twin.md.qpos[:] = q
            twin.mj_pose(twin.qpos({c: a[c] + x * (b[c] - a[c]) for c in a}, solve_balls=False))
            L[i] = twin.md.ten_length[cols]
        d2 = wrap_poses.steps(L, N_STEP_ALONG)[0]
        for k, name in enumerate(tid):
            i = int(np.argmax(d2[:, k]))
            if d2[i, k] > STEP_TOL and d2[i, k] > worst.get(name, {}).get("step_m", 0.0):
                worst[name] = {"muscle": name, "step_m": float(d2[i, k]), "line": line, "at": float(t[i + 1])}
    return [worst[n] for n in sorted(worst)]


def compare_combined(twin: Twin, pairs: list[dict], n_poses: int, seed: int, progress=None) -> dict:
    """The sweeps' muscle x coordinate `pairs` at `n_poses` random combined poses."""
    muscles = twin.paths
    tid = {p["muscle"]: twin.tendon_id(p["muscle"]) for p in pairs}
    coords = sorted({p["coordinate"] for p in pairs})
    by_coord = {c: sorted({p["muscle"] for p in pairs if p["coordinate"] == c}) for c in coords}
    # the first of sample_poses is the default pose: the random ones only
    poses = sample_poses(twin, n_poses + 1, seed + 1)[1:]
    r_os = {(p["muscle"], p["coordinate"]): np.full(len(poses), np.nan) for p in pairs}
    r_mj = {k: np.full(len(poses), np.nan) for k in r_os}
    qs, at = [], []
    for k, values in enumerate(poses):
        twin.pose(values)
        vals = twin.values()
        q = twin.qpos()
        qs.append(q.copy())
        at.append(dict(vals))
        twin.mj_pose(q)
        J = twin.tendon_jacobian()
        for c in coords:
            dqdc = _pose_derivative(twin, c, vals, q)
            if dqdc is None:
                continue
            for n in by_coord[c]:
                if tid[n] >= 0:
                    r_mj[(n, c)][k] = -float(J[tid[n]] @ dqdc)
        free = {n: v for n, v in vals.items() if not twin.coords[n].dependent}
        for c in coords:
            co = twin.coords[c]
            h = dLdq_step(co)
            a, b = max(vals[c] - h, co.lower), min(vals[c] + h, co.upper)
            L = []
            for x in (a, b):
                twin.pose({**free, c: float(x)})
                L.append({n: muscles[n].getLength(twin.state) for n in by_coord[c]})
            for n in by_coord[c]:
                r_os[(n, c)][k] = -(L[1][n] - L[0][n]) / (b - a)
        if progress:
            progress(k + 1, len(poses))
    out = []
    for (n, c), ro in r_os.items():
        rm = r_mj[(n, c)]
        d = rm - ro
        peak = float(np.max(np.abs(ro))) if len(ro) else 0.0
        rms = float(np.sqrt(np.mean(d ** 2))) if np.all(np.isfinite(d)) else float("inf")
        bar = max(BAR_RELATIVE * peak, BAR_ABSOLUTE)
        out.append({"muscle": n, "coordinate": c, "peak_m": peak, "rms_m": rms, "bar_m": bar,
                    "within_bar": rms <= bar, "max_dr_m": float(np.max(np.abs(d))) if np.all(np.isfinite(d))
                    else float("inf")})
    out.sort(key=lambda p: (p["muscle"], p["coordinate"]))
    # a pair outside the bar may be out of reach of any continuous path (validate.continuity)
    bounds = continuity_bounds(twin, [(p["muscle"], p["coordinate"]) for p in out if not p["within_bar"]
                                      and _jumps_possible(twin, muscles[p["muscle"]])], poses[:N_BOUND_LINES])
    for p in out:
        p["continuity_bound_m"] = bounds.get((p["muscle"], p["coordinate"]))
        p["out_of_reach"] = bool(p["continuity_bound_m"] is not None and p["continuity_bound_m"] > p["bar_m"])
    return {"n_poses": len(poses), "seed": seed + 1, "bound_lines": min(len(poses), N_BOUND_LINES), "pairs": out,
            "mujoco_steps": mujoco_steps(twin, sorted(tid), at, qs),
            "pairs_within_bar": sum(p["within_bar"] for p in out),
            "pairs_out_of_reach": sum(p["out_of_reach"] for p in out)}
