"""Sobol sensitivity (paper §II-D, Fig. 9), first-order indices with SALib and their 95 % bootstrap
confidence intervals:
- of each moment arm (RMS over the DoF's range) to the 3-D positions of P_WO and P_WI, the two
  attachment points of the segment that crosses the DoF, each varied within +-0.5 mm; reported as
  the sum of the x, y, z indices per point, as in the paper (each coordinate's index in the CSV);
- of each isometric moment at a = 1 (RMS over the range) to F_max, l_opt, l_slack and alpha_o,
  each varied within +-10 %.
The DoF is swept with every other DoF at the rest pose, as in Figs 7, 10 and 11.

Converged, not assumed: no single small N makes SALib's 95 % intervals (S1 +- S1_conf, by its
bootstrap) narrower than CI_WIDTH = 0.05 for every index. Measured on the mouse's 184 right-side
muscle-DoF pairs of the paper's Fig. 9 joints (benchmarks/sensitivity_convergence.py): at N = 1024
(128 before) the widest interval is 0.33 (median 0.15), and every pair is above the bar. The
attachment indices need N = 8192-16384, the parameter indices N = 8192-65536: the moments of the
muscles that work on the exponential passive curve (the ankle's peronei, TP, EHL; OE, OI, GEM at
the hip) depend on l_opt and l_slack jointly, and Saltelli's first-order estimator is noisy under
such interactions. So each pair's two analyses start at N_BASE = 1024 and are raised by the
1/sqrt(N) law to the power of 2 that brings the widest interval under the bar (CSV: n_geometry,
n_parameters, max_ci_width): widest interval 0.0498, 101 s CPU for the 184 pairs (195 s wall on
this 2-core machine under a load of 5). All Sobol samples of one pair go through the kinematics
engine in one batch (the frames once, the two moved points' segments per sample), and the
bootstrap is one matrix product; a fixed N is `analyse(..., n_base=N, ci_width=None)`."""

from __future__ import annotations

import warnings
from functools import lru_cache
from dataclasses import replace
from pathlib import Path

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths, span
from mbuild.core.model import Model
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.analysis.sweeps import right_side, sweep_at_rest
from mbuild.analysis.fig7 import joint_of

N_BASE = 1024
N_MAX = 1 << 17
CI_WIDTH = 0.05
GEOMETRY = {"num_vars": 6, "names": ["wo_x", "wo_y", "wo_z", "wi_x", "wi_y", "wi_z"], "bounds": [[-5e-4, 5e-4]] * 6}
PARAMETERS = {"num_vars": 4, "names": ["f_max", "l_opt", "l_slack", "pennation"], "bounds": [[0.9, 1.1]] * 4}
PROBLEMS = {"geometry": GEOMETRY, "parameters": PARAMETERS}
CHUNK = 2048  # Sobol samples per batch: bounds the engine's (samples x poses x DoFs) arrays


def crossing_segment(paths: MusclePaths, col: int) -> tuple[int, int] | None:
    """Indices (P_WO, P_WI) of the first segment whose ends move differently with DoF `col`."""
    moved = paths.kin.ancestry()[paths.body, col]
    for i in range(len(moved) - 1):
        if moved[i] != moved[i + 1]:
            return (i, i + 1) if not moved[i] else (i + 1, i)
    return None


@lru_cache(maxsize=16)  # every N the convergence visits, for both analyses
def samples(which: str, n_base: int, seed: int = 0) -> np.ndarray:
    """SALib's Sobol (Saltelli) samples of the attachment offsets (m) or the parameter factors."""
    from SALib.sample import sobol as sobol_sample

    with warnings.catch_warnings():  # SALib warns when N is not a power of 2; the CLI allows any N
        warnings.simplefilter("ignore")
        X = sobol_sample.sample(PROBLEMS[which], n_base, calc_second_order=False, seed=seed)
    X.flags.writeable = False
    return X


def converge(which: str, evaluate, n_base: int, width: float | None, n_max: int, seed: int):
    """(S1, half-widths, N): from n_base, N raised (by the 1/sqrt(N) law, to a power of 2) until the
    widest 95 % interval is narrower than `width` or N reaches n_max; `width` None: N = n_base."""
    n = n_base
    while True:
        S, C = first_order(PROBLEMS[which], evaluate(samples(which, n, seed)), seed)
        w = 2.0 * C.max()
        if width is None or w < width or n >= n_max:
            return S, C, n
        n = min(n_max, 1 << int(np.ceil(np.log2(n * (w / (0.9 * width)) ** 2))))


def range_nodes(model: Model, dof: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses at the n Gauss-Legendre nodes of `dof`'s range (others at rest) and weights summing to 1:
    the RMS over the range is an integral; over the right side's 204 pairs 8 nodes give the RMS
    moment arm and moment within 0.9 % of a 2001-point trapezoid (25 even samples: 4.5 %)."""
    x, w = np.polynomial.legendre.leggauss(n)
    d = next(x for x in model.dofs() if x.name == dof)
    Q = sweep_at_rest(model, dof, n)
    Q[:, model.dof_names().index(dof)] = d.lower + (x + 1.0) * 0.5 * (d.upper - d.lower)
    return Q, w / w.sum()


def attachment_paths(kin: Kinematics, m, seg: tuple[int, int]) -> tuple[MusclePaths, tuple[int, int]]:
    """The part of the path that moving P_WO and P_WI changes (the segments that touch them) and
    the two points' indices in it; the rest of the path's dl/dq does not change."""
    lo, hi = max(min(seg) - 1, 0), min(max(seg) + 2, len(m.waypoints))
    return MusclePaths(kin, [replace(m, waypoints=m.waypoints[lo:hi])]), (seg[0] - lo, seg[1] - lo)


def perturbed_arms(kin: Kinematics, m, col: int, seg: tuple[int, int], Q: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(S, P) moment arms -dl/dq with P_WO and P_WI moved by each row of X (6 offsets, body frames)."""
    whole = -MusclePaths(kin, [m]).lengths_and_derivatives(Q)[1][:, 0, col]
    part, (o, i) = attachment_paths(kin, m, seg)
    rest = whole + part.variants(Q, part.local[None], col)[0, :, 0]
    out = np.empty((len(X), len(Q)))
    for s in range(0, len(X), CHUNK):
        x = X[s:s + CHUNK]
        local = np.repeat(part.local[None], len(x), axis=0)
        local[:, o] += x[:, :3]
        local[:, i] += x[:, 3:]
        out[s:s + CHUNK] = rest - part.variants(Q, local, col)[:, :, 0]
    return out


def perturbed_moments(m, L: np.ndarray, arm: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(S, P) isometric moments at a = 1 with F_max, l_opt, l_slack, alpha_o scaled by each row of X."""
    F = hill.tendon_force(1.0, L[None, :], 0.0, m.f_max * X[:, :1], m.l_opt * X[:, 1:2],
                          m.l_slack * X[:, 2:3], m.pennation * X[:, 3:4])
    return F * arm[None, :]


@lru_cache(maxsize=4)
def resample_counts(n: int, resamples: int, seed: int) -> np.ndarray:
    """(resamples, n): how often each of the n rows is drawn in each bootstrap resample, drawn as
    SALib draws them (default_rng(seed).integers(n, size=(n, resamples)); SALib itself falls back
    to the global random state for seed 0). Shared by every pair at the same N."""
    r = np.random.default_rng(seed).integers(n, size=(n, resamples))
    C = np.stack([np.bincount(r[:, b], minlength=n) for b in range(resamples)]).astype(float)
    C.flags.writeable = False
    return C


def first_order(problem: dict, Y: np.ndarray, seed: int, resamples: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """SALib's first-order indices and the half-widths of their 95 % bootstrap intervals.

    The indices are SALib's estimator (Saltelli et al. 2010) on SALib's normalised output. The
    intervals are SALib.analyze.sobol.analyze's bootstrap (the same resamples, the estimator on each,
    z * their standard deviation) computed as sums: each resample's means of B (AB_j - A), of y and
    of y^2 are its draw counts times those per-row values, one matrix product for all inputs and
    resamples, where SALib gathers N x resamples copies per input (most of its time at large N).
    No total-order indices. Equal to SALib's analyze with the same seed to rounding
    (tests/test_analysis_figs.py). An output that does not vary (to rounding) depends on none of the
    inputs: zeros, not 0/0."""
    from SALib.analyze.sobol import first_order as estimator
    from SALib.analyze.sobol import separate_output_values
    from scipy.stats import norm

    D = problem["num_vars"]
    if np.ptp(Y) <= 1e-12 * max(np.abs(Y).max(), 1e-300):
        return np.zeros(D), np.zeros(D)
    N = Y.size // (D + 2)
    A, B, AB, _ = separate_output_values((Y - Y.mean()) / Y.std(), D, N, False)
    S1 = np.array([estimator(A, AB[:, j], B) for j in range(D)])
    per_row = np.column_stack([B[:, None] * (AB - A[:, None]), A + B, A * A + B * B])
    M = resample_counts(N, resamples, seed) @ per_row / N  # (resamples, D + 2) means over each resample
    var = M[:, D + 1] / 2 - (M[:, D] / 2) ** 2  # of the 2N values [A, B] drawn, as np.var(np.r_[A[r], B[r]])
    conf = norm.ppf(0.5 + 0.95 / 2) * (M[:, :D] / var[:, None]).std(axis=0, ddof=1)
    return S1, conf


def pairs(model: Model, muscles=None, joints=None) -> list[tuple]:
    """(muscle, DoF) for the muscles named (default the right side's) and the DoFs they span, or
    those of `joints` only (e.g. the paper's Fig. 9: hip, knee, ankle, shoulder, elbow, wrist)."""
    return [(m, dof) for m in (right_side(model) if muscles is None else [model.muscles[n] for n in muscles])
            for dof in span(model, m) if joints is None or joint_of(dof)[0] in joints]


def analyse_pair(model: Model, kin: Kinematics, m, dof: str, n_nodes: int, n_base: int, seed: int,
                 ci_width: float | None, n_max: int) -> dict | None:
    """One muscle-DoF pair's row (None without a crossing segment)."""
    col = model.dof_names().index(dof)
    seg = crossing_segment(MusclePaths(kin, [m]), col)
    if seg is None:
        return None
    Q, weight = range_nodes(model, dof, n_nodes)
    Sg, Cg, Ng = converge("geometry", lambda X: np.sqrt(perturbed_arms(kin, m, col, seg, Q, X) ** 2 @ weight),
                          n_base, ci_width, n_max, seed)
    L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
    arm = -dL[:, 0, col]
    Sp, Cp, Np = converge("parameters", lambda X: np.sqrt(perturbed_moments(m, L[:, 0], arm, X) ** 2 @ weight),
                          n_base, ci_width, n_max, seed)
    row = {"muscle": m.name, "dof": dof, "P_WO": float(Sg[:3].sum()), "P_WI": float(Sg[3:].sum()),
           "f_max": float(Sp[0]), "l_opt": float(Sp[1]), "l_slack": float(Sp[2]), "pennation": float(Sp[3]),
           "rms_moment_arm_m": float(np.sqrt(arm ** 2 @ weight)), "n_geometry": Ng, "n_parameters": Np,
           "max_ci_width": float(2.0 * max(Cg.max(), Cp.max()))}
    for problem, S, C in ((GEOMETRY, Sg, Cg), (PARAMETERS, Sp, Cp)):
        for name, s_, c in zip(problem["names"], S, C):
            row[f"S1_{name}"] = float(s_)
            row[f"S1_{name}_conf"] = float(c)
    return row


def analyse(model: Model, n_nodes: int = 8, n_base: int = N_BASE, seed: int = 0, muscles=None, progress=None,
            ci_width: float | None = CI_WIDTH, n_max: int = N_MAX, joints=None, workers: int | None = None) -> list[dict]:
    """One row per muscle-DoF pair with a crossing segment: index sums per point and parameter,
    each index and its interval half-width, the N each analysis needed, the widest interval.
    Pairs run on `workers` threads (default: up to 2 cores): numpy releases the GIL in the large
    array operations, and each pair is computed alone, so the rows do not depend on the threads."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    kin = Kinematics(model)
    todo = pairs(model, muscles, joints)
    workers = workers or min(2, os.cpu_count() or 1)
    rows = []
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        futures = [pool.submit(analyse_pair, model, kin, m, dof, n_nodes, n_base, seed, ci_width, n_max)
                   for m, dof in todo]
        for k, ((m, dof), future) in enumerate(zip(todo, futures)):
            row = future.result()
            if row is not None:
                rows.append(row)
            if progress:
                progress(k + 1, len(todo), f"{m.name} / {dof}")
    except BaseException:
        # Ctrl-C (or an error): the queued pairs are dropped at once, not computed first; the pairs
        # running finish in their threads while the command exits
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return rows


def convergence(model: Model, bases=(128, 256, 512, 1024, 2048), muscles=None) -> list[dict]:
    """For each N: the widest 95 % interval of any first-order index, how many exceed CI_WIDTH, the time."""
    import time

    out = []
    for n in bases:
        t = time.perf_counter()
        rows = analyse(model, n_base=n, muscles=muscles, ci_width=None)
        widths = np.array([r["max_ci_width"] for r in rows])
        out.append({"n_base": n, "evaluations_per_pair": n * (GEOMETRY["num_vars"] + 2 + PARAMETERS["num_vars"] + 2),
                    "pairs": len(rows), "max_ci_width": float(widths.max()),
                    "median_ci_width": float(np.median(widths)), "pairs_above": int((widths >= CI_WIDTH).sum()),
                    "seconds": time.perf_counter() - t})
    return out


def dof_code(dof: str) -> str:
    """A short DoF code as the paper's Fig. 9 labels: the joint's and the motion's initials, without the
    side ("RHip_flexion" -> "HF", "RElbow_flexion" -> "EF")."""
    joint, _, motion = dof[1:].partition("_") if dof[:1] in "LR" and dof[1:2].isupper() else dof.partition("_")
    return (joint[:1] + motion[:1]).upper() if motion else joint[:2].upper()


ROWS_PER_PANEL = 48  # pairs per column of the figure: 184 pairs in 4 columns (one tall column was 2726 px)


def write(rows: list[dict], folder: Path, stem: str = "sensitivity") -> None:
    plt = pyplot()
    folder = Path(folder)
    write_csv(rows, folder / f"{stem}.csv")
    cols = ["P_WO", "P_WI", "f_max", "l_opt", "l_slack", "pennation"]
    M = np.clip(np.array([[r[c] for c in cols] for r in rows]), 0, 1)
    codes = {r["dof"]: dof_code(r["dof"]) for r in rows}
    if len(set(codes.values())) < len(codes):  # two DoFs share initials: their names, sides aside
        codes = {d: d[1:] if d[:1] in "LR" and d[1:2].isupper() else d for d in codes}
    labels = [f"{r['muscle'].removeprefix('R_')} {codes[r['dof']]}" for r in rows]
    panels = max(1, -(-len(rows) // ROWS_PER_PANEL))
    per = -(-len(rows) // panels)
    fig, axes = plt.subplots(1, panels, figsize=(2.6 * panels + 1.2, 0.11 * per + 2.0), squeeze=False)
    im = None
    for k, ax in enumerate(axes[0]):
        block = slice(k * per, min(len(rows), (k + 1) * per))
        im = ax.imshow(M[block], aspect="auto", cmap="viridis", vmin=0, vmax=1)
        ax.set_xticks(range(len(cols)), ["P_WO", "P_WI", "F_max", "l_opt", "l_slack", "α_o"], fontsize=6,
                      rotation=90)
        ax.set_yticks(range(block.stop - block.start), labels[block], fontsize=5.5)
        ax.axvline(1.5, color="w", lw=2)
    fig.subplots_adjust(left=0.07, right=0.92, bottom=0.07, top=0.88, wspace=0.9)
    fig.colorbar(im, cax=fig.add_axes([0.945, 0.07, 0.012, 0.81]), label="first-order Sobol index")
    widest = max(r["max_ci_width"] for r in rows)
    n = [r[k] for r in rows for k in ("n_geometry", "n_parameters")]
    used = ", ".join(f"{c} {d[1:] if d[:1] in 'LR' else d}" for d, c in sorted(codes.items(), key=lambda x: x[1])
                     if c != d)
    import textwrap

    fig.suptitle(f"Sensitivity of moment arms (P_WO, P_WI) and moments (F_max ... α_o); N = {min(n)}-{max(n)}, "
                 f"widest 95 % interval of any index {widest:.4f}"
                 + ("\n" + "\n".join(textwrap.wrap(f"DoFs: {used}", 170)) if used else ""), fontsize=8)
    write_png(fig, folder / f"{stem}.png", dpi=110)
