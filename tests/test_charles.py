"""The Charles et al. hindlimb read by mbuild, checked against OpenSim on the same file."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def charles(data_root):
    from mbuild.inputs import osim_read

    warnings = []
    model = osim_read.read(data_root / "charles-hindlimb" / "charles_hindlimb.osim", warn=warnings.append)
    return model, warnings


def test_reader_contents(charles):
    model, warnings = charles
    assert list(model.bodies) == ["Torso", "Pelvis", "Thigh_r", "Leg_r", "Foot_r", "Toes_r"]
    assert model.root == "Pelvis" and model.floating
    assert len(model.muscles) == 42 and len(model.wrap_objects) == 22 and len(model.markers) == 6
    assert sum(len(m.waypoints) for m in model.muscles.values()) == 146
    assert sum(len(m.wraps) for m in model.muscles.values()) == 43
    assert {d.name for d in model.dofs() if d.locked} == {"zR_TorsoToPelvis", "Hip_rotation_r"}
    # missing .vtp meshes are warnings, not errors
    assert any("femur_r.vtp" in w for w in warnings)


def test_non_wrapping_paths_agree_with_opensim(charles, data_root):
    from mbuild.validate import reference

    res = reference.check_reader(data_root / "charles-hindlimb" / "charles_hindlimb.osim", charles[0], n_poses=100)
    assert res["muscles"] == 13
    assert res["max_length_error_m"] <= 1e-9


def test_unsupported_joint_function_is_refused(tmp_path, data_root):
    from mbuild.core.errors import MbuildError
    from mbuild.inputs import osim_read

    text = (data_root / "charles-hindlimb" / "charles_hindlimb.osim").read_text()
    bad = text.replace("<coefficients>1.0 0.0</coefficients>", "<coefficients>2.0 0.0</coefficients>", 1)
    (tmp_path / "bad.osim").write_text(bad)
    with pytest.raises(MbuildError, match="LinearFunction 2.0 x"):
        osim_read.read(tmp_path / "bad.osim", warn=lambda s: None)
