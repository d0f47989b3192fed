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
