"""MJX (MuJoCo on JAX, for GPUs) accepts the built mouse: `mujoco.mjx.put_model` on mouse.xml, without a
warning (the mesh-colliding model warned about NaN face normals of zero-area faces; the bone meshes are
now visual only and the fitted primitives collide) and with every number of the device model finite.
Skipped where jax or mujoco-mjx is not installed (neither is a dependency of mbuild)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

jax = pytest.importorskip("jax")
mjx = pytest.importorskip("mujoco.mjx")


@pytest.mark.slow
def test_mjx_accepts_the_mouse(built_mouse):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(built_mouse / "mouse.xml"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mx = mjx.put_model(m)
    assert not [str(w.message) for w in caught], [str(w.message) for w in caught]
    assert mx.nv == m.nv and mx.nu == m.nu
    for leaf in jax.tree_util.tree_leaves(mx):
        a = np.asarray(leaf) if hasattr(leaf, "dtype") else None
        if a is not None and a.dtype.kind == "f":
            assert np.isfinite(a).all()
    # the bone meshes collide with nothing: MJX builds no mesh collision for them
    mesh = m.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    assert mesh.any() and not (m.geom_contype[mesh] | m.geom_conaffinity[mesh]).any()
