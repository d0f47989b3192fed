"""Long recordings on Dask: the clip is cut into overlapping clips, each fitted on a worker (with
the marker offsets already fixed, so every clip solves the same problem), then stitched: across each
overlap the pose blends linearly from the earlier clip to the later one (joint angles linearly, the
root's quaternion by normalised interpolation), so the seam has no jump and each clip's cold start
(its first frames) is weighted least. A local cluster by default, or --scheduler ADDRESS."""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from mbuild.engines.mujoco_markers import MarkerModel
from mbuild.apps import track_ik as ik


def fit_clip(model: str, bodies: list[str], offsets: np.ndarray, weights: np.ndarray, trunk: list[int],
             settings: ik.Settings, Y: np.ndarray, W: np.ndarray) -> np.ndarray:
    """One clip on one worker: per-frame IK from a cold start at its first frame."""
    with threadpool_limits(1):
        mm = MarkerModel(model, bodies, offsets)
        return ik.Tracker(mm, weights, trunk, settings).track(Y, W)


def clips(n: int, length: int, overlap: int) -> list[tuple[int, int]]:
    step = max(1, length - overlap)
    out, a = [], 0
    while True:
        b = min(n, a + length)
        out.append((a, b))
        if b >= n:
            return out
        a += step


def stitch(parts: list[tuple[int, int, np.ndarray]], n: int, quat: slice | None) -> np.ndarray:
    Q = np.zeros((n, parts[0][2].shape[1]))
    Q[parts[0][0]:parts[0][1]] = parts[0][2]
    end = parts[0][1]
    for a, b, q in parts[1:]:
        ov = end - a  # frames shared with what is already placed
        new = q.copy()
        if ov > 0:
            alpha = (np.arange(ov) + 1.0) / (ov + 1.0)
            old = Q[a:end]
            mix = (1 - alpha)[:, None] * old + alpha[:, None] * new[:ov]
            if quat is not None:
                qa, qb = old[:, quat], new[:ov, quat]
                sign = np.sign(np.sum(qa * qb, axis=1, keepdims=True))
                sign[sign == 0] = 1.0
                qm = (1 - alpha)[:, None] * qa + alpha[:, None] * sign * qb
                mix[:, quat] = qm / np.linalg.norm(qm, axis=1, keepdims=True)
            new[:ov] = mix
        Q[a:b] = new
        end = b
    return Q


def track_parallel(model, bodies, offsets, weights, trunk, settings, Y, W, clip: int, scheduler: str | None,
                   workers: int = 2, log=print, overlap: int | None = None) -> np.ndarray:
    from dask.distributed import Client, LocalCluster, as_completed  # noqa: PLC0415 - heavy, only here

    overlap = overlap if overlap is not None else max(10, clip // 5)
    spans = clips(len(Y), clip, overlap)
    log(f"dask: {len(spans)} clips of {clip} frames, {overlap} overlapping, on "
        f"{scheduler or f'a local cluster of {workers} workers'}")
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(fit_clip, str(model), list(bodies), offsets, weights, list(trunk), settings,
                                 Y[a:b], W[a:b], pure=False) for a, b in spans]
        done = 0
        for _ in as_completed(futures):
            done += 1
            log(f"  clip {done}/{len(spans)} fitted")
        results = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    mm = MarkerModel(model, bodies, offsets)
    quat = None
    if mm.free_jnt is not None:
        a = int(mm.m.jnt_qposadr[mm.free_jnt])
        quat = slice(a + 3, a + 7)
    Q = stitch([(a, b, q) for (a, b), q in zip(spans, results)], len(Y), quat)
    return np.stack([mm.clamp(q) for q in Q])
