"""Cold build and no-op rebuild of the mouse, beside the time the engines themselves take to load
the outputs (measured in the same run), printed as ratios.

    .venv/bin/python benchmarks/build_time.py
"""

from __future__ import annotations

import os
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


def main() -> None:
    out = Path(tempfile.mkdtemp()) / "mouse"
    # a cold build: its own empty stage cache, so the hindlimb and Appendix C stages run too
    env = {**os.environ, "MBUILD_CACHE": str(out.parent / "cache")}
    cmd = [sys.executable, "-m", "mbuild.cli", "build", "recipes/mouse.yaml", "--out", str(out)]

    def build():
        subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, env=env)

    import resource

    cold = timed(build)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # kB on Linux
    noop = timed(build)

    import mujoco
    import pybullet as pb

    from mbuild.validate.crosssim import quiet_opensim

    opensim = quiet_opensim()
    load_mj = timed(lambda: mujoco.MjModel.from_xml_path(str(out / "mouse.xml")))
    load_os = timed(lambda: opensim.Model(str(out / "mouse.osim")).initSystem())

    def load_pb():
        c = pb.connect(pb.DIRECT)
        pb.loadURDF(str(out / "mouse.urdf"), physicsClientId=c)
        pb.disconnect(c)

    load_pybullet = timed(load_pb)
    print(f"cold build (all stages + validation) {cold:7.2f} s   (peak memory {peak_mb:.0f} MB)")
    print(f"no-op rebuild                        {noop:7.2f} s   ({cold / noop:.0f}x faster than cold)")
    print(f"MuJoCo compile of mouse.xml          {load_mj:7.2f} s   (cold build = {cold / load_mj:.1f}x)")
    print(f"OpenSim load + initSystem            {load_os:7.2f} s   (cold build = {cold / load_os:.1f}x)")
    print(f"pybullet loadURDF                    {load_pybullet:7.2f} s   (cold build = {cold / load_pybullet:.1f}x)")
    shutil.rmtree(out.parent, ignore_errors=True)


if __name__ == "__main__":
    main()
