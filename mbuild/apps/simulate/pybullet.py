"""pybullet engine for `mbuild simulate`: load `<folder>/<name>.urdf` (a URDF of fewer than 128 links,
e.g. recipes/mouse-pybullet.yaml's) and its muscle sidecar, put it at the rest pose with its lowest
point `drop_height` above a plane, motors off, and step it with the Hill muscles
(mbuild.apps.runtime.pybullet_muscles) and the ligament-like limit springs (mbuild.apps.runtime.pybullet_limits).

Settings come from the sidecar's `simulation:` (written from the recipe's `simulation.pybullet`):
timestep (default 0.001 s), activation (default 0.01), spring_max_omega_dt, drop_height (0.02 m),
engine_parameters (setPhysicsEngineParameter keywords, e.g. numSubSteps: the user's step stays
`timestep`, pybullet integrates it in numSubSteps internal steps with the muscle forces held),
dynamics / plane_dynamics (changeDynamics keywords for every link / the plane).
Keyword options override them: timestep, activation, drop, max_omega_dt, engine_parameters, dynamics,
plane_dynamics, springs (False: no springs, pybullet's hard limits everywhere), muscles (False: no
muscle forces), trace (a list that receives (t, worst excess rad, joint) every step)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from mbuild.core.errors import MbuildError
from mbuild.apps.simulate import Excitation, Result, model_file
from mbuild.apps.runtime.pybullet_limits import LimitSprings
from mbuild.apps.runtime.pybullet_muscles import MuscleRuntime
from mbuild.engines.pybullet import quiet_pybullet

SETTLE_S = 0.05  # limit excursions are counted after this time (the drop's first impact)
PYBULLET_MAX_LINKS = 127  # pybullet 3.2.7 answers no state query on 128 links or more


def _base_frame(pb, uid, client):
    """Position and orientation of the base's link frame (pybullet reports its inertial frame)."""
    dyn = pb.getDynamicsInfo(uid, -1, physicsClientId=client)
    pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
    return pb.multiplyTransforms(pos, orn, *pb.invertTransform(dyn[3], dyn[4]))


def _lowest(pb, uid, n, client) -> float:
    return min(pb.getAABB(uid, i, physicsClientId=client)[0][2] for i in range(-1, n))


def _kinetic(pb, uid, n, client):
    """Kinetic energy (J) and the links' centre-of-mass speeds (m/s); raises if a state is refused."""
    speeds, energy = [], 0.0
    for i in range(-1, n):
        dyn = pb.getDynamicsInfo(uid, i, physicsClientId=client)
        if i == -1:
            _, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
            v, w = pb.getBaseVelocity(uid, physicsClientId=client)
        else:
            s = pb.getLinkState(uid, i, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=client)
            orn, v, w = s[1], s[6], s[7]
        R = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        v, w_local = np.array(v), R.T @ np.array(w)
        energy += 0.5 * dyn[0] * v @ v + 0.5 * w_local @ (np.array(dyn[2]) * w_local)
        speeds.append(float(np.linalg.norm(v)))
    return float(energy), np.array(speeds)


def simulate(folder: Path, seconds: float, excite: str | None = None, log=print, **options) -> Result:
    import yaml

    pb = quiet_pybullet()  # without its banner on stderr

    urdf = model_file(folder, ".urdf", "URDF")
    sidecar = urdf.with_name(f"{urdf.stem}.muscles.yaml")
    doc = yaml.load(sidecar.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader)) if sidecar.is_file() else {}
    sim = doc.get("simulation", {})
    dt = float(options.get("timestep") or sim.get("timestep", 0.001))
    activation = float(options.get("activation") if options.get("activation") is not None
                       else sim.get("activation", 0.01))
    drop = float(options.get("drop") if options.get("drop") is not None else sim.get("drop_height", 0.02))
    max_omega_dt = options.get("max_omega_dt", sim.get("spring_max_omega_dt"))
    rest = doc.get("rest", {})
    warnings: list[str] = []

    t0 = time.perf_counter()
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)  # the model's -z is down
        pb.setTimeStep(dt, physicsClientId=client)
        # the recipe's `simulation.pybullet.engine_parameters` (setPhysicsEngineParameter keywords), updated
        # by the `engine_parameters` option; numSubSteps splits each user step of dt into that many internal steps
        engine = {**sim.get("engine_parameters", {}), **(options.get("engine_parameters") or {})}
        if options.get("solver_iterations"):
            engine["numSolverIterations"] = int(options["solver_iterations"])
        if engine:
            pb.setPhysicsEngineParameter(**engine, physicsClientId=client)
        plane = pb.createMultiBody(0.0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client),
                                   physicsClientId=client)
        uid = pb.loadURDF(str(urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        n = pb.getNumJoints(uid, physicsClientId=client)
        # the recipe's `simulation.pybullet.dynamics` (changeDynamics keywords) on every link and the
        # base, `plane_dynamics` on the plane
        dynamics = {**sim.get("dynamics", {}), **(options.get("dynamics") or {})}
        for i in range(-1, n) if dynamics else ():
            pb.changeDynamics(uid, i, **dynamics, physicsClientId=client)
        plane_dynamics = {**sim.get("plane_dynamics", {}), **(options.get("plane_dynamics") or {})}
        if plane_dynamics:
            pb.changeDynamics(plane, -1, **plane_dynamics, physicsClientId=client)
        if n > PYBULLET_MAX_LINKS:
            raise MbuildError(f"the URDF has {n} links; pybullet 3.2.7 answers no state query on 128 or more "
                              "(build a reduced recipe, e.g. recipes/mouse-pybullet.yaml)", file=urdf)
        revolute, lower, upper, names = [], [], [], []
        for i in range(n):
            info = pb.getJointInfo(uid, i, physicsClientId=client)
            if info[2] == pb.JOINT_REVOLUTE:
                revolute.append(i)
                names.append(info[1].decode())
                lower.append(info[8])
                upper.append(info[9])
                pb.resetJointState(uid, i, float(rest.get(info[1].decode(), 0.0)), physicsClientId=client)
        lower, upper = np.array(lower), np.array(upper)
        # motors off: pybullet's default velocity motors would hold every joint
        pb.setJointMotorControlArray(uid, revolute, pb.VELOCITY_CONTROL, forces=[0.0] * len(revolute),
                                     physicsClientId=client)
        pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
        lift = drop - _lowest(pb, uid, n, client)
        pb.resetBasePositionAndOrientation(uid, (pos[0], pos[1], pos[2] + lift), orn, physicsClientId=client)

        springs = None
        if options.get("springs", True) and doc.get("limits"):
            springs = LimitSprings(pb, uid, sidecar, client, max_omega_dt=max_omega_dt, timestep=dt)
        muscles = None
        if options.get("muscles", True) and doc.get("muscles"):
            muscles = MuscleRuntime(pb, uid, sidecar, client, names=options.get("muscle_names"))
            muscles.activation[:] = activation
            excitation = Excitation(excite, muscles.names, rest=activation, seed=int(options.get("seed") or 0))
        steps = int(round(seconds / dt))
        worst, worst_joint, worst_t, finite = 0.0, "", 0.0, True
        trace = options.get("trace")  # a list to append (t, max excess rad, its joint) to, each step
        for k in range(steps):
            t = k * dt
            if muscles is not None:
                muscles.step(excitation.at(t), dt)
            if springs is not None:
                springs.step()
            pb.stepSimulation(physicsClientId=client)
            states = pb.getJointStates(uid, revolute, physicsClientId=client)
            if states is None:
                warnings.append(f"getJointStates refused at t = {t:.3f} s")
                finite = False
                break
            q = np.array([s[0] for s in states])
            if not np.all(np.isfinite(q)):
                finite = False
                warnings.append(f"non-finite joint state at t = {t + dt:.3f} s")
                break
            if t + dt >= SETTLE_S:
                excess = np.maximum(q - upper, lower - q)
                i = int(np.argmax(excess))
                if excess[i] > worst:
                    worst, worst_joint, worst_t = float(excess[i]), names[i], t + dt
                if trace is not None:
                    trace.append((t + dt, float(excess[i]), names[i]))
            if (k + 1) % max(1, steps // 10) == 0:  # long runs show progress
                log(f"pybullet: {t + dt:.2f}/{seconds:g} s, {time.perf_counter() - t0:.1f} s wall")
        done = (k + 1) if steps else 0
        end_excess = float(np.max(np.maximum(q - upper, lower - q))) if steps and finite else float("nan")

        # every link state must answer, and with finite values
        failures = 0
        for i in range(-1, n):
            try:
                s = (pb.getBasePositionAndOrientation(uid, physicsClientId=client) if i == -1
                     else pb.getLinkState(uid, i, computeForwardKinematics=1, physicsClientId=client))
                if s is None or not all(np.all(np.isfinite(np.array(x, float))) for x in s):
                    failures += 1
            except Exception:  # pybullet.error: the state query was refused
                failures += 1
        if failures:
            finite = False
            warnings.append(f"{failures} of {n + 1} link states refused or not finite at the end")
        try:
            energy, speeds = _kinetic(pb, uid, n, client)
            finite = finite and math.isfinite(energy)
        except Exception as e:
            energy, speeds = float("nan"), np.array([float("nan")])
            warnings.append(f"velocities refused: {e}")
        contacts = len(pb.getContactPoints(uid, plane, physicsClientId=client) or ())
        wall = time.perf_counter() - t0
        extra = {"links": n, "revolute": len(revolute), "activation": activation,
                 "lowest_start_m": drop, "muscles": len(muscles.names) if muscles else 0,
                 "worst excess at": f"{worst_t:.3f} s", "excess at end": f"{math.degrees(end_excess):.2f} deg",
                 "engine": engine or "pybullet defaults"}
        if springs is not None:
            extra["limit springs"] = f"{len(springs.joints)} DoFs (K {springs.K:g} N m/rad); hard <limit> on " \
                                     f"{len(springs.hard)} light DoFs"
        return Result(engine="pybullet", model=urdf.name, seconds=done * dt, timestep=dt, steps=done, wall_s=wall,
                      finite=finite, warnings=warnings, max_limit_excess_deg=math.degrees(worst),
                      worst_joint=worst_joint, contacts=contacts, kinetic_energy_J=energy,
                      mean_link_speed_m_s=float(np.mean(speeds)), extra=extra)
    finally:
        pb.disconnect(client)
