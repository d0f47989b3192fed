"""Wrap objects on ground (not on a body): `mbuild convert` writes them to the .osim back end as
ground's own WrapObjectSet, and OpenSim is the oracle of the muscle lengths and moment arms of the
converted .osim against the source (tests/osim_synth.py's wrap_ground)."""

from __future__ import annotations

import numpy as np

import osim_synth


def _sweep(path, coord: str, muscle: str, n: int = 23):
    import opensim

    m = opensim.Model(str(path))
    state = m.initSystem()
    c = m.getCoordinateSet().get(coord)
    mu = m.getMuscles().get(muscle)
    qs = np.linspace(c.getRangeMin(), c.getRangeMax(), n)
    out = []
    for q in qs:
        c.setValue(state, float(q))
        m.realizePosition(state)
        out.append((mu.getLength(state), mu.computeMomentArm(state, c)))
    return m, np.array(out)


def test_ground_wrap_in_the_osim_output(tmp_path):
    from mbuild.apps.convert import convert

    src = osim_synth.build("wrap_ground", tmp_path)
    convert(src, tmp_path / "out", to=("osim",), validate=False, warn=lambda s: None)
    back, got = _sweep(tmp_path / "out" / "wrap_ground.osim", "elbow_flex", "extensor")
    _, want = _sweep(src, "elbow_flex", "extensor")
    ws = back.getGround().getWrapObjectSet()
    assert [ws.get(i).getName() for i in range(ws.getSize())] == ["ground_cyl"]
    # the cylinder bends the path over part of the range (else this would test nothing)
    straight = np.abs(want[:, 0] - _straight_length(src)).max()
    assert straight > 1e-3, f"the wrap changes the length by only {straight:.3g} m"
    assert np.abs(got - want).max() <= 1e-9, np.abs(got - want).max(axis=0)


def _straight_length(src):
    """The extensor's lengths with its wrap removed, over the same sweep."""
    import opensim

    m = opensim.Model(str(src))
    m.getMuscles().get("extensor").updGeometryPath().updWrapSet().clearAndDestroy()
    path = src.with_name("nowrap.osim")
    m.printToXML(str(path))
    return _sweep(path, "elbow_flex", "extensor")[1][:, 0]


def test_ground_wrap_in_the_mjcf(tmp_path):
    from mbuild.apps.convert import convert
    from mbuild.report.conversion import validate

    src = osim_synth.build("wrap_ground", tmp_path)
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    r = validate(src, tmp_path / "out" / "wrap_ground.xml", tmp_path / "report", n_poses=4, n_sweep=11)
    assert r["counts"]["pairs"] == r["counts"]["pairs_within_bar"] == 1, r["pairs"]
