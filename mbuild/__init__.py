"""mbuild: compile a whole-body musculoskeletal mouse model into URDF, MJCF and OpenSim.

    import mbuild
    b = mbuild.load("build/mouse")        # mbuild.apps.api: .mujoco(), .opensim(), .pybullet(client)
    m, d = b.mujoco()
    mbuild.muscle_state(m, d)             # fibre lengths, velocities, forces

    import gymnasium
    env = gymnasium.make("mbuild/Mouse-v0", build="build/mouse")

This module is the package's front door and stays light (`import mbuild` loads no numpy, engine or
gymnasium): the API is imported on first use, like cli.py's commands, and the Gymnasium environment
is registered as soon as gymnasium is imported (at once if it already is)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

from mbuild.core.version import __version__  # noqa: E402  (one place: core/version.py)
__all__ = ["load", "muscle_state", "Build", "MuscleState", "CONVENTIONS", "ENV_ID"]

ENV_ID = "mbuild/Mouse-v0"
_API = {"load", "muscle_state", "Build", "MuscleState", "CONVENTIONS"}


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module("mbuild.apps.api"), name)
    raise AttributeError(f"module 'mbuild' has no attribute {name!r}")


def _register(gymnasium) -> None:
    if ENV_ID not in gymnasium.registry:
        # 1000 steps of 10 ms: a 10 s episode
        gymnasium.register(id=ENV_ID, entry_point="mbuild.apps.gym_env:MouseEnv", max_episode_steps=1000)


class _RegisterWhenImported(importlib.abc.MetaPathFinder):
    """Finds nothing itself: when gymnasium is first imported, it lets the real loader run and then
    registers mbuild/Mouse-v0, so `import mbuild` costs no gymnasium (and its numpy) import."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_register(module):
            exec_module(module)
            _register(module)

        spec.loader.exec_module = exec_and_register
        return spec


if "gymnasium" in sys.modules:
    _register(sys.modules["gymnasium"])
elif not any(isinstance(f, _RegisterWhenImported) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterWhenImported())
