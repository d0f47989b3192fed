"""mbuild's Python API (mbuild.load, muscle_state) and the Gymnasium environment, on the built mouse
in the real engines: MuJoCo, OpenSim and pybullet are the oracles."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

import mbuild
from mbuild.core.errors import MbuildError

pytestmark = pytest.mark.slow


def test_import_mbuild_is_light():
    """`import mbuild` loads no numpy, engine or gymnasium; importing gymnasium afterwards registers
    mbuild/Mouse-v0."""
    code = ("import sys, mbuild; heavy = [m for m in ('numpy', 'mujoco', 'opensim', 'pybullet', 'gymnasium') "
            "if m in sys.modules]; import gymnasium; print(heavy, 'mbuild/Mouse-v0' in gymnasium.registry)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["[]", "True"], res.stdout + res.stderr


def test_gymnasium_first_then_mbuild():
    code = "import gymnasium, mbuild; print('mbuild/Mouse-v0' in gymnasium.registry)"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "True", res.stderr


def test_load_names_and_conventions(built_mouse):
    b = mbuild.load(built_mouse)
    m, d = b.mujoco()
    assert b.muscles == [m.actuator(i).name for i in range(m.nu)] and len(b.muscles) == 120
    assert all(n[:2] in ("R_", "L_") for n in b.muscles)
    assert set(b.groups) == set(b.muscles) and set(b.groups.values()) <= {"forelimb", "hindlimb", "trunk", "head"}
    assert b.dofs == [m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == 3]  # mjJNT_HINGE
    # the stated frame, read from the engine at rest: +z up (above the floor), +y rostral, +x right
    assert d.body("Head").xpos[1] > d.body("Pelvis").xpos[1] + 0.03
    assert d.body("RHumerus").xpos[0] > 0 > d.body("LHumerus").xpos[0]
    assert np.allclose(m.opt.gravity, [0, 0, -9.81])
    assert set(b.conventions) >= {"up", "rostral", "right", "ctrl", "units"}
    assert np.allclose(m.actuator_ctrlrange, [0.0, 1.0])


def test_mujoco_rest_keyframe_steps(built_mouse):
    b = mbuild.load(built_mouse)
    m, d = b.mujoco()
    assert np.array_equal(d.qpos, m.key("rest").qpos)
    for dof, q in list(b.rest.items())[:40]:  # the sidecar's rest pose is the keyframe's
        assert d.joint(dof).qpos[0] == pytest.approx(q, abs=1e-12)
    import mujoco

    d.ctrl[:] = 0.3
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert np.isfinite(d.qpos).all() and int(d.warning.number.sum()) == 0


def test_muscle_state_mujoco_against_the_sidecar(built_mouse):
    """Normalised fibre length from MuJoCo's actuator length equals (l_mt - l_slack) / l_opt with the
    paper's l_opt and l_slack from the sidecar; the forces are MuJoCo's own actuator forces."""
    import mujoco

    b = mbuild.load(built_mouse)
    m, d = b.mujoco()
    rng = np.random.default_rng(3)
    d.ctrl[:] = rng.uniform(0, 1, m.nu)
    for _ in range(40):
        mujoco.mj_step(m, d)
    s = mbuild.muscle_state(m, d)
    side = yaml.safe_load((built_mouse / "mouse.muscles.yaml").read_text())["muscles"]
    l_opt = np.array([side[n]["l_opt"] for n in s.names])
    l_slack = np.array([side[n]["l_slack"] for n in s.names])
    assert s.names == b.muscles
    assert np.allclose(s.length, (d.actuator_length - l_slack) / l_opt, rtol=1e-9, atol=1e-12)
    assert np.allclose(s.fibre_length, d.actuator_length - l_slack, atol=1e-12)
    assert np.allclose(s.tendon_force, -d.actuator_force) and (s.tendon_force >= 0).all()
    f_max = np.array([side[n]["f_max"] for n in s.names])
    assert np.allclose(s.force, -d.actuator_force / f_max)
    v_max = np.array([side[n]["v_max"] for n in s.names])  # l_opt/s
    assert np.allclose(s.velocity, d.actuator_velocity / (l_opt * v_max), rtol=1e-9, atol=1e-12)
    assert np.allclose(s.activation, d.act)
    assert 0.3 < np.median(s.length) < 1.7  # the muscles work near their optimal length


def test_opensim_loads_at_rest_and_agrees_with_mujoco(built_mouse):
    """b.opensim()'s state is the rest pose: every muscle-tendon length equals MuJoCo's at keyframe
    rest (the two engines' paths agree to 1e-9 m, see validation)."""
    b = mbuild.load(built_mouse)
    model, state = b.opensim()
    s = mbuild.muscle_state(model, state)
    m, d = b.mujoco()
    ms = model.getMuscles()
    l_os = {ms.get(i).getName(): ms.get(i).getLength(state) for i in range(ms.getSize())}
    assert set(s.names) == set(b.muscles)
    diffs = [abs(l_os[n] - d.actuator_length[m.actuator(n).id]) for n in b.muscles]
    assert max(diffs) < 1e-8
    assert (s.fibre_length > 0).all() and np.isfinite(s.tendon_force).all() and (s.tendon_force >= 0).all()


def test_pybullet_needs_the_reduced_model(built_mouse):
    with pytest.raises(MbuildError, match="mouse-pybullet"):
        mbuild.load(built_mouse).pybullet()


def test_pybullet_runtime_steps(built_mouse_pybullet, capfd):
    """Loaded above the floor, the mouse falls: muscles and limit springs are internal forces, so its
    centre of mass follows gravity (pybullet's semi-implicit Euler: g dt^2 n (n + 1) / 2 after n
    steps; pybullet's default linear damping of 0.04/s takes under 0.1 % of it)."""
    b = mbuild.load(built_mouse_pybullet)
    uid, rt = b.pybullet()
    pb, c = rt.pb, rt.client
    assert rt.names and set(rt.names) <= set(b.muscles)
    links = range(-1, pb.getNumJoints(uid, physicsClientId=c))
    mass = np.array([pb.getDynamicsInfo(uid, i, physicsClientId=c)[0] for i in links])

    def com_z():
        z = [pb.getBasePositionAndOrientation(uid, physicsClientId=c)[0][2]]
        z += [pb.getLinkState(uid, i, computeForwardKinematics=1, physicsClientId=c)[0][2] for i in links if i >= 0]
        return float(mass @ np.array(z) / mass.sum())

    z0, n = com_z(), 150
    for _ in range(n):
        force = rt.step(0.05)
    drop = z0 - com_z()
    assert np.isfinite(force).all() and (force >= 0).all() and force.max() > 0
    assert drop == pytest.approx(9.81 * rt.timestep ** 2 * n * (n + 1) / 2, rel=0.003)
    pb.disconnect(c)
    assert "pybullet build time" not in capfd.readouterr().err


def test_load_rejects_a_folder_not_built(tmp_path):
    with pytest.raises(MbuildError, match="not written by `mbuild build`"):
        mbuild.load(tmp_path)


def test_gym_env_passes_check_env(built_mouse):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("mbuild/Mouse-v0", build=str(built_mouse))
    check_env(env.unwrapped, skip_render_check=True)
    u = env.unwrapped
    obs, _ = env.reset(seed=1)
    assert env.action_space.shape == (120,) and u.muscles == mbuild.load(built_mouse).muscles
    assert set(obs) == {"qpos", "qvel", "muscle_length", "muscle_velocity", "muscle_force", "contacts"}
    rng = np.random.default_rng(0)
    actions = rng.uniform(0, 0.03, (20, 120)).astype(np.float32)  # about the rest pose's 0.01
    trace = [env.step(a) for a in actions]
    obs, reward, terminated, truncated, info = trace[-1]
    assert not terminated and info["mujoco_warnings"] == 0
    # the standing reward: height x upright - 0.2 x effort, from the engine's state
    import mujoco

    from mbuild.apps import gym_env

    z, R = u.data.xpos[1][2], u.data.xmat[1].reshape(3, 3)
    assert info["height"] == pytest.approx(np.exp(-(((z - u.stand_height) / (0.2 * u.stand_height)) ** 2)))
    assert info["effort"] == pytest.approx(np.mean(actions[-1].astype(np.float64) ** 2))
    assert reward == pytest.approx(info["height"] * info["upright"] - gym_env.EFFORT_WEIGHT * info["effort"])
    assert 0.0 < info["height"] < 1.0 and 0.9 < info["upright"] <= 1.0  # sinking (no controller), upright
    # every muscle excited at random over [0, 1]: the legs buckle, the pelvis drops below half its
    # standing height and the episode ends (within 0.5 s: 50 steps of 10 ms)
    env.reset(seed=1)
    ends = [env.step(a)[2] for a in rng.uniform(0, 1, (50, 120)).astype(np.float32)]
    assert any(ends)
    # at rest, before any step: full height and upright
    env.reset(seed=1)
    rest = u.standing()
    assert rest["height"] == pytest.approx(1.0) and rest["upright"] == pytest.approx(1.0) and not rest["fallen"]
    # turned onto its side (the free joint's quaternion 90 deg about the long axis): fallen, it ends
    u.data.qpos[3:7] = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]
    mujoco.mj_forward(u.model, u.data)
    assert u.standing()["fallen"] and u.standing()["upright"] < 0.1
    assert obs["contacts"].sum() > 0  # the mouse stands on the floor
    # replayable: the same seed and actions give the same states
    env.reset(seed=1)
    again = [env.step(a)[0]["qpos"] for a in actions]
    assert np.array_equal(again[-1], obs["qpos"])
    env.close()


def test_gym_env_renders_offscreen(built_mouse, offscreen_gl):
    import gymnasium

    env = gymnasium.make("mbuild/Mouse-v0", build=str(built_mouse), render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 5
    env.close()


def test_view_without_a_display_renders_a_png(built_mouse, tmp_path, offscreen_gl):
    """`mbuild view` with no display says so and writes a picture in which the muscles show in their
    groups' colours; it never replaces a file it did not write."""
    from PIL import Image

    from mbuild.apps.render import GROUP_RGBA

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    png = tmp_path / "v.png"
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "view", str(built_mouse), "--png", str(png)], env=env,
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "no display" in res.stdout and str(png) in res.stdout
    img = np.asarray(Image.open(png).convert("RGB")).astype(float) / 255
    for group, rgba in GROUP_RGBA.items():  # shaded, so near the colour's hue: a few hundred pixels at least
        close = np.linalg.norm(img / np.maximum(img.max(-1, keepdims=True), 1e-6) - np.array(rgba[:3]) / max(rgba[:3]),
                               axis=-1) < 0.15
        assert close.sum() > 300, group
    foreign = tmp_path / "mine.png"
    foreign.write_bytes(b"not mbuild's")
    res = subprocess.run([sys.executable, "-m", "mbuild.cli", "view", str(built_mouse), "--png", str(foreign)],
                         env=env, capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2 and "not replacing" in res.stderr and foreign.read_bytes() == b"not mbuild's"


def test_files_follow_the_engines_conventions(built_mouse):
    """MJCF: cameras (side, top, each limb), tendons coloured by group, path sites hidden in a group per
    limb; .osim at OpenSim's current document version (no 'Updating Model file' on load); URDF
    visuals carry a material. Read back through each engine."""
    from mbuild.core.figures import MUSCLE_RGBA

    b = mbuild.load(built_mouse)
    m, _ = b.mujoco()
    cams = {m.camera(i).name for i in range(m.ncam)}
    assert cams == {"side", "top", "right_forelimb", "left_forelimb", "right_hindlimb", "left_hindlimb"}
    for t in range(m.ntendon):
        assert np.allclose(m.tendon_rgba[t], MUSCLE_RGBA[b.groups[m.tendon(t).name]], atol=1e-6)
    muscle_sites = [s for s in range(m.nsite) if "_p" in m.site(s).name]
    assert muscle_sites and {int(m.site_group[s]) for s in muscle_sites} == {4, 5}  # hidden by default
    code = ("import opensim; opensim.Logger.removeFileSink(); opensim.Logger.setLevelString('info'); "
            f"opensim.Model({str(b.osim)!r}).initSystem()")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=built_mouse.parent)
    assert res.returncode == 0, res.stderr
    assert "Updating Model file" not in res.stdout + res.stderr
    import xml.etree.ElementTree as ET

    visuals = ET.parse(b.urdf).getroot().iter("visual")
    assert all(v.find("material/color") is not None for v in visuals)
