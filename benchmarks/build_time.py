"""Cold build and no-op rebuild of the mouse, beside the time the engines themselves take to load
the outputs (measured in the same run), printed as ratios.

    .venv/bin/python benchmarks/build_time.py
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def phases(lines: list[tuple[float, str]], total: float) -> list[tuple[str, float]]:
    """Wall time from each progress line the build prints ("stage: ...") to the next, summed by
    stage (validation by step): where a cold build spends its time. Other lines (an engine's banner,
    the summary) belong to the phase they appear in."""
    out: dict[str, float] = {}
    marks = [(0.0, "start-up (imports, recipe)")]
    for t, text in lines:
        if re.match(r"[a-z_]+: ", text) and not text.startswith("built "):
            name = text.split(",")[0] if text.startswith("validate:") else text.split(":")[0]
            marks.append((t, name[:70]))
        elif text.startswith("built "):
            marks.append((t, "summary, exit"))
    marks.append((total, ""))
    for (t, name), (t_next, _) in zip(marks, marks[1:]):
        out[name] = out.get(name, 0.0) + t_next - t
    return sorted(out.items(), key=lambda kv: -kv[1])


def main() -> None:
    out = Path(tempfile.mkdtemp()) / "mouse"
    # a cold build: its own empty stage cache, so the hindlimb and Appendix C stages run too
    env = {**os.environ, "MBUILD_CACHE": str(out.parent / "cache"), "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "mbuild.cli", "build", "recipes/mouse.yaml", "--out", str(out)]
    lines: list[tuple[float, str]] = []

    def build():
        lines.clear()
        t0 = time.perf_counter()
        with subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=env) as p:
            for line in p.stdout:
                lines.append((time.perf_counter() - t0, line.strip()))
        if p.returncode:
            sys.exit("".join(f"{text}\n" for _, text in lines) + f"build failed ({p.returncode})")

    import resource

    def cpu():
        r = resource.getrusage(resource.RUSAGE_CHILDREN)
        return r.ru_utime + r.ru_stime

    cpu0 = cpu()
    cold = timed(build)
    cold_cpu = cpu() - cpu0  # the build and its worker process, both cores: robust to other load
    cold_phases = phases(lines[:], cold)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # kB on Linux
    noop = timed(build)

    import mujoco
    import pybullet as pb

    from mbuild.engines.opensim import quiet_opensim

    opensim = quiet_opensim()
    load_mj = timed(lambda: mujoco.MjModel.from_xml_path(str(out / "mouse.xml")))
    load_os = timed(lambda: opensim.Model(str(out / "mouse.osim")).initSystem())

    def load_pb():
        c = pb.connect(pb.DIRECT)
        pb.loadURDF(str(out / "mouse.urdf"), physicsClientId=c)
        pb.disconnect(c)

    load_pybullet = timed(load_pb)
    print(f"cold build (all stages + validation) {cold:7.2f} s   (CPU {cold_cpu:.2f} s, peak memory {peak_mb:.0f} MB)")
    print(f"no-op rebuild                        {noop:7.2f} s   ({cold / noop:.0f}x faster than cold)")
    print(f"MuJoCo compile of mouse.xml          {load_mj:7.2f} s   (cold build = {cold / load_mj:.1f}x)")
    print(f"OpenSim load + initSystem            {load_os:7.2f} s   (cold build = {cold / load_os:.1f}x)")
    print(f"pybullet loadURDF                    {load_pybullet:7.2f} s   (cold build = {cold / load_pybullet:.1f}x)")
    print("cold build by phase (wall s, from the build's progress lines):")
    for name, t in cold_phases:
        if t >= 0.05:
            print(f"  {t:6.2f}  {name}")
    shutil.rmtree(out.parent, ignore_errors=True)


if __name__ == "__main__":
    main()
