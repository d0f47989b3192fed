"""A coordinate whose model states no range (OpenSim's default, -10..10 rad, applies) is fitted and
validated over the knots of the splines it drives (inputs.osim_ranges): a rat hindlimb's knee splines
cover -2.6..-0.35 rad, and fitted over +-10 rad its body frames were 2 cm off. OpenSim is the oracle:
body frames and moment arms within the bar over the knots, the report and the recipe say so, and a
coordinate with a stated range keeps it."""

from __future__ import annotations

import hashlib

import mujoco
import opensim
import yaml

import osim_synth as synth
from mbuild.apps.convert import convert
from mbuild.inputs import osim_ranges
from mbuild.report.conversion import validate


def test_rangeless_coordinate_takes_its_splines_knots(tmp_path):
    src = synth.custom_rangeless(tmp_path)
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    m = opensim.Model(str(src))
    assert not osim_ranges.stated(m.getCoordinateSet().get("flex"))
    assert osim_ranges.stated(m.getCoordinateSet().get("abd"))
    assert m.getCoordinateSet().get("flex").getRangeMax() == 10.0  # OpenSim's default, as loaded
    convert(src, tmp_path / "out", to=("mjcf", "recipe"), validate=False, warn=lambda s: None)
    mjcf = tmp_path / "out" / f"{src.stem}.xml"
    mujoco.MjModel.from_xml_path(str(mjcf))
    found = yaml.safe_load((tmp_path / "out" / "recipe.yaml").read_text())["found"]
    assert list(found["ranges"]) == ["flex"], found.get("ranges")
    r = validate(src, mjcf, tmp_path / "report", n_poses=8, n_sweep=11)
    assert r["ranges_from_splines"] == {"flex": [0.4, 1.6]}
    assert r["frames"]["max_dp_m"] < 1e-4, r["frames"]
    bad = [(p["muscle"], p["coordinate"], p["reason"]) for p in r["pairs"] if not p["within_bar"]]
    assert r["pairs"] and not bad, bad
    assert "states no range" in (tmp_path / "report" / "validation.md").read_text()
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before  # the input is never written


def test_rangeless_range_includes_the_default(tmp_path):
    """The default value outside the knots widens the range to it: MuJoCo's qpos0 is there."""
    src = synth.custom_rangeless(tmp_path, default=2.0)
    m = opensim.Model(str(src))
    assert osim_ranges.apply(opensim, m) == {"flex": (0.4, 2.0)}


def test_stated_range_is_kept(tmp_path):
    src = synth.custom_simmspline(tmp_path)
    m = opensim.Model(str(src))
    assert osim_ranges.apply(opensim, m) == {}
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    r = validate(src, tmp_path / "out" / f"{src.stem}.xml", tmp_path / "report", n_poses=4, n_sweep=11)
    assert "ranges_from_splines" not in r
