"""The .osim's companions: the forward-simulation setup file beside it (OpenSim's ForwardTool) and the
optional y-up variant, with OpenSim as the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from lxml import etree

from conftest import tiny_recipe
from mbuild.apps import build
from mbuild.apps.simulate import model_file
from mbuild.backends import osim as osim_backend
from mbuild.stages import inertia, pipeline


def _export(tmp_path, **overrides):
    model, doc, _ = pipeline.load(tiny_recipe(tmp_path, **overrides), str(tmp_path / "data"))
    inertia.compute(model, doc["inertia"])
    return build.export_all(model, tmp_path / "out")


def test_settings_live_in_a_forward_tool_setup_beside_the_osim(tmp_path):
    import opensim

    files = _export(tmp_path, simulation={"opensim": {"integrator": {"max_step": 2e-4, "accuracy": 1e-4}}})
    text = files["osim"].read_text()
    assert osim_backend.SETTINGS_TAG not in text and "arm_setup_forward.xml" in text
    setup = files["osim"].with_name("arm_setup_forward.xml")
    tool = opensim.ForwardTool(str(setup))  # OpenSim reads it as its own setup
    assert tool.getModelFilename() == "arm.osim"
    assert tool.getMaxDT() == pytest.approx(2e-4) and tool.getErrorTolerance() == pytest.approx(1e-4)
    got = osim_backend.read_settings(files["osim"])
    assert got["integrator"]["max_step"] == pytest.approx(2e-4) and got["integrator"]["method"] == "RungeKuttaMerson"
    # an edited setup file is what runs
    root = etree.parse(str(setup))
    root.find(".//maximum_integrator_step_size").text = "5e-05"
    root.write(str(setup))
    assert osim_backend.read_settings(files["osim"])["integrator"]["max_step"] == pytest.approx(5e-5)
    # the model re-saved by OpenSim loses nothing mbuild reads
    m = opensim.Model(str(files["osim"]))
    m.printToXML(str(files["osim"]))
    assert osim_backend.read_settings(files["osim"])["integrator"]["max_step"] == pytest.approx(5e-5)
    # the setup file is no model: the folder's .xml model is still the MJCF
    assert model_file(files["osim"].parent, ".xml", "MJCF").name == "arm.xml"


def test_y_up_variant_is_the_same_model_turned(tmp_path):
    import opensim

    files = _export(tmp_path, simulation={"opensim": {"y_up_variant": True, "start_clearance": 0.003},
                                          "contacts": {"spheres": [{"bodies": "^Tip$", "radius": 0.001}]}})
    yup = files["osim"].with_name("arm-yup.osim")
    assert yup.is_file() and yup.with_name("arm-yup_setup_forward.xml").is_file()
    assert model_file(yup.parent, ".osim", "OpenSim").name == "arm.osim"
    models = [opensim.Model(str(p)) for p in (files["osim"], yup)]
    states = [m.initSystem() for m in models]
    g = [np.array([m.getGravity().get(i) for i in range(3)]) for m in models]
    assert np.allclose(g[0], [0, 0, -9.81]) and np.allclose(g[1], [0, -9.81, 0])
    for m, s, up in zip(models, states, ([0, 0, 1], [0, 1, 0])):
        floor = m.getContactGeometrySet().get("floor")  # its outward normal is its frame's -x axis
        T = floor.getTransform()  # kept: R() refers into it
        R = T.R()
        normal = -np.array([R.get(r, 0) for r in range(3)])
        assert np.abs(normal - up).max() < 1e-12
        sphere = opensim.ContactSphere.safeDownCast(m.getContactGeometrySet().get("Tip_contact"))
        m.realizePosition(s)
        centre = sphere.getFrame().findStationLocationInGround(s, sphere.get_location())
        assert np.dot([centre.get(k) for k in range(3)], up) - sphere.getRadius() == pytest.approx(0.003, abs=1e-9)
    rng = np.random.default_rng(0)
    U = osim_backend.Y_UP
    for _ in range(5):
        values = {}
        cs = models[0].getCoordinateSet()
        for i in range(cs.getSize()):
            c = cs.get(i)
            values[c.getName()] = rng.uniform(max(c.getRangeMin(), -1.0), min(c.getRangeMax(), 1.0))
        poses = []
        for m, s in zip(models, states):
            for name, v in values.items():
                m.getCoordinateSet().get(name).setValue(s, float(v), False)
            m.assemble(s)
            m.realizePosition(s)
            bodies = m.getBodySet()
            poses.append({bodies.get(i).getName(): (
                np.array([bodies.get(i).getPositionInGround(s).get(k) for k in range(3)]),
                np.array([[bodies.get(i).getTransformInGround(s).R().get(r, c) for c in range(3)] for r in range(3)]))
                for i in range(bodies.getSize())})
        for name, (p, R) in poses[0].items():
            q, S = poses[1][name]
            assert np.abs(U @ p - q).max() < 1e-12 and np.abs(U @ R - S).max() < 1e-12, name
