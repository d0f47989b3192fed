"""The exported OpenSim model simulates: contact spheres on the paws (synthetic arm), and on the real
mouse a 0.05 s drop with the muscles on, finite, without warnings, from the rest pose."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from mbuild.inputs import recipe

from mbuild.stages import pipeline
from mbuild.backends import osim
from mbuild.stages import contacts

from conftest import REPO, tiny_recipe


def test_paw_sphere_at_distal_tip(tmp_path):
    """On the synthetic arm the Tip box hangs from its joint along -y: the sphere sits at the
    farthest corner of the box, pulled in by its radius, and touches that corner."""
    path = tiny_recipe(tmp_path, simulation={"contacts": {"spheres": [{"bodies": "^(Tip|Lower)$", "radius": 0.001}]}})
    model, _, _ = pipeline.load(path, data=str(tmp_path / "data"))
    spheres = contacts.paw_spheres(model)
    assert [b for b, _, _ in spheres] == ["Lower", "Tip"]
    for body, centre, r in spheres:
        v = trimesh.load(model.bodies[body].mesh.path, force="mesh").vertices
        tip = v[np.argmax(np.linalg.norm(v, axis=1))]
        assert r == 0.001
        assert np.linalg.norm(tip - centre) == pytest.approx(r)
        # pulled towards the joint centre (the body origin)
        assert np.linalg.norm(centre) == pytest.approx(np.linalg.norm(tip) - r)
        assert centre[1] < -0.002  # the distal end of a bone hanging along -y


def test_sphere_pattern_must_match(tmp_path):
    from mbuild.core.errors import MbuildError

    path = tiny_recipe(tmp_path, simulation={"contacts": {"spheres": [{"bodies": "^Paw$", "radius": 0.001}]}})
    model, _, _ = pipeline.load(path, data=str(tmp_path / "data"))
    with pytest.raises(MbuildError, match="no body matches"):
        contacts.paw_spheres(model)


def test_osim_contacts_and_defaults_on_arm(tmp_path):
    """The arm's .osim loads in OpenSim with a floor, a sphere per matched body above it, the recipe's
    activation and the inertia floor."""
    opensim = pytest.importorskip("opensim")
    sim = {"activation": 0.02, "opensim": {"min_inertia": 1e-9, "start_clearance": 0.003},
           "contacts": {"spheres": [{"bodies": "^Tip$", "radius": 0.001}]}}
    path = tiny_recipe(tmp_path, simulation=sim)
    model, _, _ = pipeline.load(path, data=str(tmp_path / "data"))
    from mbuild.stages import inertia

    inertia.compute(model, {"method": "convex_hull", "density": 1000.0})
    pipeline.prepare_writers(model)  # the contact spheres the .osim carries
    out = tmp_path / "arm.osim"
    osim.export(model, out)
    opensim.Logger.setLevelString("error")
    m = opensim.Model(str(out))
    s = m.initSystem()
    assert m.getContactGeometrySet().getSize() == 2
    sphere = opensim.ContactSphere.safeDownCast(m.getContactGeometrySet().get("Tip_contact"))
    m.realizePosition(s)
    z = sphere.getFrame().findStationLocationInGround(s, sphere.get_location()).get(2) - sphere.getRadius()
    assert z == pytest.approx(0.003, abs=1e-9)
    # the half-space's outward normal (its frame's -x axis) is ground +z
    floor = m.getContactGeometrySet().get("floor")
    assert floor.getFrame().getName() == "ground"
    orient = floor.get_orientation()
    Rh = trimesh.transformations.euler_matrix(orient.get(0), orient.get(1), orient.get(2), "sxyz")[:3, :3]
    assert Rh @ np.array([-1.0, 0, 0]) == pytest.approx([0, 0, 1], abs=1e-12)
    b = m.getBodySet().get("Tip")
    I = b.getInertia().getMoments()
    assert min(I.get(k) for k in range(3)) >= 1e-9 * (1 - 1e-9)
    assert osim.read_settings(out)["activation"] == 0.02


@pytest.mark.slow
def test_mouse_drop_opensim(built_mouse, data_root):
    opensim = pytest.importorskip("opensim")
    from mbuild.apps.simulate import opensim as engine

    folder = built_mouse
    model, doc, _ = pipeline.load(REPO / "recipes" / "mouse.yaml", data=str(data_root))

    # the default state is the recipe's rest pose, the muscles at the recipe's activation
    opensim.Logger.setLevelString("error")
    om = opensim.Model(str(folder / "mouse.osim"))
    coords = om.getCoordinateSet()
    rest = model.poses["rest"]
    assert rest
    for name in model.dof_names():
        assert coords.get(name).getDefaultValue() == pytest.approx(rest.get(name, 0.0), abs=1e-9), name
    act = doc["simulation"].get("activation", 0.01)
    mus = om.getMuscles()
    for i in range(mus.getSize()):
        assert opensim.DeGrooteFregly2016Muscle.safeDownCast(mus.get(i)).get_default_activation() == act
    assert om.getForceSet().getSize() > len(model.dofs()) + len(model.muscles) + 20  # limits, damping, contacts

    # dropped from 2 mm, the paws land within 20 ms and carry load; the limits hold (the wall time
    # is measured in benchmarks/simulate.py)
    landed = engine.simulate(folder, 0.05, None, log=lambda *_: None, drop=0.002)
    assert landed.finite and not landed.warnings, landed.lines()
    assert landed.seconds == pytest.approx(0.05)
    assert landed.max_limit_excess_deg < 5.0, landed.lines()
    assert math.isfinite(landed.kinetic_energy_J) and landed.kinetic_energy_J > 0
    assert landed.data["spheres"] == len(contacts.paw_spheres(model)) > 20  # the digits and the trunk
    # the paws reach the floor from 2 mm (the pelvis may then rise again: at activation 0.01 the
    # passive hip and knee muscles extend the legs against it)
    assert landed.data["lowest_sphere_seen_m"] < 2e-4, landed.lines()
    assert landed.contacts > 0 and landed.data["floor_force_N"] > 0.01, landed.lines()
    # excited muscles (uniform in [0, 1]) integrate too
    res2 = engine.simulate(folder, 0.005, "random:1.0:0.005", log=lambda *_: None)
    assert res2.finite and not res2.warnings, res2.lines()


@pytest.mark.slow
@pytest.mark.parametrize("muscle, direction", [("R_BBS", 1), ("R_TBO", -1)])
def test_opensim_muscle_moves_the_elbow_as_its_moment_arm_says(built_mouse, muscle, direction):
    import importlib.util

    spec = importlib.util.spec_from_file_location("opensim_elbow", REPO / "examples" / "opensim_elbow.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    r = example.run(built_mouse, muscle, seconds=0.02)
    moved = r["end_rad"] - r["start_rad"]
    assert np.sign(moved) == direction and abs(moved) > np.radians(1)
