"""Trunk springs stage: passive stiffness and damping about the rest pose for the DoFs no muscle spans
(the spine, the neck, the head and the tail of the mouse).

The model has no trunk muscles, so nothing but the joint limits would hold the trunk: it sags onto
its limits under its own weight. A mouse holds its back by tonic muscle action and its ligaments;
no measurement of either exists for this skeleton. The springs are therefore derived from what they
must do: each joint's spring holds the gravity load the joint carries at rest as a cantilever (the
torque of everything it moves, about its axis) within `hold_deg` of the rest angle,

    K_joint = max over the joint's DoFs of |tau_gravity| / hold,

one K for every DoF of a joint (a vertebra is about as stiff in bending and torsion as in flexion;
the gravity load is on flexion alone), floored at `min_stiffness`; and each DoF is damped at
`damping_ratio` of critical on its own axis inertia at rest, B = 2 zeta sqrt(K I). The cantilever
load over-states the load of a trunk that stands on its paws (a bridge between them), so the springs
err stiff. The values go into `model.springs` (DoF -> stiffness, damping, reference angle) for the
writers: MuJoCo joint stiffness / springref / damping, OpenSim SpringGeneralizedForce, the URDF
sidecar.

Recipe (`simulation.trunk_springs`):

    trunk_springs:
      dofs: "^(Lumbar|Thoracic|Cervical|Head|Tail)[0-9]*_"
      hold_deg: 10.0
      min_stiffness: 1.0e-5     # N m / rad
      damping_ratio: 1.0
"""

from __future__ import annotations

import re

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.core.kinematics import Kinematics, axis_inertias, world_masses
from mbuild.core.model import Model

G = 9.81


def gravity_torques(model: Model, q: np.ndarray) -> dict[str, float]:
    """Each DoF's gravity torque at pose q with the root held as it stands (`model.placements`, else
    level): what the DoF carries as a cantilever: axis . sum over moved bodies of (com - axis point) x m g, gravity along -z."""
    kin = Kinematics(model)
    R, p, w, c = kin.forward(np.asarray(q, float)[None], dof_axes=True)
    mass, com, _ = world_masses(model, kin, R[0], p[0])
    g = np.array([0.0, 0.0, -G]) if model.gravity is None else np.asarray(model.gravity, float)
    placed = model.placements.get("rest")
    if placed is not None:  # the standing root is pitched: gravity in its frame
        from scipy.spatial.transform import Rotation

        w_, x_, y_, z_ = placed[3:7]
        g = Rotation.from_quat([x_, y_, z_, w_]).as_matrix().T @ g
    moved = kin.ancestry()  # (B, D)
    axes, centres = w[0], c[0]
    force = mass[:, None] * g[None]  # (B, 3)
    torque = np.cross(com[None] - centres[:, None, :], force[None])  # (D, B, 3)
    tau = (np.einsum("dbk,dk->db", torque, axes) * moved.T).sum(axis=1)
    return dict(zip(kin.dof_names, tau.tolist()))


def derive(model: Model, cfg: dict, min_inertia: float = 0.0, file: str | None = None) -> dict:
    """Fill `model.springs` from the recipe's `simulation.trunk_springs`; returns a summary.
    `min_inertia`: the engines' floor on a DoF's inertia (MuJoCo's armature raises it there), which
    the damping is taken against."""
    rx = re.compile(cfg["dofs"])
    hold = np.radians(float(cfg.get("hold_deg", 10.0)))
    k_min = float(cfg.get("min_stiffness", 0.0))
    zeta = float(cfg.get("damping_ratio", 1.0))
    rest = model.pose_vector(model.poses.get("rest", {}))
    tau = gravity_torques(model, rest)
    inertia = axis_inertias(model, rest)
    index = {n: i for i, n in enumerate(model.dof_names())}
    model.springs = {}
    for j in model.ordered_joints():
        dofs = [d for d in j.dofs if rx.search(d.name) and d.kind == "hinge"]
        if not dofs:
            continue
        K = max(k_min, max(abs(tau[d.name]) for d in dofs) / hold)
        for d in dofs:
            I = max(inertia[d.name], min_inertia)
            model.springs[d.name] = (K, 2.0 * zeta * np.sqrt(K * I), float(rest[index[d.name]]))
    if not model.springs:
        raise MbuildError(f"no DoF matches {cfg['dofs']!r}", file=file, key="simulation.trunk_springs.dofs")
    K = np.array([v[0] for v in model.springs.values()])
    return {"dofs": len(model.springs), "stiffness_N_m_per_rad": {"min": float(K.min()), "max": float(K.max())},
            "hold_deg": float(np.degrees(hold)), "damping_ratio": zeta}
