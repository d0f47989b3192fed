"""The bound on what no continuous path can reach (validate.continuity), against OpenSim itself: a
ConditionalPathPoint 15 mm off the straight path at its switch makes the length jump there, and the
bound must be that jump over the coordinate's range; placed on the path (OpenSim's own habit), no
jump and no bound. The report names the pair as out of reach."""

from __future__ import annotations

import opensim
import pytest

import osim_synth
from mbuild.apps.convert import convert
from mbuild.report.conversion import validate
from mbuild.validate.continuity import continuity_bounds
from mbuild.validate.twin import Twin


def _twin(name, tmp_path):
    src = osim_synth.build(name, tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    return src, tmp_path / "out" / f"{src.stem}.xml"


def _opensim_jump(src) -> tuple[float, float]:
    """The extensor's length jump at the switch (elbow 1.0 rad; OpenSim tests the range with a
    tolerance of 1e-5 or so): the change across +-1 mrad less what its moment arms account for; and
    the elbow's range."""
    m = opensim.Model(str(src))
    s = m.initSystem()
    c = m.getCoordinateSet().get("elbow_flex")
    mu = m.getMuscles().get("extensor")
    L, r = [], []
    for x in (1.0 - 1e-3, 1.0 + 1e-3):
        c.setValue(s, x)
        m.realizePosition(s)
        L.append(mu.getLength(s))
        r.append(mu.computeMomentArm(s, c))
    return L[1] - L[0] + 0.5 * (r[0] + r[1]) * 2e-3, c.getRangeMax() - c.getRangeMin()


def test_bound_is_the_jump_over_the_range(tmp_path):
    src, mjcf = _twin("conditional_jump", tmp_path)
    jump, span = _opensim_jump(src)
    assert abs(jump) > 1e-3  # the model does what it says: a millimetre-scale jump
    twin = Twin(src, mjcf)
    # one coordinate: every line is the same, at the default or at any pose
    bound = continuity_bounds(twin, [("extensor", "elbow_flex")], [{}, {"elbow_flex": 0.4}])
    assert bound[("extensor", "elbow_flex")] == pytest.approx(abs(jump) / span, rel=1e-3)


def test_no_bound_without_a_jump(tmp_path):
    src, mjcf = _twin("conditional", tmp_path)
    jump, span = _opensim_jump(src)
    assert abs(jump) < 1e-7
    bound = continuity_bounds(Twin(src, mjcf), [("extensor", "elbow_flex")], [{}])
    assert bound[("extensor", "elbow_flex")] < 1e-9


def test_report_names_the_pair_out_of_reach(tmp_path):
    """At random poses the conversion misses by at least the bound (in expectation), so with enough
    of them the pair is outside the bar and named out of reach; along the 11-point sweep it may pass,
    the fit free to switch between the samples (what random poses exist to catch)."""
    src, mjcf = _twin("conditional_jump", tmp_path)
    r = validate(src, mjcf, tmp_path / "report", n_poses=2, n_sweep=11, n_combined=32)
    (combined,) = [p for p in r["combined"]["pairs"] if p["muscle"] == "extensor"]
    assert not combined["within_bar"], combined
    assert combined["continuity_bound_m"] > combined["bar_m"], combined
    assert combined["out_of_reach"] and r["counts"]["pairs_out_of_reach_combined"] == 1
    text = (tmp_path / "report" / "validation.md").read_text()
    assert "out of reach of any continuous path" in text and "extensor x elbow_flex" in text
