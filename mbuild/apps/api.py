"""mbuild's Python API: a built model folder, opened in the engine of your choice.

    import mbuild
    b = mbuild.load("build/mouse")              # a folder `mbuild build` wrote
    m, d = b.mujoco()                           # MjModel, MjData at keyframe "rest"
    d.ctrl[:] = 0.2                             # muscle excitations in [0, 1], one per b.muscles
    s = mbuild.muscle_state(m, d)               # fibre lengths, velocities, forces

    model, state = b.opensim()                  # opensim.Model and its initialised State
    uid, rt = b.pybullet(client)                # body id and the muscle runtime (a <128-link URDF)

Nothing here loads an engine before it is asked for: `mbuild.load` reads the folder's stamp, its
MJCF's joint names and the muscle sidecar only."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mbuild.apps.runtime.pybullet_limits import LimitSprings
from mbuild.apps.runtime.pybullet_muscles import MuscleRuntime
from mbuild.apps.simulate import model_file
from mbuild.backends import sidecar
from mbuild.core.errors import MbuildError
from mbuild.core.stamp import read_stamp
from mbuild.engines.opensim import quiet_opensim
from mbuild.engines.pybullet import connect, quiet_pybullet

PYBULLET_MAX_LINKS = 127  # pybullet 3.2.7's stock wheel answers no state query on 128 links or more

# The frame and units every file of a build uses (docs/simulation.md says more)
CONVENTIONS = {
    "up": "+z (gravity -9.81 m/s^2 along -z)",
    "rostral": "+y (the head is at +y, the tail at -y)",
    "right": "+x (bones R*/L*, e.g. RHumerus; muscles R_*/L_*, e.g. R_BBS)",
    "ctrl": "one MuJoCo actuator per muscle, ctrl = neural excitation in [0, 1] (activation follows it)",
    "units": "SI: m, kg, s, N, rad (angles in radians in every file)",
    "rest": "keyframe 'rest' (MJCF), the default coordinate values (.osim), `rest:` in the muscle sidecar",
}


@dataclass
class Build:
    """A folder `mbuild build` wrote: its files, muscle and DoF names, and loaders for each engine."""

    folder: Path
    name: str
    muscles: list[str]  # muscle (= MuJoCo actuator) names, in actuator order
    groups: dict[str, str]  # muscle -> group (forelimb, hindlimb, ...)
    dofs: list[str]  # revolute DoFs (MuJoCo hinge joints), in qpos order after the free joint
    rest: dict[str, float]  # DoF -> rad at the rest pose
    conventions: dict[str, str] = field(default_factory=lambda: dict(CONVENTIONS))

    @property
    def mjcf(self) -> Path:
        return model_file(self.folder, ".xml", "MJCF")

    @property
    def urdf(self) -> Path:
        return model_file(self.folder, ".urdf", "URDF")

    @property
    def osim(self) -> Path:
        return model_file(self.folder, ".osim", "OpenSim")

    @property
    def sidecar(self) -> Path:
        return self.urdf.with_name(f"{self.urdf.stem}.muscles.yaml")

    def mujoco(self, keyframe: str | None = "rest"):
        """(MjModel, MjData) with the state at `keyframe` ("rest", "zero", or None for qpos0), forward
        kinematics done. Raises MbuildError if MuJoCo warns while loading (d.warning)."""
        import mujoco

        m = mujoco.MjModel.from_xml_path(str(self.mjcf))
        d = mujoco.MjData(m)
        if keyframe is not None:
            kid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if kid < 0:
                keys = [m.key(i).name for i in range(m.nkey)]
                raise MbuildError(f"no keyframe {keyframe!r} in the MJCF (it has {', '.join(keys) or 'none'})",
                                  file=self.mjcf)
            mujoco.mj_resetDataKeyframe(m, d, kid)
        mujoco.mj_forward(m, d)
        return m, d

    def opensim(self):
        """(opensim.Model, its initialised State at the default coordinates: the rest pose), the muscles
        equilibrated. OpenSim logs errors only, and to no file."""
        osim = quiet_opensim()
        model = osim.Model(str(self.osim))
        state = model.initSystem()
        model.equilibrateMuscles(state)
        return model, state

    def pybullet(self, client: int | None = None, springs: bool = True, floor: bool = True):
        """(body id, PybulletRuntime) for the URDF loaded into pybullet `client` (a DIRECT one is
        connected, quietly, when None) at the rest pose with the joint motors off, gravity -9.81 m/s^2
        along z and, with `floor`, a plane at z = 0 with the model's lowest point the sidecar's
        `simulation.drop_height` (default 0.02 m) above it. The URDF must have fewer than 128 links
        (stock pybullet 3.2.7): build recipes/mouse-pybullet.yaml for one."""
        urdf = self.urdf
        links = len(ET.parse(urdf).getroot().findall("link"))
        if links > PYBULLET_MAX_LINKS + 1:
            raise MbuildError(f"the URDF has {links} links; stock pybullet 3.2.7 answers no state query on 128 "
                              "or more: build the reduced model (mbuild build recipes/mouse-pybullet.yaml) and "
                              "load that folder", file=urdf)
        pb = quiet_pybullet()
        if client is None:
            client = connect()
        uid = pb.loadURDF(str(urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        revolute = []
        for i in range(pb.getNumJoints(uid, physicsClientId=client)):
            info = pb.getJointInfo(uid, i, physicsClientId=client)
            if info[2] == pb.JOINT_REVOLUTE:
                revolute.append(i)
                pb.resetJointState(uid, i, float(self.rest.get(info[1].decode(), 0.0)), physicsClientId=client)
        # pybullet's default velocity motors would hold every joint
        pb.setJointMotorControlArray(uid, revolute, pb.VELOCITY_CONTROL, forces=[0.0] * len(revolute),
                                     physicsClientId=client)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)  # the model's -z is down
        # the recipe's `simulation.pybullet` (in the sidecar), as `mbuild simulate` applies it
        sim = sidecar.read_doc(self.sidecar).get("simulation", {})
        if sim.get("engine_parameters"):
            pb.setPhysicsEngineParameter(**sim["engine_parameters"], physicsClientId=client)
        for i in range(-1, pb.getNumJoints(uid, physicsClientId=client)) if sim.get("dynamics") else ():
            pb.changeDynamics(uid, i, **sim["dynamics"], physicsClientId=client)
        if floor:
            plane = pb.createMultiBody(0.0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client),
                                       physicsClientId=client)
            if sim.get("plane_dynamics"):
                pb.changeDynamics(plane, -1, **sim["plane_dynamics"], physicsClientId=client)
            n = pb.getNumJoints(uid, physicsClientId=client)
            lowest = min(pb.getAABB(uid, i, physicsClientId=client)[0][2] for i in range(-1, n))
            drop = float(sim.get("drop_height", 0.02))
            pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=client)
            pb.resetBasePositionAndOrientation(uid, (pos[0], pos[1], pos[2] + drop - lowest), orn,
                                               physicsClientId=client)
        return uid, PybulletRuntime(pb, uid, client, self.sidecar, springs)


class PybulletRuntime:
    """The muscles (mbuild.apps.runtime.pybullet_muscles.MuscleRuntime, `.muscles`) and the joint-limit
    springs (`.springs`) of a URDF loaded in pybullet. `step(excitation)` advances activations,
    applies the muscle and spring forces and steps pybullet once."""

    def __init__(self, pb, uid: int, client: int, sidecar_path: Path, springs: bool = True):
        doc = sidecar.read_doc(sidecar_path)
        sim = doc.get("simulation", {})
        self.pb, self.uid, self.client = pb, uid, client
        self.timestep = float(sim.get("timestep", 0.001))
        pb.setTimeStep(self.timestep, physicsClientId=client)
        self.muscles = MuscleRuntime(pb, uid, sidecar_path, client)
        self.muscles.activation[:] = float(sim.get("activation", 0.01))
        self.springs = (LimitSprings(pb, uid, sidecar_path, client, max_omega_dt=sim.get("spring_max_omega_dt"),
                                     timestep=self.timestep) if springs and doc.get("limits") else None)

    @property
    def names(self) -> list[str]:
        return self.muscles.names

    def step(self, excitation) -> np.ndarray:
        """One pybullet step of `timestep` under `excitation` (one value in [0, 1] per muscle, or one for
        all); returns the muscle forces (N) applied."""
        force = self.muscles.step(np.clip(excitation, 0.0, 1.0), self.timestep)
        if self.springs is not None:
            self.springs.step()
        self.pb.stepSimulation(physicsClientId=self.client)
        return force


def load(folder) -> Build:
    """The build in `folder` (written by `mbuild build`); MbuildError if it is not one."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MbuildError("not a folder: expected one written by `mbuild build`", file=folder)
    if read_stamp(folder) is None:
        raise MbuildError("no build stamp (.mbuild-stamp): the folder was not written by `mbuild build`", file=folder)
    mjcf = model_file(folder, ".xml", "MJCF")
    root = ET.parse(mjcf).getroot()
    dofs = [j.get("name") for j in root.iter("joint") if j.get("name") and j.get("type", "hinge") == "hinge"]
    # MuJoCo's <muscle>, or a <general> actuator with its muscle gain (simulation.mujoco.activation_dynamics)
    actuators = [a.get("name") for act in root.iter("actuator") for a in act
                 if a.tag == "muscle" or (a.tag == "general" and a.get("gaintype") == "muscle")]
    build = Build(folder=folder, name=mjcf.stem, muscles=actuators, groups={}, dofs=dofs, rest={})
    side = build.sidecar
    if side.is_file():
        doc = sidecar.read_doc(side)
        build.groups = {k: v.get("group", "") for k, v in (doc.get("muscles") or {}).items()}
        build.rest = {k: float(v) for k, v in (doc.get("rest") or {}).items()}
    return build


@dataclass
class MuscleState:
    """The muscles' proprioception (what spindles and Golgi organs report), one entry per muscle."""

    names: list[str]
    length: np.ndarray  # normalised fibre length (l_opt)
    velocity: np.ndarray  # normalised fibre velocity (v_max; negative when shortening)
    force: np.ndarray  # normalised tendon force (F_max; >= 0)
    fibre_length: np.ndarray  # m
    fibre_velocity: np.ndarray  # m/s
    tendon_force: np.ndarray  # N
    activation: np.ndarray  # in [0, 1]


def muscle_state(model, data) -> MuscleState:
    """Fibre lengths, velocities and forces of every muscle, from MuJoCo (MjModel, MjData after
    mj_forward or mj_step) or OpenSim (Model, State: realised to Dynamics here)."""
    if type(model).__name__ == "MjModel":
        return _mujoco_state(model, data)
    if hasattr(model, "getMuscles"):
        return _opensim_state(model, data)
    raise TypeError(f"expected (mujoco.MjModel, MjData) or (opensim.Model, State), got {type(model).__name__}")


def _mujoco_state(m, d) -> MuscleState:
    """MuJoCo's muscle: a rigid tendon, so fibre length = l_mt - LT, with L0 = (lr1 - lr0) / (r1 - r0)
    = l_opt and LT = lr0 - r0 L0 = l_slack (mbuild.backends.mjcf writes them so); MuJoCo's own
    normalisation (mju_muscleGain)."""
    import mujoco

    ids = np.array([i for i in range(m.nu) if m.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_MUSCLE], int)
    lr = m.actuator_lengthrange[ids]
    prm = m.actuator_gainprm[ids]
    r0, r1, vmax = prm[:, 0], prm[:, 1], prm[:, 6]
    L0 = (lr[:, 1] - lr[:, 0]) / (r1 - r0)
    length = r0 + (d.actuator_length[ids] - lr[:, 0]) / L0
    f_max = prm[:, 2]  # MuJoCo stores F_max in gainprm[2] (the `force` attribute) once compiled
    tension = -d.actuator_force[ids]
    act = d.act[m.actuator_actadr[ids]] if m.na else np.zeros(len(ids))
    return MuscleState(names=[m.actuator(int(i)).name for i in ids], length=length,
                       velocity=d.actuator_velocity[ids] / (L0 * vmax), force=tension / f_max,
                       fibre_length=length * L0, fibre_velocity=d.actuator_velocity[ids].copy(),
                       tendon_force=tension, activation=np.asarray(act, float).copy())


def _opensim_state(model, state) -> MuscleState:
    model.realizeDynamics(state)
    ms = model.getMuscles()
    muscles = [ms.get(i) for i in range(ms.getSize())]
    f = lambda fn: np.array([fn(m) for m in muscles], float)  # noqa: E731
    l_opt, v_max, f_max = f(lambda m: m.getOptimalFiberLength()), f(lambda m: m.getMaxContractionVelocity()), \
        f(lambda m: m.getMaxIsometricForce())
    fibre_length, fibre_velocity = f(lambda m: m.getFiberLength(state)), f(lambda m: m.getFiberVelocity(state))
    tension = f(lambda m: m.getTendonForce(state))
    return MuscleState(names=[m.getName() for m in muscles], length=fibre_length / l_opt,
                       velocity=fibre_velocity / (l_opt * v_max), force=tension / f_max, fibre_length=fibre_length,
                       fibre_velocity=fibre_velocity, tendon_force=tension,
                       activation=f(lambda m: m.getActivation(state)))
