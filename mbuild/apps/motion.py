"""`mbuild analyse motion DIR` (DIR from `mbuild track`): along the tracked motion,
- inverse dynamics: MuJoCo's mj_inverse on Savitzky-Golay smoothed qpos with qvel and qacc by
  central differences (engines/mujoco_motion.py); joint moments, and the residual force and moment
  at the free root as fractions of body weight (and of body weight x nose-to-tail-base length);
- muscle states: MTU length, normalised fibre length and velocity (rigid tendon, constant fibre
  thickness: mbuild.muscle), passive fibre force: the spindle-like (l_m, v_m) and Golgi-like
  (tendon force) signals;
- static optimisation: per frame, the limb muscles' activations in [0, 1] that reproduce the ID
  moments of the limb DoFs (scipy lsq_linear, a small penalty on activation), the unexplained
  moment reported.
Outputs into DIR/motion/ (stamped, swapped in whole): motion.npz, CSV tables, PNG plots, motion.json."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import lsq_linear
from threadpoolctl import threadpool_limits

from mbuild.core import files as atomic
from mbuild.core import muscle as hill
from mbuild.core.figures import pyplot, write_csv, write_png
from mbuild.engines import mujoco_motion as eng
from mbuild.core.errors import MbuildError

STAMP = ".mbuild-stamp"
SMOOTH_WINDOW = 9  # frames (0.09 s at 100 frames/s): keeps the limbs' ~5-10 Hz stepping, drops the tracker's frame-to-frame jitter
SO_PENALTY = 1e-3  # weight of sum(a^2) against the moment error (relative to the moments' scale): picks one activation set among equals


def _sidecar(model: Path) -> dict:
    p = model.with_name(model.stem + ".muscles.yaml")
    if not p.is_file():
        raise MbuildError("no muscle sidecar beside the model (the build writes NAME.muscles.yaml)", file=p)
    return yaml.safe_load(p.read_text())["muscles"]


def run(folder: Path, rate: float | None = None, window: int = SMOOTH_WINDOW, log=print) -> dict:
    with threadpool_limits(1):  # small matrices per frame: BLAS threads only contend
        return _run(Path(folder), rate, window, log)


def _run(folder: Path, rate: float | None, window: int, log) -> dict:
    npz = folder / "track.npz"
    if not npz.is_file():
        raise MbuildError("no track.npz: run `mbuild track ... --out DIR` first", file=folder)
    t0 = time.perf_counter()
    d = np.load(npz)
    model = Path(str(d["model"]))
    if not model.is_absolute():
        model = folder / model
    Q = d["qpos"]
    if len(Q) < 5:
        raise MbuildError(f"{len(Q)} frames: at least 5 are needed to differentiate", file=npz)
    rate = float(rate or d["rate_hz"])
    rate_note = "--rate" if rate != float(d["rate_hz"]) else "track.json rate_hz (see its rate_source)"
    muscles = _sidecar(model)
    m = eng.load(model)
    Qs, V, A = eng.smooth(m, Q, rate, window)
    log(f"motion: {len(Q)} frames at {rate:g} frames/s, smoothed over {window} frames; inverse dynamics ...")
    res = eng.along(model, Qs, V, A)
    BW = res["mass"] * res["gravity"]
    names = list(d["keypoint_names"])
    Y = d["keypoints_world"]
    L = float(np.median(np.linalg.norm(Y[:, names.index("Nose")] - Y[:, names.index("TTI")], axis=1))) \
        if "Nose" in names and "TTI" in names else 0.1
    rd = res["root_dofs"]
    Fr = res["qfrc"][:, rd[:3]] if rd else np.zeros((len(Q), 3))
    Mr = res["qfrc"][:, rd[3:]] if rd else np.zeros((len(Q), 3))
    f_bw = np.linalg.norm(Fr, axis=1) / BW
    m_bwl = np.linalg.norm(Mr, axis=1) / (BW * L)
    log(f"  root residual force: median {np.median(f_bw):.2f} BW (p95 {np.percentile(f_bw, 95):.2f}); "
        f"moment median {np.median(m_bwl):.3f} BW x body length")
    # muscle states
    mus = res["muscles"]
    P = {k: np.array([float(muscles[n][k]) for n in mus]) for k in ("f_max", "l_opt", "l_slack", "pennation", "v_max")}
    alpha0 = np.radians(P["pennation"])
    lm, cos_a = hill.fibre_geometry(res["lmt"], P["l_opt"], P["l_slack"], alpha0)
    ln = lm / P["l_opt"]
    vn = res["vmt"] * cos_a / (P["v_max"] * P["l_opt"])  # fibre speed in v_max (l_opt/s)
    f_pas = P["f_max"] * hill.passive_force_length(ln) * cos_a  # along the tendon
    f_act = P["f_max"] * hill.active_force_length(ln) * hill.force_velocity(vn) * cos_a  # per unit activation
    # static optimisation over the limb DoFs
    groups = np.array([muscles[n].get("group", "") for n in mus])
    limb = np.isin(groups, ["forelimb", "hindlimb"])
    arm = res["arm"]
    dofs = np.where(np.abs(arm[:, limb]).max(axis=(0, 1)) > 1e-6)[0]
    dofs = np.array([i for i in dofs if i not in rd], dtype=int)
    tau = res["qfrc"][:, dofs]
    act = np.zeros((len(Q), int(limb.sum())))
    unexplained = np.zeros_like(tau)
    scale = max(float(np.median(np.abs(tau))), 1e-9)
    log(f"  static optimisation: {int(limb.sum())} limb muscles, {len(dofs)} limb DoFs ...")
    un_active = np.zeros_like(tau)  # the same without the passive fibre forces (a diagnostic)
    pen = np.sqrt(SO_PENALTY) * np.eye(int(limb.sum()))
    zeros = np.zeros(int(limb.sum()))
    for f in range(len(Q)):
        R = arm[f][np.ix_(limb, dofs)].T  # DoFs x muscles
        Am = R * f_act[f, limb]
        Aa = np.vstack([Am / scale, pen])
        for b, store, keep in ((tau[f] - R @ f_pas[f, limb], unexplained, True), (tau[f], un_active, False)):
            sol = lsq_linear(Aa, np.concatenate([b / scale, zeros]), bounds=(0.0, 1.0), method="bvls")
            store[f] = b - Am @ np.clip(sol.x, 0.0, 1.0)
            if keep:
                act[f] = np.clip(sol.x, 0.0, 1.0)  # bvls may return -1e-17
    tau_rms = np.sqrt(np.mean(tau ** 2, axis=1))
    un_rms = np.sqrt(np.mean(unexplained ** 2, axis=1))
    frac = float(np.sum(un_rms) / max(np.sum(tau_rms), 1e-12))
    frac_act = float(np.sum(np.sqrt(np.mean(un_active ** 2, axis=1))) / max(np.sum(tau_rms), 1e-12))
    pas_rms = np.sqrt(np.mean(np.einsum("fmd,fm->fd", arm[:, limb][:, :, dofs], f_pas[:, limb]) ** 2, axis=1))
    log(f"  unexplained limb moment: {100 * frac:.1f} % of the ID moments (RMS over DoFs, summed over frames); "
        f"{100 * frac_act:.1f} % without the passive fibre forces, whose moments are "
        f"{np.sum(pas_rms) / max(np.sum(tau_rms), 1e-12):.1f} x the ID moments")
    summary = {
        "frames": len(Q), "rate_hz": rate, "rate_source": rate_note,
        "differentiation": f"Savitzky-Golay (window {window} frames, cubic) on qpos; qvel by central differences "
                           "(mj_differentiatePos over 2 frames), qacc by central differences of qvel",
        "body_weight_N": BW, "body_length_m": L,
        "root_force_BW": {"median": float(np.median(f_bw)), "p95": float(np.percentile(f_bw, 95)),
                          "max": float(f_bw.max())},
        "root_moment_BW_x_length": {"median": float(np.median(m_bwl)), "p95": float(np.percentile(m_bwl, 95))},
        "root_residual_why": "no ground reaction force is measured: the residual at the root stands for the "
                             "floor's support (about 1 BW when standing) plus tracking noise amplified by two "
                             "differentiations; its moment is about the root body's origin (the pelvis), where "
                             "the weight, acting at the centre of mass well ahead of the pelvis, has a lever arm "
                             "of about 0.4 body lengths",
        "static_optimisation": {"muscles": int(limb.sum()), "dofs": len(dofs), "unexplained_fraction": frac,
                                "unexplained_fraction_without_passive": frac_act,
                                "passive_moment_over_id_moment": float(np.sum(pas_rms) / max(np.sum(tau_rms), 1e-12)),
                                "why": "the limbs swing free in ID (no ground reaction force), so their ID moments are "
                                       "small (limb inertia and weight), while at the tracked crouched poses some hip "
                                       "muscles' fibres reach 1.5 l_opt and their passive forces (up to N) give moments "
                                       "the antagonists cannot cancel within a <= 1",
                                "saturated_fraction": float(np.mean(act > 0.99))},
        "mujoco_warnings": res["warnings"], "seconds": time.perf_counter() - t0,
    }
    out = folder / "motion"
    if out.exists() and any(out.iterdir()) and not (out / STAMP).is_file():
        raise MbuildError("exists and was not written by mbuild", file=out)
    staging = Path(tempfile.mkdtemp(prefix=".motion.staging-", dir=folder))
    os.chmod(staging, 0o755)
    try:
        np.savez_compressed(staging / "motion.npz", qpos=Qs, qvel=V, qacc=A, qfrc_inverse=res["qfrc"],
                            dofs=np.array(res["dofs"]), muscles=np.array(mus), l_mt=res["lmt"], v_mt=res["vmt"],
                            l_m_norm=ln, v_m_norm=vn, passive_force=f_pas, so_dofs=np.array(dofs),
                            so_muscles=np.array(mus)[limb], so_activation=act, so_unexplained=unexplained,
                            root_force_bw=f_bw, root_moment_bwl=m_bwl)
        t = np.arange(len(Q)) / rate
        write_csv([{"frame": i, "time_s": float(t[i]), "force_BW": float(f_bw[i]), "moment_BWxL": float(m_bwl[i]),
                    **{f"F{'xyz'[k]}_N": float(Fr[i, k]) for k in range(3)},
                    **{f"M{'xyz'[k]}_Nm": float(Mr[i, k]) for k in range(3)}} for i in range(len(Q))],
                  staging / "root_residual.csv")
        write_csv([{"frame": i, **{res["dofs"][j]: float(res["qfrc"][i, j]) for j in dofs}} for i in range(len(Q))],
                  staging / "id_limb_moments.csv")
        write_csv([{"muscle": n, "group": groups[k], "l_mt_min_mm": float(res["lmt"][:, k].min() * 1e3),
                    "l_mt_max_mm": float(res["lmt"][:, k].max() * 1e3), "l_m_norm_p5": float(np.percentile(ln[:, k], 5)),
                    "l_m_norm_p95": float(np.percentile(ln[:, k], 95)),
                    "v_m_norm_abs_p95": float(np.percentile(np.abs(vn[:, k]), 95)),
                    "passive_force_max_N": float(f_pas[:, k].max())} for k, n in enumerate(mus)],
                  staging / "muscle_states.csv")
        write_csv([{"frame": i, "unexplained_rms_Nm": float(un_rms[i]), "id_rms_Nm": float(tau_rms[i]),
                    **{n: float(act[i, k]) for k, n in enumerate(np.array(mus)[limb])}} for i in range(len(Q))],
                  staging / "static_optimisation.csv")
        _plots(staging, t, f_bw, m_bwl, res, dofs, ln, vn, mus, act, np.array(mus)[limb], tau_rms, un_rms)
        atomic.write_text(staging / "motion.json", json.dumps({k: v for k, v in summary.items() if k != "seconds"},
                                                              indent=1) + "\n")
        atomic.write_text(staging / STAMP, json.dumps({"schema": "mbuild-motion/1",
                                                       "files": atomic.manifest(staging)}, indent=1) + "\n")
        atomic.swap_in(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return summary


def _plots(folder, t, f_bw, m_bwl, res, dofs, ln, vn, mus, act, so_mus, tau_rms, un_rms) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(12, 7))
    ax[0, 0].plot(t, f_bw, lw=0.7, label="force / BW")
    ax[0, 0].plot(t, m_bwl, lw=0.7, label="moment / (BW x body length)")
    ax[0, 0].set_title("root residual (no ground reaction force measured)", fontsize=9)
    ax[0, 0].legend(fontsize=7)
    names = res["dofs"]
    for key in ("RKnee_flexion", "RHip_flexion", "RElbow_flexion", "RShoulder_flexion", "RAnkle_flexion"):
        if key in names and names.index(key) in dofs:
            ax[0, 1].plot(t, res["qfrc"][:, names.index(key)] * 1e3, lw=0.7, label=key)
    ax[0, 1].set_title("inverse dynamics: joint moments (mN m)", fontsize=9)
    ax[0, 1].legend(fontsize=7)
    for key in ("R_GA", "R_TA", "R_BBL", "R_TRIlong", "R_VL"):
        if key in mus:
            k = mus.index(key)
            ax[1, 0].plot(t, ln[:, k], lw=0.7, label=f"{key} l_m/l_opt")
    ax[1, 0].set_title("normalised fibre length (spindle-like signal)", fontsize=9)
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(t, tau_rms * 1e3, lw=0.7, label="ID moment RMS over limb DoFs")
    ax[1, 1].plot(t, un_rms * 1e3, lw=0.7, label="unexplained by the muscles")
    ax[1, 1].set_title("static optimisation (mN m)", fontsize=9)
    ax[1, 1].legend(fontsize=7)
    for a in ax.ravel():
        a.set_xlabel("time (s)")
    fig.tight_layout()
    write_png(fig, folder / "motion.png")
    fig, a = plt.subplots(figsize=(12, 6))
    im = a.imshow(act.T, aspect="auto", interpolation="nearest", vmin=0, vmax=1, extent=[t[0], t[-1], len(so_mus), 0])
    a.set_yticks(np.arange(len(so_mus)) + 0.5, so_mus, fontsize=4)
    a.set_xlabel("time (s)")
    a.set_title("static optimisation: limb muscle activations", fontsize=9)
    fig.colorbar(im)
    fig.tight_layout()
    write_png(fig, folder / "activations.png")
