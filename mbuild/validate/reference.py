"""The reference model read by mbuild against OpenSim on the same file: path lengths of the muscles
that do not wrap (mbuild's polyline is exact for them), over poses inside the coordinates' ranges."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.core.model import Model
from mbuild.engines.opensim import quiet_opensim


def opensim_lengths(path: Path, model: Model, muscles: list[str], Q: np.ndarray) -> np.ndarray:
    osim = quiet_opensim()
    om = osim.Model(str(path))
    state = om.initSystem()
    coords = [om.getCoordinateSet().get(n) for n in model.dof_names()]
    for c in coords:
        c.setLocked(state, False)
    paths = [om.getMuscles().get(n).getGeometryPath() for n in muscles]
    out = np.empty((len(Q), len(muscles)))
    for k, q in enumerate(Q):
        for c, v in zip(coords, q):
            c.setValue(state, float(v), False)
        om.realizePosition(state)
        out[k] = [p.getLength(state) for p in paths]
    return out


def check_reader(path: Path, model: Model, n_poses: int = 200, seed: int = 0) -> dict:
    """Worst |l_mbuild - l_OpenSim| of the non-wrapping muscles over random poses in the ranges."""
    plain = [m for m in model.muscles.values() if not m.wraps]
    Q = model.random_poses(n_poses, seed)
    ours = MusclePaths(Kinematics(model), plain).lengths(Q)
    ref = opensim_lengths(path, model, [m.name for m in plain], Q)
    err = np.abs(ours - ref)
    worst = np.unravel_index(np.argmax(err), err.shape)
    return {"muscles": len(plain), "poses": n_poses, "max_length_error_m": float(err.max()),
            "worst": plain[worst[1]].name}
