"""What OpenSim reads, `mbuild convert` reads: element names with `::` (OpenSim 4.6 writes
`HuntCrossleyForce::ContactParametersSet` itself) and documents in UTF-16 or ISO-8859-1; what is
not converted is named by its element path."""

from __future__ import annotations

import mujoco
import pytest

import osim_synth
from mbuild.apps.convert import convert
from mbuild.core.errors import MbuildError
from mbuild.inputs import osim as reader


def _reencode(src, dst, encoding, name):
    text = src.read_text(encoding="utf-8")
    text = text.replace('encoding="UTF-8"', f'encoding="{encoding}"', 1)
    text = text.replace('<Model name="pin_offset">', f'<Model name="{name}">', 1)
    dst.write_bytes(text.encode(encoding))
    return dst


@pytest.mark.parametrize("encoding", ["UTF-16", "ISO-8859-1"])
def test_other_encodings_convert(tmp_path, encoding):
    src = osim_synth.build("pin_offset", tmp_path)
    f = _reencode(src, tmp_path / "encoded.osim", encoding, "bras_\u00e9t\u00e9")
    convert(f, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "out" / "encoded.xml"))
    assert m.njnt == 1
    xml = (tmp_path / "out" / "encoded.xml").read_text(encoding="utf-8")
    assert 'model="bras_\u00e9t\u00e9"' in xml  # the name decoded, not its bytes


def test_qualified_element_names_are_read(tmp_path):
    """An element named `A::B` (a QName error for a namespace-aware parser) passes the pre-check,
    while XML that is not well-formed is still refused."""
    q = tmp_path / "qname.osim"
    q.write_text("<?xml version='1.0'?><OpenSimDocument><Model name='m'><A::B>1</A::B></Model></OpenSimDocument>")
    assert reader._parse(q).getroot().find("Model")[0].tag == "A::B"
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model><a></b></Model></OpenSimDocument>")
    with pytest.raises(MbuildError, match="not an XML document"):
        reader._parse(bad)


def test_fifo_is_refused_without_blocking(tmp_path):
    import os

    fifo = tmp_path / "model.osim"
    os.mkfifo(fifo)
    with pytest.raises(MbuildError, match="not a regular file"):
        convert(fifo, tmp_path / "out", to=("mjcf",), validate=False, warn=lambda s: None)
    assert not (tmp_path / "out").exists()


def test_oversized_mesh_is_left_out_by_name(tmp_path, monkeypatch):
    """A mesh file beyond `build`'s input bound (inputs.check.MAX_BYTES, 64 MB; a 200 MB one took
    52 s and 3.4 GB) is not read: the body is drawn without it and the warning names the file. The
    bound is lowered to 512 kB here so that the mesh stays small (OpenSim itself loads it too)."""
    import opensim
    import trimesh

    from mbuild.inputs import check

    monkeypatch.setattr(check, "MAX_BYTES", 1 << 19)
    src = osim_synth.build("pin_offset", tmp_path)
    m = opensim.Model(str(src))
    body = m.getBodySet().get(0)
    body.attachGeometry(opensim.Mesh("huge.stl"))
    m.finalizeConnections()
    m.printToXML(str(src))
    (tmp_path / "huge.stl").write_bytes(trimesh.exchange.stl.export_stl(trimesh.creation.icosphere(5, 0.05)))
    assert (tmp_path / "huge.stl").stat().st_size > 1 << 19
    warnings = []
    convert(src, tmp_path / "out", to=("mjcf",), validate=False, warn=warnings.append)
    assert any("huge.stl" in w and "larger than 524288 bytes" in w for w in warnings), warnings


def test_progress_per_phase(tmp_path, capsys):
    from mbuild.cli import main

    src = osim_synth.build("pin_offset", tmp_path)
    with pytest.raises(SystemExit):
        main(["convert", str(src), "--out", str(tmp_path / "out"), "--to", "mjcf", "--no-validate"])
    err = capsys.readouterr().err
    for phase in ("read: pin_offset.osim through OpenSim", "read: ", "meshes", "mjcf: writing"):
        assert phase in err, err
