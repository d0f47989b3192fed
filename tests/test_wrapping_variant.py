"""recipes/mouse-wrapping.yaml (Charles's wrap objects exported natively instead of the via-point
polylines) is a model we ship: it builds, reports Fig. 6 in OpenSim and MuJoCo side by side, and is
dropped onto the floor in both engines it targets."""

from __future__ import annotations

import json

import pytest

from mbuild.apps.simulate import run

pytestmark = pytest.mark.slow


def test_fig6_of_the_wrapped_paths_in_both_engines(built_mouse_wrapping):
    """The six Fig. 6 curves from OpenSim's and MuJoCo's own wrapping of the exported files, side
    by side: the engines wrap differently (MuJoCo's side sites, OpenSim's quadrants), but each
    muscle's RMS against Charles stays within 0.005 of thigh length between them."""
    hl = json.loads((built_mouse_wrapping / "report" / "validation.json").read_text())["hindlimb"]
    assert hl["paths"] == "wrapping"
    rows = hl["fig6_engines"]
    assert len(rows) == 6
    for name, r in rows.items():
        assert len(r["opensim_m"]) == len(r["mujoco_m"]) > 5, name
        assert abs(r["rms_opensim"] - r["rms_mujoco"]) < 0.005, (name, r["rms_opensim"], r["rms_mujoco"])


def test_wrapping_variant_drops_in_mujoco(built_mouse_wrapping):
    r = run(built_mouse_wrapping, "mujoco", 0.5, log=lambda s: None)
    assert r.finite and not r.warnings, r.lines()
    assert r.seconds == pytest.approx(0.5)
    assert r.max_limit_excess_deg < 5.0, r.lines()
    assert r.contacts > 0, r.lines()


def test_wrapping_variant_drops_in_opensim(built_mouse_wrapping):
    pytest.importorskip("opensim")
    from mbuild.apps.simulate import opensim as engine

    # from 1 mm: about 14 ms of free fall, then the paws reach the floor
    r = engine.simulate(built_mouse_wrapping, 0.02, None, log=lambda *_: None, drop=0.001)
    assert r.finite and not r.warnings, r.lines()
    assert r.seconds == pytest.approx(0.02)
    assert r.max_limit_excess_deg < 5.0, r.lines()
    assert r.data["lowest_sphere_seen_m"] < 2e-4, r.lines()
