"""MJX (MuJoCo on JAX, for GPUs) accepts the built mouse: `mujoco.mjx.put_model` on mouse.xml. Skipped
where jax is not installed (it is not a dependency of mbuild)."""

from __future__ import annotations

import pytest

jax = pytest.importorskip("jax")
mjx = pytest.importorskip("mujoco.mjx")


@pytest.mark.slow
def test_mjx_accepts_the_mouse(built_mouse):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    mx = mjx.put_model(m)
    assert mx.nv == m.nv and mx.nu == m.nu
