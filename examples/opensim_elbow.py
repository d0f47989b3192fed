"""Activate one forelimb muscle in OpenSim and watch the elbow move the way its moment arm says.

    .venv/bin/python examples/opensim_elbow.py [build/mouse] [R_BBS]

The whole mouse (mouse.osim) floats with gravity off; every other muscle is switched off
(appliesForce false), because their passive forces would act too. The chosen DeGrooteFregly2016Muscle
gets excitation 1 from a PrescribedController, and the model is integrated for 50 ms with the
integrator the recipe chose (recorded in the file)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def run(build_dir: Path, muscle: str, seconds: float = 0.05) -> dict:
    import opensim as osim

    from mbuild.backends.osim import DEFAULTS, read_settings

    path = Path(build_dir) / f"{Path(build_dir).name}.osim"
    integ = {**DEFAULTS["integrator"], **read_settings(path).get("integrator", {})}
    osim.Logger.setLevelString("error")
    model = osim.Model(str(path))
    model.setGravity(osim.Vec3(0.0, 0.0, 0.0))
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).set_appliesForce(muscles.get(i).getName() == muscle)
    ctrl = osim.PrescribedController()
    ctrl.addActuator(muscles.get(muscle))
    ctrl.prescribeControlForActuator(muscle, osim.Constant(1.0))
    model.addController(ctrl)
    state = model.initSystem()
    elbow = model.getCoordinateSet().get("RElbow_flexion")
    elbow.setValue(state, 0.5 * (elbow.getRangeMin() + elbow.getRangeMax()))
    q0 = elbow.getValue(state)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(getattr(osim.Manager, f"IntegratorMethod_{integ['method']}"))
    manager.setIntegratorAccuracy(float(integ["accuracy"]))
    manager.setIntegratorMaximumStepSize(float(integ["max_step"]))
    state.setTime(0.0)
    manager.initialize(state)
    state = manager.integrate(seconds)
    return {"start_rad": q0, "end_rad": elbow.getValue(state), "seconds": state.getTime()}


if __name__ == "__main__":
    build_dir = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse")
    muscle = sys.argv[2] if len(sys.argv) > 2 else "R_BBS"
    r = run(build_dir, muscle)
    print(f"{muscle}: elbow {np.degrees(r['start_rad']):.2f} -> {np.degrees(r['end_rad']):.2f} deg in OpenSim "
          f"({r['seconds'] * 1e3:.0f} ms)")
