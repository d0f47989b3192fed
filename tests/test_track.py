"""mbuild track: keypoint formats, bad input, synthetic truth, the real clip, Dask = serial."""

from __future__ import annotations

import csv
import json

import h5py
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mbuild.apps import track_dask, track_ik as ik
from mbuild.cli import main
from mbuild.engines.mujoco_markers import MarkerModel
from mbuild.core.errors import MbuildError
from mbuild.inputs import keypoints as kpio

from conftest import REPO

MAP = REPO / "sources" / "mocap" / "mouse_keypoints.yaml"
CLIP = "mocap/mouse_mocap_frames_0000-1799.h5"


def _kp(seed=0, F=7, names=("A", "B_1", "C")):
    xyz = np.random.default_rng(seed).normal(0, 30, (F, len(names), 3))
    xyz[2, 1] = np.nan
    return list(names), xyz


def _write_csv(path, names, xyz):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + [f"{n}_{a}" for n in names for a in "xyz"])
        for i, row in enumerate(xyz):
            w.writerow([i / 50] + ["" if not np.isfinite(v) else repr(float(v)) for v in row.ravel()])


def test_formats_round_trip_and_opensim_reads_trc(tmp_path):
    import opensim

    names, xyz = _kp()
    (tmp_path / "k.trc").write_text(kpio.trc_text(names, xyz, 50.0))
    _write_csv(tmp_path / "k.csv", names, xyz)
    with h5py.File(tmp_path / "k.h5", "w") as f:
        f.create_dataset("tracks", data=xyz[:, None])
        f.attrs["keypoint_names"] = np.array(names, dtype=object)
    for ext in ("trc", "csv", "h5"):
        kp = kpio.read(tmp_path / f"k.{ext}")
        assert kp.names == names
        np.testing.assert_allclose(kp.xyz, xyz, atol=1e-6, equal_nan=True)
    assert kpio.read(tmp_path / "k.trc").rate == 50.0 and abs(kpio.read(tmp_path / "k.csv").rate - 50.0) < 1e-9
    # OpenSim, the oracle of the format, reads the .trc we write, gaps included
    table = opensim.TimeSeriesTableVec3(str(tmp_path / "k.trc"))
    assert list(table.getColumnLabels()) == names and table.getNumRows() == len(xyz)
    v = table.getRowAtIndex(4)[2]
    np.testing.assert_allclose([v.get(0), v.get(1), v.get(2)], xyz[4, 2], atol=1e-5)
    assert np.isnan(table.getRowAtIndex(2)[1].get(0))
    # and we read what OpenSim writes
    opensim.TRCFileAdapter().write(table, str(tmp_path / "o.trc"))
    np.testing.assert_allclose(kpio.read(tmp_path / "o.trc").xyz, xyz, atol=1e-4, equal_nan=True)


def test_bad_keypoint_files(tmp_path):
    with h5py.File(tmp_path / "two.h5", "w") as f:
        f.create_dataset("tracks", data=np.zeros((5, 3, 2)))
        f.attrs["keypoint_names"] = np.array(["a", "b", "c"], dtype=object)
    with pytest.raises(MbuildError, match=r"frames x keypoints x 3.*\(5, 3, 2\)") as e:
        kpio.read(tmp_path / "two.h5")
    assert e.value.file.endswith("two.h5") and e.value.key == "tracks"
    with h5py.File(tmp_path / "nonames.h5", "w") as f:
        f.create_dataset("tracks", data=np.zeros((5, 3, 3)))
    with pytest.raises(MbuildError, match="keypoint_names"):
        kpio.read(tmp_path / "nonames.h5")
    (tmp_path / "bad.csv").write_text("A_x,A_y,A_q\n1,2,3\n")
    with pytest.raises(MbuildError, match="A_x, A_y, A_z"):
        kpio.read(tmp_path / "bad.csv")
    (tmp_path / "k.json").write_text("{}")
    with pytest.raises(MbuildError, match="unknown keypoint format"):
        kpio.read(tmp_path / "k.json")


def test_gaps_interpolated_or_left_out():
    xyz = np.tile(np.arange(40.0)[:, None, None], (1, 2, 3))
    xyz[5:8, 0] = np.nan      # short: interpolated, half weight
    xyz[10:30, 1] = np.nan    # long: left out
    filled, w, rep = ik.fill_gaps(xyz, max_gap=10)
    np.testing.assert_allclose(filled[5:8, 0, 0], [5, 6, 7])
    assert (w[5:8, 0] == 0.5).all() and (w[10:30, 1] == 0).all() and w[0, 0] == 1
    assert rep == {0: [3, 0], 1: [0, 20]}


def _cli(capsys, *args):
    with pytest.raises(SystemExit) as e:
        main(list(map(str, args)))
    out = capsys.readouterr()
    return e.value.code, out.out, out.err


def test_bad_input_exit_2(tmp_path, built_mouse, capsys):
    names, xyz = _kp(names=("Nose", "Head", "Ear_L"))
    _write_csv(tmp_path / "k.csv", names, xyz)
    code, _, err = _cli(capsys, "track", built_mouse, tmp_path / "k.csv", "--out", tmp_path / "o")
    assert code == 2 and "keypoints of the map not in the data" in err and "Traceback" not in err
    bad = MAP.read_text().replace("Nose: {body: Head,", "Nose: {body: Snout,")
    (tmp_path / "map.yaml").write_text(bad)
    code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--map", tmp_path / "map.yaml", "--out", tmp_path / "o")
    assert code == 2 and "keypoints.Nose.body" in err and "Snout" in err
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "0:30", "--out", tmp_path / "mine")
    assert code == 2 and "not written by mbuild" in err and (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    before = sorted(p.name for p in built_mouse.iterdir())
    code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "0:30", "--out", built_mouse)
    assert code == 2 and "not an earlier track" in err and sorted(p.name for p in built_mouse.iterdir()) == before
    code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "50:20", "--out", tmp_path / "o")
    assert code == 2 and "--frames" in err
    with h5py.File(tmp_path / "flat.h5", "w") as f:  # 2-D points: a wrong shape
        f.create_dataset("tracks", data=np.zeros((5, 1, 34, 2)))
        f.attrs["keypoint_names"] = np.array([f"k{i}" for i in range(34)], dtype=object)
    code, _, err = _cli(capsys, "track", built_mouse, tmp_path / "flat.h5", "--out", tmp_path / "o")
    assert code == 2 and "flat.h5: tracks: expected frames x keypoints x 3" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_weights_and_gaps(tmp_path, built_mouse, data_root, capsys):
    """A map that leaves four tail keypoints out (weight 0), and data with a short and a long gap:
    the gaps are said, the fit holds."""
    kp = kpio.read(data_root / CLIP)
    xyz = kp.xyz[:40].copy()
    xyz[10:14, kp.index("Nose")] = np.nan    # 4 frames: interpolated
    xyz[5:30, kp.index("Elbow_L")] = np.nan  # 25 frames: left out
    _write_csv(tmp_path / "k.csv", kp.names, xyz)
    text = MAP.read_text()
    for n in ("Tail_2", "Tail_3", "Tail_4", "TailTip"):
        text = text.replace(f"  {n}: {{body:", f"  {n}: {{weight: 0, body:")
    (tmp_path / "map.yaml").write_text(text)
    code, log, err = _cli(capsys, "track", built_mouse, tmp_path / "k.csv", "--map", tmp_path / "map.yaml",
                          "--out", tmp_path / "o", "--no-pictures")
    assert code == 0, err
    assert "keypoint Nose: 4 missing frames interpolated" in log and "keypoint Elbow_L: 0 missing frames interpolated" in log
    s = json.loads((tmp_path / "o" / "track.json").read_text())
    assert s["keypoints_used"] == 30 and s["gaps"]["Elbow_L"] == {"interpolated": 0, "left_out": 25}
    assert s["median_residual_mm"] < 2.5 and abs(s["rate_hz"] - 50.0) < 1e-9  # the csv's time column: 50 /s
    d = np.load(tmp_path / "o" / "track.npz")
    R, names = d["residual_mm"], list(d["keypoint_names"])
    assert np.isnan(R[5:30, names.index("Elbow_L")]).all() and np.isfinite(R[10:14, names.index("Nose")]).all()


def test_synthetic_truth(built_mouse):
    """Keypoints made by the model itself at known random combined poses (every limited joint in the
    middle 60 % of its range, any heading) with known offsets (the map's +- 2 mm per axis) and 0.5 mm
    noise: the offset fit and the IK find the poses and offsets back."""
    kmap = kpio.read_map(MAP)
    names, bodies = kmap.names(), [m.body for m in kmap.markers]
    off0 = np.array([m.offset for m in kmap.markers])
    rng = np.random.default_rng(1)
    truth_off = off0 + rng.uniform(-0.002, 0.002, off0.shape)
    xml = built_mouse / "mouse.xml"
    gen = MarkerModel(xml, bodies, truth_off)

    def pose():
        q = gen.rest()
        q[gen.lim_idx] = gen.lim_lo + rng.uniform(0.2, 0.8, len(gen.lim_idx)) * (gen.lim_hi - gen.lim_lo)
        R = Rotation.from_euler("zyx", [rng.uniform(-np.pi, np.pi), *rng.normal(0, 0.1, 2)]).as_matrix()
        return gen.set_root(q, R, np.array([*rng.uniform(-0.1, 0.1, 2), 0.02]))

    keys, F = [pose() for _ in range(3)], 30
    Q = []
    for f in range(F):
        s = f / (F - 1) * (len(keys) - 1)
        i = min(int(s), len(keys) - 2)
        q = (1 - (s - i)) * keys[i] + (s - i) * keys[i + 1]
        q[3:7] /= np.linalg.norm(q[3:7])
        Q.append(q)
    Q = np.array(Q)
    Y = np.stack([gen.forward(q) for q in Q]) + rng.normal(0, 0.0005, (F, len(names), 3))
    W = np.ones((F, len(names)))
    # (1) the IK alone, offsets known: the bones are where they were
    tr = ik.Tracker(MarkerModel(xml, bodies, truth_off), np.ones(len(names)), [names.index(n) for n in kmap.trunk])
    Qk = tr.track(Y, W)
    # (2) the offsets fitted from the map's
    fast = ik.Settings(offset_frames=14, offset_rounds=4)
    tr2 = ik.Tracker(MarkerModel(xml, bodies, off0), np.ones(len(names)), [names.index(n) for n in kmap.trunk], fast)
    off, _ = tr2.fit_offsets(Y, W)
    Qf = tr2.track(Y, W)

    def body_err(Qa):
        e = []
        for q, qt in zip(Qa, Q):
            gen.forward(qt)
            xt = gen.d.xpos[1:].copy()
            gen.forward(q)
            e.append(np.linalg.norm(gen.d.xpos[1:] - xt, axis=1))
        return np.array(e) * 1e3

    def angle_err(Qa, joint):
        a = gen.m.joint(joint).qposadr[0]
        return np.degrees(np.median(np.abs(Qa[:, a] - Q[:, a])))

    ek, ef = body_err(Qk), body_err(Qf)
    assert np.median(ef) < 1.8 and np.percentile(ef, 95) < 3.2, (np.median(ef), np.percentile(ef, 95))
    assert np.median(ek) < 0.8 and np.percentile(ek, 95) < 1.8, (np.median(ek), np.percentile(ek, 95))
    # limb angles with a long lever (the markers a bone's length apart): median error, degrees
    for j, known in (("LKnee_flexion", 2.0), ("RKnee_flexion", 2.0), ("LHip_flexion", 4.5), ("RElbow_flexion", 3.0),
                     ("LShoulder_flexion", 8.0)):
        assert angle_err(Qk, j) < known, (j, angle_err(Qk, j))
        assert angle_err(Qf, j) < 14.0, (j, angle_err(Qf, j))
    root_err = np.linalg.norm(Qf[:, :3] - Q[:, :3], axis=1).max() * 1e3
    assert root_err < 2.5, root_err
    e0 = np.linalg.norm(off0 - truth_off, axis=1) * 1e3
    e1 = np.linalg.norm(off - truth_off, axis=1) * 1e3
    # offsets and poses trade off (a marker 2 mm along its bone is a joint angle away): the fit must
    # at least shrink the offsets' error by a third, and leave none beyond 3 mm
    assert np.median(e1) < 0.67 * np.median(e0) and e1.max() < 3.0, (np.median(e0), np.median(e1), e1.max())
    R = tr2.residuals(Qf, Y)
    assert np.median(R) < 1.0  # 0.5 mm per axis of noise: 0.8 mm median distance
    assert gen.beyond_limits(Qf) == 0.0


def _markers(d):
    m = mujoco.MjModel.from_xml_path(str(d["model"]))
    data = mujoco.MjData(m)
    ids = [m.body(str(b)).id for b in d["marker_body"]]
    out = []
    for q in d["qpos"]:
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        out.append(data.xpos[ids] + np.einsum("kij,kj->ki", data.xmat[ids].reshape(-1, 3, 3), d["marker_offset"]))
    return np.array(out)


def _recompute(npz):
    """The residuals from track.npz alone, with MuJoCo: what anyone can check."""
    d = np.load(npz)
    m = mujoco.MjModel.from_xml_path(str(d["model"]))
    data = mujoco.MjData(m)
    T = d["world_from_mocap"]
    res = []
    for q, y in zip(d["qpos"], d["keypoints_world"]):
        data.qpos[:] = q
        mujoco.mj_kinematics(m, data)
        ids = [m.body(str(b)).id for b in d["marker_body"]]
        p = data.xpos[ids] + np.einsum("kij,kj->ki", data.xmat[ids].reshape(-1, 3, 3), d["marker_offset"])
        res.append(np.linalg.norm(p - y, axis=1) * 1e3)
    return d, T, np.array(res)


@pytest.mark.slow
def test_real_clip(tmp_path, built_mouse, data_root, capsys):
    import opensim

    out = tmp_path / "t"
    code, log, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "300:380", "--out", out, "--data", data_root)
    assert code == 0, err
    d, T, res = _recompute(out / "track.npz")
    raw = kpio.read(data_root / CLIP).xyz[300:380][:, [list(kpio.read(data_root / CLIP).names).index(str(n))
                                                        for n in d["keypoint_names"]]]
    np.testing.assert_allclose(raw @ T[:3, :3].T + T[:3, 3], d["keypoints_world"], atol=1e-12)
    assert len(res) == 80
    assert np.median(res) <= 2.5 and np.percentile(res, 95) <= 7.0, (np.median(res), np.percentile(res, 95))
    summary = json.loads((out / "track.json").read_text())
    assert summary["keypoints_used"] >= 30 and summary["max_limit_excursion"] == 0.0
    assert "100 assumed" in summary["rate_source"]
    # the lab frame: the paws' lowest points on z = 0, z up (the trunk above the paws)
    names = list(d["keypoint_names"])
    yw = d["keypoints_world"]
    assert yw[:, names.index("Trunk"), 2].mean() > yw[:, names.index("Heel_L"), 2].mean() + 0.01
    # OpenSim reads the .mot and puts the bones where MuJoCo does
    table = opensim.TimeSeriesTable(str(out / "coordinates.mot"))
    model = opensim.Model(str(built_mouse / "mouse.osim"))
    state = model.initSystem()
    labels, row = list(table.getColumnLabels()), table.getRowAtIndex(60)
    for i, lab in enumerate(labels):
        c = model.getCoordinateSet().get(lab)
        c.setValue(state, np.radians(row[i]) if c.getMotionType() == 1 else row[i], False)
    model.realizePosition(state)
    m = mujoco.MjModel.from_xml_path(str(d["model"]))
    md = mujoco.MjData(m)
    md.qpos[:] = d["qpos"][60]
    mujoco.mj_kinematics(m, md)
    for b in ("Head", "LTarsus", "RMetaCarpus3", "Tail20"):
        p = model.getBodySet().get(b).getPositionInGround(state)
        np.testing.assert_allclose([p.get(0), p.get(1), p.get(2)], md.xpos[m.body(b).id], atol=1e-6)
    assert opensim.TimeSeriesTableVec3(str(out / "keypoints.trc")).getNumRows() == 80
    assert (out / "track_strip.png").is_file() and (out / "track.md").is_file()
    # a second run replaces its own earlier output
    code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "300:330", "--out", out, "--data", data_root,
                        "--no-pictures")
    assert code == 0, err
    assert np.load(out / "track.npz")["qpos"].shape[0] == 30
    # along the motion: no ground reaction force is measured, so the root carries the weight
    code, _, err = _cli(capsys, "analyse", "motion", out)
    assert code == 0, err
    mo = json.loads((out / "motion" / "motion.json").read_text())
    assert 0.7 < mo["root_force_BW"]["median"] < 1.5 and not mo["mujoco_warnings"]
    mz = np.load(out / "motion" / "motion.npz")
    assert mz["so_activation"].min() >= 0 and mz["so_activation"].max() <= 1
    assert np.isfinite(mz["qfrc_inverse"]).all() and (mz["l_m_norm"] > 0).all()
    assert (out / "motion" / "motion.png").is_file() and (out / "motion" / "static_optimisation.csv").is_file()


def test_stitch_blends_across_seams():
    spans = track_dask.clips(100, 40, 10)
    assert spans == [(0, 40), (30, 70), (60, 100)]
    Q = np.zeros((100, 2))
    parts = [(a, b, np.full((b - a, 2), float(i))) for i, (a, b) in enumerate(spans)]
    S = track_dask.stitch(parts, 100, None)
    assert (S[:30] == 0).all() and (S[40:60] == 1).all() and (S[70:] == 2).all()
    assert np.all(np.diff(S[:, 0]) >= 0) and np.diff(S[:, 0]).max() < 0.1


@pytest.mark.slow
def test_dask_equals_serial(tmp_path, built_mouse, data_root, capsys):
    """Two local workers fitting overlapping clips give the serial fit, within tolerance."""
    a, b = tmp_path / "serial", tmp_path / "dask"
    for out, extra in ((a, ["--no-pictures"]), (b, ["--clip", "30", "--workers", "2", "--no-pictures"])):
        code, _, err = _cli(capsys, "track", built_mouse, CLIP, "--frames", "600:660", "--out", out,
                            "--data", data_root, *extra)
        # (the offset fit is the same in both: its frames and start do not depend on --clip)
        assert code == 0, err
    da, db = np.load(a / "track.npz"), np.load(b / "track.npz")
    np.testing.assert_array_equal(da["marker_offset"], db["marker_offset"])
    ra, rb = da["residual_mm"], db["residual_mm"]
    assert abs(np.median(ra) - np.median(rb)) < 0.25 and abs(np.percentile(ra, 95) - np.percentile(rb, 95)) < 1.0
    # the fitted markers themselves (what the keypoints determine; the digits' roll about a wrist whose
    # two keypoints are 2 mm apart is not determined, and clips started apart may differ there)
    pa, pb = _markers(da), _markers(db)
    err = np.linalg.norm(pa - pb, axis=2) * 1e3
    assert np.median(err) < 0.5 and err.max() < 4.0, (np.median(err), err.max())
