"""`mbuild convert` on one small OpenSim model per joint and path feature (tests/osim_synth.py),
OpenSim as the oracle: the MJCF loads, every OpenSim body, coordinate and muscle is there by name,
gravity is OpenSim's, body frames agree to round-off wherever the conversion is exact, and every
muscle x coordinate moment arm is within the bar."""

from __future__ import annotations

import time

import pytest

import osim_synth
from mbuild.report.conversion import validate

# a fitted coupling (SimmSpline -> polynomial) may move a body by no more than the moment-arm bar's
# absolute floor: 0.1 mm
FITTED_FRAME_TOL = 1e-4


def _convert(name, tmp_path):
    from mbuild.apps.convert import convert

    osim_path = osim_synth.build(name, tmp_path)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    # validated here, not by convert, so that the test sees the validation it asks for
    convert(osim_path, out, to=("mjcf",), validate=False)
    elapsed = time.perf_counter() - t0
    mjcf = out / f"{osim_path.stem}.xml"
    assert mjcf.is_file(), f"convert wrote no {mjcf.name}"
    return osim_path, mjcf, elapsed


@pytest.mark.parametrize("name", osim_synth.MODELS)
def test_convert_synthetic(name, tmp_path):
    osim_path, mjcf, elapsed = _convert(name, tmp_path)
    r = validate(osim_path, mjcf, tmp_path / "report", n_poses=6, n_sweep=11, conversion_time=elapsed)
    assert not r["frames"]["missing_bodies"], r["frames"]["missing_bodies"]
    assert not r["missing_tendons"], r["missing_tendons"]
    assert not r["unmapped_mujoco_joints"], r["unmapped_mujoco_joints"]
    assert not r["loose_coordinates"], r["loose_coordinates"]
    assert r["gravity"]["mujoco"] == pytest.approx(r["gravity"]["opensim"], abs=1e-12)
    tol = 1e-9 if name in osim_synth.EXACT else FITTED_FRAME_TOL
    worst = max(r["frames"]["bodies"], key=lambda b: b["max_dp_m"])
    assert r["frames"]["max_dp_m"] <= tol, f"body {worst['body']} off by {worst['max_dp_m']:.3g} m"
    assert r["frames"]["max_dR_rad"] <= tol
    # every muscle is moved by some coordinate, and MuJoCo moves none that OpenSim does not
    assert {p["muscle"] for p in r["pairs"]} == set(_muscles(osim_path))
    assert not r["spurious_pairs"], r["spurious_pairs"]
    bad = [(p["muscle"], p["coordinate"], f"rms {p['rms_m'] * 1e3:.3f} mm > bar {p['bar_m'] * 1e3:.3f} mm",
            p["reason"]) for p in r["pairs"] if not p["within_bar"]]
    assert not bad, bad
    assert (tmp_path / "report" / "validation.md").is_file()


def _muscles(osim_path) -> list[str]:
    import opensim

    m = opensim.Model(str(osim_path))
    ms = m.getMuscles()
    return [ms.get(i).getName() for i in range(ms.getSize())]


def test_zero_width_conditional_point_left_out(tmp_path):
    """A ConditionalPathPoint active at one value of its coordinate alone (range [1, 1], as the Wrist
    model's [0, 0] points on a coupled coordinate): OpenSim drops it at every other value, so the
    conversion leaves it out and says so; at random poses MuJoCo's moment arms are OpenSim's."""
    import re

    import mujoco

    src = osim_synth.build("conditional", tmp_path)
    text = src.read_text()
    text, n = re.subn(r"<range>\s*1 2\.2\d*\s*</range>", "<range>1 1</range>", text)
    assert n == 1
    src.write_text(text)
    from mbuild.apps.convert import convert

    out = tmp_path / "out"
    convert(src, out, to=("mjcf", "recipe"), validate=False)
    mj = mujoco.MjModel.from_xml_path(str(out / "conditional.xml"))
    t = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_TENDON, "extensor")
    sites = [mj.wrap_objid[mj.tendon_adr[t] + k] for k in range(mj.tendon_num[t])]
    assert len(sites) == 3  # origin, via point, insertion: no carrier
    assert "left out: its range has zero width" in (out / "recipe.yaml").read_text()
    r = validate(src, out / "conditional.xml", None, n_poses=6, n_sweep=11)
    assert r["counts"]["pairs_combined"] == 1
    assert r["counts"]["pairs_within_bar_combined"] == 1
