"""Speed and accuracy of `mbuild track` on the shared motion-capture clip (1800 frames, 34
keypoints), beside the machine's load: frames per second of the whole command (offset fit
included), serial and with 2 local Dask workers; the residuals on the frames the settings were
tuned on (0-1499) and on a held-back slice never looked at while tuning (1500-1799), with the
marker offsets fitted on 0-1499 only and then fixed.

    .venv/bin/python benchmarks/track.py [--build build/mouse] [--json out.json]

Goals (issue 17): median residual <= 2.5 mm, p95 <= 7 mm, >= 30 of 34 keypoints used, no joint
limit exceeded, >= 25 frames/s."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # the picture strip renders offscreen: chosen before mujoco loads

from mbuild.apps import track as app  # noqa: E402
from mbuild.apps import track_ik as ik  # noqa: E402
from mbuild.inputs.sources import MANIFEST, Manifest, data_root  # noqa: E402

CLIP = "mocap/mouse_mocap_frames_0000-1799.h5"
TUNED, HELD = (0, 1500), (1500, 1800)


def stats(R: np.ndarray) -> dict:
    return {"median_mm": float(np.nanmedian(R)), "p95_mm": float(np.nanpercentile(R, 95)),
            "frames": int(len(R))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build/mouse")
    ap.add_argument("--json", default=None)
    ap.add_argument("--clip", type=int, default=450, help="Dask clip length (frames)")
    args = ap.parse_args()
    path = Manifest(MANIFEST, data_root()).resolve(CLIP)
    out = {"load_before": os.getloadavg()[0], "cpus": os.cpu_count()}
    quiet = lambda s: None  # noqa: E731
    with tempfile.TemporaryDirectory(prefix="mbuild-track-") as tmp:
        for name, kw in (("serial", {}), ("dask_2_workers", {"clip": args.clip, "workers": 2})):
            t0 = time.perf_counter()
            s = app.run(Path(args.build), str(path), Path(tmp) / name, log=quiet, **kw)
            wall = time.perf_counter() - t0
            out[name] = {"wall_s": wall, "frames_per_s_wall": 1800 / wall, "frames_per_s_fit": s["frames_per_second"],
                         "median_mm": s["median_residual_mm"], "p95_mm": s["p95_residual_mm"],
                         "keypoints_used": s["keypoints_used"], "max_limit_excursion": s["max_limit_excursion"]}
            print(name, json.dumps(out[name]), flush=True)
        # tuned vs held back: offsets fitted on the tuned frames only, then the whole clip tracked
        model, kmap, kp, mm, names, _, T, lab, Y, W, _ = app.prepare(Path(args.build), path, None, None, log=quiet)
        tr = ik.Tracker(mm, np.array([m.weight for m in kmap.markers]), [names.index(n) for n in kmap.trunk])
        tr.fit_offsets(Y[TUNED[0]:TUNED[1]], W[TUNED[0]:TUNED[1]])
        Q = tr.track(Y, W)
        R = tr.residuals(Q, Y)
        out["tuned_frames_0_1499"] = stats(R[TUNED[0]:TUNED[1]])
        out["held_back_frames_1500_1799"] = stats(R[HELD[0]:HELD[1]])
        out["held_back_per_keypoint_median_mm"] = {n: float(np.median(R[HELD[0]:HELD[1], k])) for k, n in enumerate(names)}
        out["max_limit_excursion_all"] = mm.beyond_limits(Q)
    out["load_after"] = os.getloadavg()[0]
    print(json.dumps({k: v for k, v in out.items() if k != "held_back_per_keypoint_median_mm"}, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
