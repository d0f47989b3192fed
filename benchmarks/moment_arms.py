"""Moment arms of every muscle x spanned DoF pair over 25 poses each, by mbuild (analytic, batched),
by OpenSim (computeMomentArm) and by MuJoCo (mj_forward + ten_J), timed in one run.

    .venv/bin/python benchmarks/moment_arms.py [build/mouse]

Builds the mouse first if its outputs are missing. Model loading is outside the timings."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
N = 25


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "build" / "mouse"
    if not (out / "mouse.osim").is_file():
        subprocess.run([sys.executable, "-m", "mbuild.cli", "build", "recipes/mouse.yaml", "--out", str(out)],
                       cwd=REPO, check=True, capture_output=True)
    import mujoco

    from mbuild.inputs import recipe

    from mbuild.stages import pipeline
    from mbuild.core.kinematics import Kinematics, MusclePaths
    from mbuild.engines.opensim import quiet_opensim
    from mbuild.validate.muscles import cases, tendon_jacobian

    model, _, _ = pipeline.load(REPO / "recipes" / "mouse.yaml")
    names = model.dof_names()
    pairs = list(cases(model, N))
    kin = Kinematics(model)

    # mbuild: one batched call per muscle over all its DoFs' sweeps
    by_muscle: dict[str, list] = {}
    for m, dof, Q in pairs:
        by_muscle.setdefault(m.name, []).append((dof, Q))
    paths = {name: MusclePaths(kin, [model.muscles[name]]) for name in by_muscle}
    stacked = {name: np.concatenate([Q for _, Q in v]) for name, v in by_muscle.items()}
    cols = {name: np.repeat([names.index(d) for d, _ in v], N) for name, v in by_muscle.items()}

    def run_mbuild():
        res = {}
        for name, Q in stacked.items():
            _, dL = paths[name].lengths_and_derivatives(Q)
            res[name] = dL[np.arange(len(Q)), 0, cols[name]]
        return res

    run_mbuild()  # warm-up
    reps = 5
    t = time.perf_counter()
    for _ in range(reps):
        ours = run_mbuild()
    t_mbuild = (time.perf_counter() - t) / reps

    osim = quiet_opensim()
    om = osim.Model(str(out / "mouse.osim"))
    state = om.initSystem()
    coords, muscles = om.getCoordinateSet(), om.getMuscles()
    t = time.perf_counter()
    os_res = []
    for m, dof, Q in pairs:
        c, path = coords.get(dof), muscles.get(m.name).getGeometryPath()
        for q in Q[:, names.index(dof)]:
            c.setValue(state, float(q), False)
            om.realizePosition(state)
            os_res.append(-path.computeMomentArm(state, c))
        c.setValue(state, 0.0, False)
    t_opensim = time.perf_counter() - t

    mm = mujoco.MjModel.from_xml_path(str(out / "mouse.xml"))
    d = mujoco.MjData(mm)
    t = time.perf_counter()
    mj_res = []
    for m, dof, Q in pairs:
        tid, j = mm.tendon(m.name).id, mm.joint(dof)
        for q in Q[:, names.index(dof)]:
            d.qpos[:] = mm.qpos0
            d.qpos[j.qposadr[0]] = q
            mujoco.mj_forward(mm, d)
            mj_res.append(tendon_jacobian(mm, d, tid)[j.dofadr[0]])
    t_mujoco = time.perf_counter() - t

    ours_flat = np.concatenate([ours[name] for name in by_muscle])
    # reorder the engines' results (pair order) into mbuild's (muscle order)
    order = np.concatenate([[i for i, (m, _, _) in enumerate(pairs) if m.name == name] for name in by_muscle])
    idx = (order[:, None] * N + np.arange(N)).ravel()
    err_os = np.abs(np.array(os_res)[idx] - ours_flat).max()
    err_mj = np.abs(np.array(mj_res)[idx] - ours_flat).max()
    n = len(pairs) * N
    print(f"{len(pairs)} muscle-DoF pairs x {N} poses = {n} moment arms")
    print(f"mbuild   {t_mbuild * 1e3:9.2f} ms  ({t_mbuild / n * 1e6:7.2f} us each)")
    print(f"OpenSim  {t_opensim * 1e3:9.2f} ms  ({t_opensim / n * 1e6:7.2f} us each)  mbuild is {t_opensim / t_mbuild:7.1f}x faster; max |diff| {err_os:.1e} m")
    print(f"MuJoCo   {t_mujoco * 1e3:9.2f} ms  ({t_mujoco / n * 1e6:7.2f} us each)  mbuild is {t_mujoco / t_mbuild:7.1f}x faster; max |diff| {err_mj:.1e} m")


if __name__ == "__main__":
    main()
