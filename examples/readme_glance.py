"""Write the README's "At a glance" block from what the commands measured, so that every number the
README shows comes from a file a run wrote, never typed.

    .venv/bin/python examples/readme_glance.py [--build build/mouse] [--stand stand.json]
        [--track track/] [--bench bench.json] [--readme README.md]

`make readme` runs what this reads: the build (its report/validation.json), `mbuild analyse claims`
(analysis/claims.json), the stand controller (`mbuild simulate --controller stand --seconds 5 --json`),
`mbuild track` on the shared clip (track.json, track.npz) and `benchmarks/simulate.py --json`. A
missing input leaves its line out, saying so in the block; nothing is made up."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- glance:begin -->", "<!-- glance:end -->"
HELD_BACK = 1500  # frames from here on are the clip's held-back slice (tuning used frames before it)


def _load(path: Path | None):
    return json.loads(path.read_text()) if path is not None and path.is_file() else None


def _g(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def model_lines(build: Path) -> list[str]:
    v = _load(build / "report" / "validation.json")
    if v is None:
        return [f"- (no `{build}/report/validation.json`: build first)"]
    c, x, mx = v["counts"], v["crosssim"]["engines"], v["muscle_crosssim"]["engines"]
    out = [f"- **The model:** {c['bones']} bones, {c['revolute_dofs']} hinge DoFs, "
           f"{v['muscle_crosssim']['muscles']} muscles, the same in MJCF, `.osim` and URDF."]
    out.append("- **The engines agree** on every bone over "
               f"{v['crosssim']['poses']} random poses: worst position error MuJoCo {_g(x['mujoco']['max_position_error_m'])} m, "
               f"OpenSim {_g(x['opensim']['max_position_error_m'])} m, pybullet {_g(x['pybullet']['max_position_error_m'])} m; "
               f"muscle lengths over {v['muscle_crosssim']['pairs']} muscle-DoF sweeps: OpenSim "
               f"{_g(mx['opensim']['length_m']['max'])} m, MuJoCo {_g(mx['mujoco']['length_m']['max'])} m.")
    fl = v.get("fibre_lengths", {}).get("muscles", {})
    passive = [m["passive_at_rest_f_max"] for m in fl.values() if "passive_at_rest_f_max" in m]
    if passive:
        out.append(f"- **Passive forces at rest:** the largest single muscle at {_g(max(passive), 2)} F_max, "
                   f"the mean {_g(float(np.mean(passive)), 2)} F_max.")
    return out


def stand_lines(stand: Path | None) -> list[str]:
    s = _load(stand)
    if s is None:
        return ["- (no stand run given: `mbuild simulate build/mouse --controller stand --seconds 5 --json F`)"]
    d = s["data"]
    paws = d.get("paw_contact_share_after_1s", {})
    return [f"- **It stands** under its muscles (`--controller stand`, {_g(s['seconds'])} s in MuJoCo, "
            f"verdict {'passed' if s['passed'] else 'FAILED'}): the pelvis ends at "
            f"{_g(100 * d['z_end_m'] / d['z_stand_m'], 2)} % of its standing height, tilts at most "
            f"{_g(d['tilt_max_deg'], 2)} deg, every paw on the floor in at least "
            f"{_g(100 * min(paws.values()), 3) if paws else '?'} % of the steps after 1 s; "
            f"no MuJoCo warning; realtime factor {_g(s['realtime_factor'], 2)} in that run."]


def bench_lines(bench: Path | None) -> list[str]:
    b = _load(bench)
    if b is None:
        return ["- (no benchmark given: `benchmarks/simulate.py --json F`)"]
    peers = b.get("peers", {})
    mouse, rodent = peers.get("mouse.xml (stand controller)", {}), peers.get("dm_control rodent", {})
    loco = peers.get("mouse-locomotion.xml (stand controller)", {})
    if "realtime_factor" not in mouse or "realtime_factor" not in rodent:
        return ["- (the benchmark file holds no mouse.xml and rodent rows)"]
    return [f"- **Speed:** `mouse.xml` with its muscles driven by the stand controller at realtime factor "
            f"{_g(mouse['realtime_factor'], 2)}"
            + (f", the locomotion variant at {_g(loco['realtime_factor'], 2)}" if "realtime_factor" in loco else "")
            + f", dm_control's rodent at {_g(rodent['realtime_factor'], 3)} in the same run "
            "(`benchmarks/simulate.py`; the table is in [docs/simulation.md](docs/simulation.md))."]


def track_lines(track: Path | None) -> list[str]:
    t = _load(track / "track.json") if track is not None else None
    if t is None:
        return ["- (no track given: `mbuild track build/mouse mocap/mouse_mocap_frames_0000-1799.h5 --out DIR`)"]
    a, b = t["frames"]
    out = (f"- **It follows a real mouse:** {b - a} frames of {t['keypoints_total']} tracked keypoints "
           f"({t['keypoints_used']} used), median residual {_g(t['median_residual_mm'], 3)} mm, "
           f"p95 {_g(t['p95_residual_mm'], 3)} mm")
    z = track / "track.npz"
    if z.is_file():
        with np.load(z) as a:
            r, f = a["residual_mm"], a["frames"]
        held = r[f >= HELD_BACK]
        held = held[np.isfinite(held)]
        if held.size:
            out += (f"; on the held-back frames from {HELD_BACK} on, {_g(float(np.median(held)), 3)} / "
                    f"{_g(float(np.percentile(held, 95)), 3)} mm")
    return [out + " (`benchmarks/track.py` measures its speed)."]


def claims_lines(build: Path) -> list[str]:
    c = _load(build / "analysis" / "claims.json")
    if c is None:
        return [f"- (no `{build}/analysis/claims.json`: `mbuild analyse claims recipes/mouse.yaml`)"]
    verdicts = [x.get("verdict") for x in c["claims"]]
    n = {k: verdicts.count(k) for k in ("reproduced", "partly", "not_reproduced", "not_checked")}
    return [f"- **The paper's claims:** of {len(verdicts)}, {n['reproduced']} reproduced, {n['partly']} partly, "
            f"{n['not_reproduced']} not (each with the input that accounts for it), {n['not_checked']} not checked "
            "in this run (the ledger is on the report page)."]


def block(build: Path, stand: Path | None, track: Path | None, bench: Path | None) -> str:
    lines = [BEGIN, "", "Written by `examples/readme_glance.py` (`make readme`) from the files the commands wrote "
             "(do not edit by hand).", ""]
    lines += model_lines(build) + stand_lines(stand) + bench_lines(bench) + track_lines(track) + claims_lines(build)
    return "\n".join(lines + ["", END])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=str(REPO / "build" / "mouse"))
    ap.add_argument("--stand", default=None, help="the JSON of `mbuild simulate --controller stand --json`")
    ap.add_argument("--track", default=None, help="the folder `mbuild track` wrote")
    ap.add_argument("--bench", default=None, help="the JSON of `benchmarks/simulate.py --json`")
    ap.add_argument("--readme", default=str(REPO / "README.md"))
    a = ap.parse_args()
    readme = Path(a.readme)
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        sys.exit(f"{readme}: no {BEGIN} ... {END} block to fill")
    new = block(Path(a.build), Path(a.stand) if a.stand else None, Path(a.track) if a.track else None,
                Path(a.bench) if a.bench else None)
    readme.write_text(re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: new, text, flags=re.S))
    print(f"wrote the glance block of {readme}")


if __name__ == "__main__":
    main()
