"""Regenerate the README's figures from the built models and the examples (the validation summary
and the simulation block), so that the numbers there are the code's as it is, never typed by hand.

    .venv/bin/python examples/simulation_figures.py [--readme docs/simulation.md] [--summary docs/report.md] [--images docs/img]

It runs the whole-body drop in each engine (`mbuild.apps.simulate`), the muscle-driven elbow examples,
renders the mouse standing under the stand controller in MuJoCo (offscreen, EGL), and rewrites the block between the README's
`<!-- simulation:begin -->` and `<!-- simulation:end -->` markers."""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- simulation:begin -->", "<!-- simulation:end -->"
SUMMARY = "<!-- summary:begin -->", "<!-- summary:end -->"


def example(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def drops(folders: dict[str, Path]) -> list[dict]:
    from mbuild.apps.simulate import run

    plan = [("mujoco", 2.0, None), ("mujoco", 0.5, "random:0.3:0.05"), ("pybullet", 2.0, None),
            ("pybullet", 0.5, "random:0.3:0.05"), ("opensim", 0.05, None)]
    rows = []
    for engine, seconds, excite in plan:
        if not folders[engine].is_dir():
            continue
        r = run(folders[engine], engine, seconds, excite, log=lambda s: None)
        rows.append({"engine": engine, "file": Path(r.model).name, "seconds": seconds, "excite": excite or "rest (0.01)",
                     "step": r.timestep, "warnings": r.warnings, "finite": r.finite, "excess": r.max_limit_excess_deg,
                     "worst": r.worst_joint, "speed": r.mean_link_speed_m_s, "contacts": r.contacts,
                     "rtf": r.realtime_factor, "stable": r.stable})
        print(f"{engine} {seconds} s {excite}: {'stable' if r.stable else 'UNSTABLE'}", file=sys.stderr)
    return rows


def elbows(folders: dict[str, Path]) -> list[dict]:
    rows = []
    for engine, name, folder in (("MuJoCo", "mujoco_elbow", folders["mujoco"]),
                                 ("pybullet", "pybullet_elbow", folders["mujoco"]),
                                 ("OpenSim", "opensim_elbow", folders["opensim"])):
        if not (REPO / "examples" / f"{name}.py").is_file() or not folder.is_dir():
            continue
        mod = example(name)
        for muscle in ("R_BBS", "R_TBO"):
            r = mod.run(folder, muscle)
            rows.append({"engine": engine, "muscle": muscle, "start": np.degrees(r["start_rad"]),
                         "end": np.degrees(r["end_rad"]), "seconds": r.get("seconds")})
    return rows


def render(folder: Path, out: Path, work: Path) -> tuple[Path, dict]:
    """The mouse standing under its muscles (`simulate --controller stand`) at three instants, side by
    side: the rest keyframe, 1 s and 5 s. The run's initial state and controls are saved, and the
    pictures are drawn while replaying them, so the picture is of the replayable run."""
    import mujoco
    from PIL import Image

    from mbuild.apps.simulate import mujoco as sm
    from mbuild.apps.simulate import run
    from mbuild.apps.simulate.stand import replay
    from mbuild.engines.mujoco_render import offscreen_renderer

    traj = work / "stand.npz"
    res = run(folder, "mujoco", 5.0, None, log=lambda s: None, controller="stand", trajectory=traj)
    _, m = sm.load(folder)
    r = offscreen_renderer(m, (360, 480), folder)
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation, cam.distance = 20.0, -12.0, 0.22
    frames, todo = [], [1.0, 5.0]

    def shoot(d):
        cam.lookat[:] = [d.qpos[0], d.qpos[1], 0.02]
        r.update_scene(d, cam)
        frames.append(r.render())

    def observe(d):
        if todo and d.time >= todo[0] - 1e-9:
            todo.pop(0)
            shoot(d)

    with np.load(traj) as z:
        d0 = mujoco.MjData(m)
        d0.qpos[:], d0.qvel[:] = z["qpos0"], z["qvel0"]
        mujoco.mj_forward(m, d0)
        shoot(d0)
        replay(m, z["qpos0"], z["qvel0"], z["act0"], z["ctrl"], observe=observe)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(frames, axis=1)).save(out, optimize=True)
    row = {"engine": "mujoco", "file": Path(res.model).name, "seconds": 5.0, "excite": "by the stand controller",
           "step": res.timestep, "warnings": res.warnings, "finite": res.finite, "excess": res.max_limit_excess_deg,
           "worst": res.worst_joint, "speed": res.mean_link_speed_m_s, "contacts": res.contacts,
           "rtf": res.realtime_factor, "stable": res.passed}
    return out, row


def block(drop_rows, elbow_rows, image: Path | None) -> str:
    lines = [BEGIN, "", "Produced by `examples/simulation_figures.py` from the built models (do not edit by hand).", ""]
    if image is not None:
        lines += [f"![MuJoCo, the stand controller: the rest keyframe, 1 s and 5 s]({image.as_posix()})", ""]
    lines += ["| engine | file | run | step | verdict | warnings | worst beyond a range (after 50 ms) | mean link speed at the end | contacts at the end | realtime factor |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in drop_rows:
        step = f"{r['step'] * 1e3:.3g} ms" if r["step"] > 0 else "variable"
        lines.append(f"| {r['engine']} | {r['file']} | {r['seconds']:g} s, muscles {r['excite']} | {step} | "
                     f"{'stable' if r['stable'] else '**unstable**'} | {'; '.join(r['warnings']) or 'none'} | "
                     f"{r['excess']:.1f}° ({r['worst']}) | {r['speed']:.3g} m/s | {r['contacts']} | {r['rtf']:.2f} |")
    if elbow_rows:
        lines += ["", "Muscle-driven elbow, gravity off, one muscle fully excited, the others switched off:", "",
                  "| engine | muscle | elbow start | elbow end | after |", "|---|---|---|---|---|"]
        for r in elbow_rows:
            lines.append(f"| {r['engine']} | {r['muscle']} | {r['start']:.1f}° | {r['end']:.1f}° | {r['seconds'] * 1e3:.0f} ms |")
    lines += ["", "The realtime factors are this machine's, measured while the table was made; "
              "`benchmarks/simulate.py` measures them alone.", "", END]
    return "\n".join(lines)


def summary(folder: Path) -> str:
    """The build's validation summary, as `mbuild build` prints it, from its report."""
    import json

    from mbuild.report.validation import summary_lines

    results = json.loads((folder / "report" / "validation.json").read_text())
    return "\n".join([SUMMARY[0], "```", *summary_lines(results), "```", SUMMARY[1]])


def replace(text: str, markers: tuple[str, str], block_text: str) -> str:
    begin, end = markers
    if begin in text and end in text:
        return re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: block_text, text, flags=re.S)
    return text.rstrip("\n") + "\n\n" + block_text + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--readme", default=str(REPO / "docs" / "simulation.md"), help="the simulation block's file")
    ap.add_argument("--summary", default=str(REPO / "docs" / "report.md"), help="the validation summary's file")
    ap.add_argument("--images", default="docs/img")
    ap.add_argument("--mujoco", default=str(REPO / "build" / "mouse"))
    ap.add_argument("--pybullet", default=str(REPO / "build" / "mouse-pybullet"))
    ap.add_argument("--opensim", default=str(REPO / "build" / "mouse"))
    args = ap.parse_args()
    folders = {k: Path(getattr(args, k)) for k in ("mujoco", "pybullet", "opensim")}
    readme = Path(args.readme)
    import tempfile

    with tempfile.TemporaryDirectory() as work:
        image, stand_row = render(folders["mujoco"], REPO / args.images / "mujoco_stand.png", Path(work))
    image = Path(os.path.relpath(image, readme.resolve().parent))  # the link, from the page's folder
    text = block([stand_row, *drops(folders)], elbows(folders), image)
    readme.write_text(replace(readme.read_text(), (BEGIN, END), text))
    page = Path(args.summary)
    page.write_text(replace(page.read_text(), SUMMARY, summary(folders["mujoco"])))
    print(text)


if __name__ == "__main__":
    main()
