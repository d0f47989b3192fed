"""`mbuild.validate.conversion` itself, OpenSim as the oracle: on OpenSim's Arm26 written to MJCF by the
existing reader and exporter (exact frames, straight-line paths where OpenSim wraps), and on copies of
that MJCF broken on purpose, which it must catch."""

from __future__ import annotations

import filecmp
import warnings
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from mbuild.validate.twin import Twin
from mbuild.report.conversion import validate


def arm26(data_root: Path) -> Path:
    return data_root / "opensim-models" / "Arm26" / "arm26.osim"


@pytest.fixture(scope="module")
def arm26_mjcf(tmp_path_factory, data_root) -> Path:
    """Arm26 through `osim_read` + `mjcf.export`, with the two things that keep MuJoCo from loading it
    patched (issue 9): its massless base gets a token mass, the undefined limit time constant a value."""
    from mbuild.backends import mjcf
    from mbuild.inputs import osim_read
    from mbuild.stages import pipeline

    model = osim_read.read(arm26(data_root), warn=lambda *a: None)
    for b in model.bodies.values():
        if b.inertial.mass <= 0:
            b.inertial.mass, b.inertial.inertia = 1e-6, np.eye(3) * 1e-9
    out = tmp_path_factory.mktemp("arm26") / "arm26.xml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the limit time constant's division by zero
        pipeline.prepare_writers(model)
        mjcf.export(model, out)
    out.write_text(out.read_text().replace('solreflimit="inf 1.0"', 'solreflimit="0.02 1.0"'))
    return out


def _edit(src: Path, dst: Path, xpath: str, attr: str, shift) -> Path:
    doc = etree.parse(str(src))
    el = doc.getroot().xpath(xpath)[0]
    el.set(attr, " ".join(repr(float(a) + b) for a, b in zip(el.get(attr).split(), shift)))
    doc.write(str(dst))
    return dst


def test_arm26_frames_exact_and_wrapping_flagged(arm26_mjcf, data_root, tmp_path):
    r = validate(arm26(data_root), arm26_mjcf, tmp_path / "report", n_poses=6, n_sweep=11, conversion_time=0.5)
    assert r["frames"]["max_dp_m"] <= 1e-9 and r["frames"]["max_dR_rad"] <= 1e-9
    assert not r["frames"]["missing_bodies"] and not r["missing_tendons"]
    pairs = r["pairs"]
    # every Arm26 muscle crosses the elbow or the shoulder
    assert {p["muscle"] for p in pairs} == {"TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"}
    assert all(p["coordinate"] in ("r_shoulder_elev", "r_elbow_flex") for p in pairs)
    # this exporter drops wrap objects: only wrapping can put a pair outside the bar, and it does
    bad = [p for p in pairs if not p["within_bar"]]
    assert bad and all("wrapping" in p["reason"] for p in bad)
    text = (tmp_path / "report" / "validation.md").read_text()
    assert "0.50 s" in text and "gravity differs" in text  # the exporter writes z-up gravity
    for p in bad:
        assert f"| {p['muscle']} | {p['coordinate']} |" in text
    assert (tmp_path / "report" / "failing_pairs_1.png").stat().st_size > 0
    assert len((tmp_path / "report" / "pairs.csv").read_text().splitlines()) == len(pairs) + 1


def test_moment_arm_is_minus_tendon_length_derivative(arm26_mjcf, data_root):
    """MuJoCo's moment arm from the tendon Jacobian equals -dL/dq of the tendon lengths by central
    differences, and OpenSim's computeMomentArm its own -dL/dq (the sign convention of both sides)."""
    from mbuild.validate.conversion import _pose_derivative

    t = Twin(arm26(data_root), arm26_mjcf)
    muscles = t.os.getMuscles()
    h = 1e-6
    for coord, q in (("r_elbow_flex", 0.4), ("r_shoulder_elev", 0.2)):
        for k in range(muscles.getSize()):
            m = muscles.get(k)
            tid = t.tendon_id(m.getName())
            L = {}
            for s in (-h, h):
                t.pose({coord: q + s})
                t.mj_pose(t.qpos())
                L[s] = (m.getLength(t.state), float(t.md.ten_length[tid]))
            t.pose({coord: q})
            qp = t.qpos()
            t.mj_pose(qp)
            J = t.tendon_jacobian()[tid]
            r_mj = -float(J @ _pose_derivative(t, coord, t.values(), qp))
            r_os = m.computeMomentArm(t.state, t.coord_obj[coord])
            assert r_mj == pytest.approx(-(L[h][1] - L[-h][1]) / (2 * h), abs=1e-7)
            # OpenSim's computeMomentArm and the difference of its own lengths part by up to 1.5 % on
            # a wrapping path (BIClong over its ellipsoid at the shoulder, measured); the sign is what
            # this checks
            assert r_os == pytest.approx(-(L[h][0] - L[-h][0]) / (2 * h), rel=0.02, abs=1e-9)


def test_broken_mjcf_is_caught(arm26_mjcf, data_root, tmp_path):
    # the forearm 2 mm off along x: its frame error is the shift, the humerus stays exact
    moved = _edit(arm26_mjcf, tmp_path / "moved.xml", "//body[@name='r_ulna_radius_hand']", "pos", [0.002, 0, 0])
    r = validate(arm26(data_root), moved, None, n_poses=5, n_sweep=5)
    err = {b["body"]: b["max_dp_m"] for b in r["frames"]["bodies"]}
    assert err["r_ulna_radius_hand"] == pytest.approx(0.002, abs=1e-12)
    assert err["r_humerus"] <= 1e-12
    # the short biceps' insertion (a muscle this exporter gets right) 6 mm off: its length is off by
    # up to 6 mm and its elbow moment arm leaves the bar; no other muscle changes
    last = etree.parse(str(arm26_mjcf)).getroot().xpath("//tendon/spatial[@name='BICshort']/site")[-1].get("site")
    site = _edit(arm26_mjcf, tmp_path / "site.xml", f"//site[@name='{last}']", "pos", [0.006, 0.0, 0.0])
    base = {(p["muscle"], p["coordinate"]): p for p in validate(arm26(data_root), arm26_mjcf, None, n_poses=4, n_sweep=11)["pairs"]}
    assert base[("BICshort", "r_elbow_flex")]["within_bar"]
    r = validate(arm26(data_root), site, None, n_poses=4, n_sweep=11)
    bic = next(p for p in r["pairs"] if (p["muscle"], p["coordinate"]) == ("BICshort", "r_elbow_flex"))
    assert 1e-3 < bic["max_dL_m"] <= 0.006 + 1e-12
    assert not bic["within_bar"]
    others = [p for p in r["pairs"] if p["muscle"] != "BICshort"]
    assert all(p["rms_m"] == base[(p["muscle"], p["coordinate"])]["rms_m"] for p in others)


def test_report_is_deterministic(arm26_mjcf, data_root, tmp_path):
    for name in ("a", "b"):
        validate(arm26(data_root), arm26_mjcf, tmp_path / name, n_poses=4, n_sweep=7, conversion_time=1.25)
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "b").iterdir())
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "a", tmp_path / "b", files, shallow=False)
    assert not mismatch and not errors


def test_ball_joint_posed_from_opensim(tmp_path):
    """A MuJoCo ball joint has no coordinate of its own: its quaternion is solved from OpenSim's body
    orientation, and moment arms about one of OpenSim's ball angles come from OpenSim posed either
    side. The synthetic BallJoint model, converted, with its three hinges replaced by one ball, must
    still agree with OpenSim in frames and moment arms."""
    import osim_synth
    from mbuild.apps.convert import convert

    osim_path = osim_synth.build("ball", tmp_path)
    convert(osim_path, tmp_path / "out", to=("mjcf",), validate=False)
    doc = etree.parse(str(tmp_path / "out" / "ball.xml"))
    hinges = doc.getroot().xpath("//body[@name='lower']/joint")
    assert [j.get("name") for j in hinges] == ["sh_x", "sh_y", "sh_z"]
    hinges[0].getparent().replace(hinges[0], etree.Element("joint", name="shoulder", type="ball"))
    for j in hinges[1:]:
        j.getparent().remove(j)
    doc.write(str(tmp_path / "ball_joint.xml"))
    r = validate(osim_path, tmp_path / "ball_joint.xml", None, n_poses=6, n_sweep=9)
    assert r["frames"]["max_dp_m"] <= 1e-9 and r["frames"]["max_dR_rad"] <= 1e-9
    assert {p["coordinate"] for p in r["pairs"]} == {"sh_x", "sh_y", "sh_z"}
    # the only approximation left is the central difference through OpenSim (step 1e-6 rad)
    assert all(p["rms_m"] <= 1e-6 for p in r["pairs"]), [(p["muscle"], p["coordinate"], p["rms_m"]) for p in r["pairs"]]


def test_unreadable_inputs_are_clean_errors(arm26_mjcf, data_root, tmp_path):
    from mbuild.core.errors import MbuildError

    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='x'><joint type='nonsense'/></body></worldbody></mujoco>")
    with pytest.raises(MbuildError, match="MuJoCo cannot load") as e:
        validate(arm26(data_root), bad, tmp_path / "report")
    assert str(bad) in str(e.value) and not (tmp_path / "report").exists()
    with pytest.raises(MbuildError, match="OpenSim cannot read") as e:
        validate(tmp_path / "missing.osim", arm26_mjcf, tmp_path / "report")
    assert "missing.osim" in str(e.value) and not (tmp_path / "report").exists()


def test_missing_coupling_is_caught(tmp_path):
    """The synthetic coupler model converted, then its `<equality joint>` removed: the wrist joint is
    reported loose, and the two-joint muscle's elbow moment arm (which OpenSim takes through the
    coupling) leaves the bar while the one-joint muscle's stays within it."""
    import osim_synth
    from mbuild.apps.convert import convert

    osim_path = osim_synth.build("coupler", tmp_path)
    convert(osim_path, tmp_path / "out", to=("mjcf",), validate=False)
    doc = etree.parse(str(tmp_path / "out" / "coupler.xml"))
    eqs = doc.getroot().xpath("//equality/joint[@joint1='wrist_flex']")
    assert len(eqs) == 1
    eqs[0].getparent().remove(eqs[0])
    doc.write(str(tmp_path / "uncoupled.xml"))
    good = {(p["muscle"], p["coordinate"]): p for p in validate(osim_path, tmp_path / "out" / "coupler.xml",
                                                                None, n_poses=3, n_sweep=9)["pairs"]}
    r = validate(osim_path, tmp_path / "uncoupled.xml", None, n_poses=3, n_sweep=9)
    assert r["loose_coordinates"] == {"wrist_flex": "coupled in OpenSim, free in MuJoCo"}
    pairs = {(p["muscle"], p["coordinate"]): p for p in r["pairs"]}
    assert good[("long_flexor", "elbow_flex")]["within_bar"] and not pairs[("long_flexor", "elbow_flex")]["within_bar"]
    assert pairs[("elbow_flexor", "elbow_flex")]["within_bar"]


def _sphere_tendon(side: str) -> str:
    """A hinge arm whose tendon wraps a sphere on the base, its side site at `side`: at "-0.15 0 0"
    MuJoCo takes the long way round past an elbow angle of about 1.44 (17.6 cm at once), at "0 0 0.15"
    never."""
    return f"""<mujoco><worldbody>
<body name="base"><geom name="ball" type="sphere" size="0.05" contype="0" conaffinity="0"/>
<site name="o" pos="0 0.12 0.01"/><site name="side" pos="{side}"/>
<body name="arm"><joint name="j" type="hinge" axis="0 0 1" range="-1.5 1.5"/>
<geom type="capsule" fromto="0 0 0 0 -0.2 0" size="0.005" contype="0" conaffinity="0"/>
<site name="i" pos="0.02 -0.15 0"/></body></body></worldbody>
<tendon><spatial name="t"><site site="o"/><geom geom="ball" sidesite="side"/><site site="i"/></spatial></tendon>
</mujoco>"""


@pytest.mark.parametrize("side, steps", [("-0.15 0 0", True), ("0 0 0.15", False)])
def test_mujoco_steps_finds_the_long_way_round(side, steps):
    """`mujoco_steps` (the validation's check of MuJoCo's own tendon lengths along lines between its
    combined poses) on a MuJoCo model as the Twin holds one."""
    import mujoco

    from mbuild.validate.conversion import STEP_TOL, mujoco_steps

    class Held:  # the Twin's MuJoCo side: tendon ids by muscle name, and poses set in MjData
        def __init__(self, xml):
            self.mj = mujoco.MjModel.from_xml_string(xml)
            self.md = mujoco.MjData(self.mj)

        def tendon_id(self, name):
            return mujoco.mj_name2id(self.mj, mujoco.mjtObj.mjOBJ_TENDON, name)

        def mj_pose(self, q):
            self.md.qpos[:] = q
            mujoco.mj_fwdPosition(self.mj, self.md)

        def qpos(self, values, solve_balls=True):
            return np.array([values["j"]])

    found = mujoco_steps(Held(_sphere_tendon(side)), ["t", "absent"], [{"j": -1.5}, {"j": 1.5}],
                         [np.array([-1.5]), np.array([1.5])])
    if steps:
        assert [s["muscle"] for s in found] == ["t"] and found[0]["step_m"] > 10 * STEP_TOL
        assert abs(-1.5 + 3.0 * found[0]["at"] - 1.44) < 0.05
    else:
        assert found == []
