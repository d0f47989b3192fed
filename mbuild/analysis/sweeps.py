"""What Figs 7, 10 and 11 share: one DoF swept across its range with every other DoF at the rest
pose (the paper's "default pose"), the signed moment arm and the isometric moment at a = 1.

Signs: the moment arm is reported as -dl/dq (OpenSim's computeMomentArm), so that a positive
value turns the DoF towards larger q, and so does a positive moment F_t * (-dl/dq): tension
shortens the muscle."""

from __future__ import annotations

import numpy as np

from mbuild.core import muscle as hill
from mbuild.core.kinematics import Kinematics, MusclePaths
from mbuild.core.model import Model

# Below this a moment arm is numerically zero: the engines agree on moment arms to 1e-9 m (the
# cross-simulator check), so a smaller value says nothing about the muscle's function.
ZERO_ARM = 1e-9


def rest_pose(model: Model) -> np.ndarray:
    return model.pose_vector(model.poses.get("rest", {}))


def sweep_at_rest(model: Model, dof: str, n: int) -> np.ndarray:
    """(n, D) poses: `dof` across its range, the other DoFs at the rest pose."""
    d = next(x for x in model.dofs() if x.name == dof)
    Q = np.repeat(rest_pose(model)[None], n, axis=0)
    Q[:, model.dof_names().index(dof)] = np.linspace(d.lower, d.upper, n)
    return Q


def arm_and_moment(kin: Kinematics, m, dof: str, Q: np.ndarray, curves=hill.PAPER_CURVES):
    """Signed moment arm (m), moment at a = 1 isometric (N m) and tendon force (N) at poses Q."""
    L, dL = MusclePaths(kin, [m]).lengths_and_derivatives(Q)
    arm = -dL[:, 0, kin.dof_names.index(dof)]
    F = hill.tendon_force(1.0, L[:, 0], 0.0, m.f_max, m.l_opt, m.l_slack, m.pennation, curves=curves)
    return arm, F * arm, F


def right_side(model: Model) -> list:
    """The right side's muscles: the left ones are their mirror images and act alike."""
    return [m for n, m in model.muscles.items() if n.startswith("R_")]
