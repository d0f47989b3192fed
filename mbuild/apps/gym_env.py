"""`mbuild/Mouse-v0`: the built mouse in MuJoCo as a Gymnasium environment.

    import gymnasium, mbuild
    env = gymnasium.make("mbuild/Mouse-v0", build="build/mouse")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Actions are the muscles' excitations in [0, 1] (one per MuJoCo muscle actuator, in `env.unwrapped.
muscles` order). Observations (a Dict) are qpos and qvel, the muscles' normalised fibre lengths
(l_opt), velocities (v_max) and tendon forces (F_max), the proprioception the paper names, and the
floor's normal force on each colliding body (N, `env.unwrapped.contact_bodies` order).

The task is standing (issue 16's rest pose, the `rest` keyframe, is a standing mouse): each step's
reward is height x upright - EFFORT_WEIGHT x effort, each term in [0, 1] (so a mouse lying on
its belly, upright but low, earns nothing):
- height: exp(-((z - z_rest) / (HEIGHT_SCALE z_rest))^2), z the root (pelvis) body's height;
- upright: the cosine of the root's tilt from its rest orientation (its up axis only, so turning
  about the vertical costs nothing), at least 0;
- effort: the mean squared excitation.
info carries the three terms. An episode ends when the mouse has fallen, by `mbuild simulate`'s
criterion (the root below half its standing height, or tilted over 45 deg; terminate_when_fallen),
or by the time limit. A model whose root does not float (nothing to stand) gets reward 0.
render_mode "rgb_array" renders offscreen (MUJOCO_GL=egl or osmesa where there is no display).

One step is `frame_skip` MuJoCo steps of the model's own timestep (the recipe's `simulation.mujoco`);
by default as many as make CONTROL_PERIOD (10 ms, whatever the timestep). MuJoCo's warnings (d.warning: bad contacts, instability) are
counted in info["mujoco_warnings"], and a state that is no longer finite ends the episode."""

from __future__ import annotations

import os
import sys

# MuJoCo picks its OpenGL platform once, when first imported: with no display, offscreen EGL
if "mujoco" not in sys.modules and not os.environ.get("DISPLAY") and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from mbuild.apps.api import load, muscle_state  # noqa: E402
from mbuild.engines.mujoco_render import offscreen_renderer  # noqa: E402

# one env step: 10 ms of simulated time (100 decisions a second, dm_control's rodent tasks' control
# rate order), as frame_skip = CONTROL_PERIOD / the model's timestep, so that a recipe's timestep
# changes the env's physics, not its time scale
CONTROL_PERIOD = 0.01
# the standing reward's scales: a root 20 % of its standing height off scores exp(-1) on height; the
# effort weight makes full excitation of every muscle cost a fifth of a step's best reward (1)
HEIGHT_SCALE = 0.2
EFFORT_WEIGHT = 0.2
# fallen, as `mbuild simulate` says it (apps.simulate.mujoco): below half the standing height, or
# turned over 45 degrees
FALLEN_HEIGHT = 0.5
FALLEN_TILT_DEG = 45.0


class MouseEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, build: str = "build/mouse", frame_skip: int | None = None, render_mode: str | None = None,
                 width: int = 640, height: int = 480, camera: str | int = -1, reset_noise_scale: float = 0.0,
                 keyframe: str = "rest", terminate_when_fallen: bool = True):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: expected one of {self.metadata['render_modes']}")
        self.build = load(build)
        self.model, self.data = self.build.mujoco(keyframe)
        self.keyframe = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        self.frame_skip = int(frame_skip) if frame_skip is not None else \
            max(1, int(round(CONTROL_PERIOD / self.model.opt.timestep)))
        self.render_mode, self.width, self.height, self.camera = render_mode, width, height, camera
        self.reset_noise_scale = float(reset_noise_scale)
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._renderer = None
        m = self.model
        self.muscles = [m.actuator(i).name for i in range(m.nu)]
        floor = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
        self._floor = set(floor)
        colliding = sorted({int(m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_contype[g] and g not in self._floor})
        self.contact_bodies = [m.body(b).name for b in colliding]
        self._contact_slot = {b: i for i, b in enumerate(colliding)}
        self.action_space = spaces.Box(0.0, 1.0, (m.nu,), np.float32)
        box = lambda n: spaces.Box(-np.inf, np.inf, (n,), np.float64)  # noqa: E731
        self.observation_space = spaces.Dict({
            "qpos": box(m.nq), "qvel": box(m.nv), "muscle_length": box(m.nu), "muscle_velocity": box(m.nu),
            "muscle_force": box(m.nu), "contacts": spaces.Box(0.0, np.inf, (len(colliding),), np.float64)})
        self._warnings = 0
        self.terminate_when_fallen = bool(terminate_when_fallen)
        # the standing reference: the root body at the keyframe (a free joint: the model floats)
        self._floating = m.njnt > 0 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.jnt_bodyid[0] == 1
        mujoco.mj_resetDataKeyframe(m, self.data, self.keyframe)
        mujoco.mj_kinematics(m, self.data)
        self.stand_height = float(self.data.xpos[1][2])
        self._up_in_root = self.data.xmat[1].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])  # world up, root axes

    def standing(self) -> dict:
        """The reward's terms at the current state (see the module's doc)."""
        d = self.data
        if not self._floating:
            return {"height": 0.0, "upright": 0.0, "effort": 0.0, "fallen": False}
        z = float(d.xpos[1][2])
        up = d.xmat[1].reshape(3, 3) @ self._up_in_root  # the rest pose's up, where the root now points it
        cos_tilt = float(np.clip(up[2], -1.0, 1.0))
        height = float(np.exp(-(((z - self.stand_height) / (HEIGHT_SCALE * self.stand_height)) ** 2)))
        effort = float(np.mean(d.ctrl ** 2)) if self.model.nu else 0.0
        fallen = z < FALLEN_HEIGHT * self.stand_height or cos_tilt < np.cos(np.radians(FALLEN_TILT_DEG))
        return {"height": height, "upright": max(cos_tilt, 0.0), "effort": effort, "fallen": bool(fallen)}

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep) * self.frame_skip

    def _contacts(self) -> np.ndarray:
        out = np.zeros(len(self.contact_bodies))
        f = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if (g1 in self._floor) == (g2 in self._floor):
                continue
            body = int(self.model.geom_bodyid[g2 if g1 in self._floor else g1])
            if body in self._contact_slot:
                mujoco.mj_contactForce(self.model, self.data, i, f)
                out[self._contact_slot[body]] += max(f[0], 0.0)  # the normal force, in the contact frame
        return out

    def _obs(self) -> dict:
        s = muscle_state(self.model, self.data)
        return {"qpos": self.data.qpos.copy(), "qvel": self.data.qvel.copy(), "muscle_length": s.length,
                "muscle_velocity": s.velocity, "muscle_force": s.force, "contacts": self._contacts()}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.keyframe)
        if self.reset_noise_scale:
            # joint angles jittered about the rest pose (not the free joint's position and orientation)
            hinge = m.jnt_qposadr[m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
            d.qpos[hinge] += self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, len(hinge))
        mujoco.mj_forward(m, d)
        self._warnings = int(d.warning.number.sum())
        return self._obs(), {"time": float(d.time)}

    def step(self, action):
        m, d = self.model, self.data
        d.ctrl[:] = np.clip(np.asarray(action, np.float64), 0.0, 1.0)
        for _ in range(self.frame_skip):
            mujoco.mj_step(m, d)
        warnings = int(d.warning.number.sum())
        obs = self._obs()
        finite = all(np.isfinite(v).all() for v in obs.values())
        info = {"time": float(d.time), "mujoco_warnings": warnings - self._warnings}
        if not finite:
            return obs, 0.0, True, False, info
        terms = self.standing()
        info.update({k: terms[k] for k in ("height", "upright", "effort")})
        reward = (terms["height"] * terms["upright"] - EFFORT_WEIGHT * terms["effort"]) if self._floating else 0.0
        return obs, float(reward), bool(self.terminate_when_fallen and terms["fallen"]), False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = offscreen_renderer(self.model, (self.height, self.width), self.build.folder)
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
