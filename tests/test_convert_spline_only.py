"""A coordinate that drives only spline-shaped transform axes converts (it was refused): a spline
that is the identity (MoBL-ARMS's wrist, x = y) is the coordinate's own axis; any other coordinate
gets a hidden joint on a massless carrier that its axes follow by equalities. OpenSim is the oracle:
body frames at random poses and every muscle x coordinate moment arm within the bar."""

from __future__ import annotations

import mujoco
import pytest

import osim_synth_forces as synth
from mbuild.apps.convert import convert
from mbuild.report.conversion import validate


@pytest.mark.parametrize("name", ["spline_only", "spline_identity"])
def test_spline_only_coordinate(tmp_path, name):
    src = synth.build(name, tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    mjcf = tmp_path / "out" / f"{src.stem}.xml"
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    carrier = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "flex_coordinate")
    assert (carrier >= 0) == (name == "spline_only")
    r = validate(src, mjcf, tmp_path / "report", n_poses=8, n_sweep=11)
    assert r["frames"]["max_dp_m"] < 1e-4, r["frames"]
    assert not r["unmapped_mujoco_joints"], r["unmapped_mujoco_joints"]
    bad = [(p["muscle"], p["coordinate"], p["reason"]) for p in r["pairs"] if not p["within_bar"]]
    assert r["pairs"] and not bad, bad
