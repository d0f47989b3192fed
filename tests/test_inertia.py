"""Inertia stage on solids whose mass properties are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from mbuild.inputs import recipe

from mbuild.stages import pipeline
from mbuild.core.errors import MbuildError
from mbuild.stages import inertia


def box_inertia(m, a, b, c):
    return m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


@pytest.mark.parametrize("method", ["convex_hull", "mesh", "bounding_box"])
def test_box_exact(method):
    ext = (0.01, 0.02, 0.03)
    box = trimesh.creation.box(extents=ext)
    box.apply_translation([0.001, 0.002, -0.003])
    vol, com, unit = inertia.unit_solid(box, method, "box")
    assert vol == pytest.approx(6e-6, rel=1e-12)
    assert np.allclose(com, [0.001, 0.002, -0.003], atol=1e-15)
    assert np.allclose(unit, box_inertia(vol, *ext), rtol=1e-10, atol=1e-20)


def test_bounding_box_of_a_rotated_shape_is_axis_aligned():
    box = trimesh.creation.box(extents=(0.01, 0.02, 0.03))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.5, [0, 0, 1]))
    vol_hull = inertia.unit_solid(box, "convex_hull", "b")[0]
    vol_bb = inertia.unit_solid(box, "bounding_box", "b")[0]
    assert vol_bb > vol_hull * 1.2


def test_mesh_method_refuses_open_mesh():
    box = trimesh.creation.box(extents=(0.01, 0.02, 0.03))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)
    with pytest.raises(MbuildError, match="watertight"):
        inertia.unit_solid(open_box, "mesh", "open")


def test_expansion_and_calibration(arm, arm_data):
    model, doc, _ = pipeline.load(arm, arm_data)
    base = inertia.compute(model, {"method": "convex_hull", "density": 1000.0})
    m0 = {b.name: (b.inertial.mass, b.inertial.inertia.copy()) for b in model.bones()}
    s = inertia.compute(model, {"method": "convex_hull", "density": 1000.0, "expansion": {"hindlimb": 1.2},
                                "target_mass": 3 * base["total_mass_kg"]})
    assert s["total_mass_kg"] == pytest.approx(3 * base["total_mass_kg"], rel=1e-12)
    k = s["calibration_factor"]
    for b in model.bones():
        f = k * (1.2 if b.group == "hindlimb" else 1.0)
        assert b.inertial.mass == pytest.approx(m0[b.name][0] * f**3, rel=1e-12)
        assert np.allclose(b.inertial.inertia, m0[b.name][1] * f**5, rtol=1e-12, atol=0)
