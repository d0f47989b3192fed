"""Activate one forelimb muscle in pybullet and watch the elbow move the way its moment arm says.

    .venv/bin/python examples/pybullet_elbow.py [build/mouse] [R_BBS]

The right forelimb (Thoracic1 fixed, scapula to digits) is cut out of the built URDF: pybullet
3.2.7 cannot report the state of the whole 225-link mouse."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from mbuild.backends import urdf
from mbuild.apps.runtime.pybullet_muscles import MuscleRuntime


def run(build_dir: Path, muscle: str, steps: int = 200, dt: float = 1e-4) -> dict:
    client = pb.connect(pb.DIRECT)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            part = Path(tmp) / "forelimb.urdf"
            part.write_bytes(urdf.subtree(build_dir / "mouse.urdf", "Thoracic1", "RScapula"))
            uid = pb.loadURDF(str(part), useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=client)
        pb.setGravity(0, 0, 0, physicsClientId=client)
        pb.setTimeStep(dt, physicsClientId=client)
        joints = {pb.getJointInfo(uid, i, physicsClientId=client)[1].decode(): i
                  for i in range(pb.getNumJoints(uid, physicsClientId=client))}
        # pybullet motorises every joint by default; the muscles alone should move this limb
        pb.setJointMotorControlArray(uid, list(joints.values()), pb.VELOCITY_CONTROL,
                                     forces=[0.0] * len(joints), physicsClientId=client)
        elbow = joints["RElbow_flexion"]
        start = 0.5 * sum(pb.getJointInfo(uid, elbow, physicsClientId=client)[8:10])
        pb.resetJointState(uid, elbow, start, physicsClientId=client)
        runtime = MuscleRuntime(pb, uid, build_dir / "mouse.muscles.yaml", client, names=[muscle])
        q0 = pb.getJointState(uid, elbow, physicsClientId=client)[0]
        for _ in range(steps):
            runtime.step(1.0, dt)
            pb.stepSimulation(physicsClientId=client)
        q1 = pb.getJointState(uid, elbow, physicsClientId=client)[0]
    finally:
        pb.disconnect(client)
    return {"start_rad": q0, "end_rad": q1, "seconds": steps * dt}


def predicted_direction(recipe_path: Path, muscle: str, q_elbow: float) -> float:
    """-dl/dq at the start pose from mbuild's kinematics: the direction the elbow should move."""
    from mbuild.inputs import recipe
    from mbuild.stages import pipeline
    from mbuild.core.kinematics import Kinematics, MusclePaths

    model, _, _ = pipeline.load(recipe_path)
    names = model.dof_names()
    q = np.zeros(len(names))
    q[names.index("RElbow_flexion")] = q_elbow
    _, dL = MusclePaths(Kinematics(model), [model.muscles[muscle]]).lengths_and_derivatives(q)
    return float(-dL[0, 0, names.index("RElbow_flexion")])


if __name__ == "__main__":
    build_dir = Path(sys.argv[1] if len(sys.argv) > 1 else "build/mouse")
    muscle = sys.argv[2] if len(sys.argv) > 2 else "R_BBS"
    r = run(build_dir, muscle)
    pred = predicted_direction(Path(__file__).resolve().parents[1] / "recipes" / "mouse.yaml", muscle, r["start_rad"])
    moved = r["end_rad"] - r["start_rad"]
    print(f"{muscle}: elbow {np.degrees(r['start_rad']):.2f} -> {np.degrees(r['end_rad']):.2f} deg "
          f"({np.degrees(moved):+.2f}); moment arm -dl/dq = {pred * 1e3:+.3f} mm predicts "
          f"{'flexion (+)' if pred > 0 else 'extension (-)'}: {'agrees' if np.sign(moved) == np.sign(pred) else 'DISAGREES'}")
