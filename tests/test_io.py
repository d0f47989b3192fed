"""Readers: meshes (VTK .vtp as OpenSim models ship them), SDF import on a synthetic file, data root."""

from __future__ import annotations

import base64
import struct
import zlib

import numpy as np
import pytest

from mbuild.core.errors import MbuildError
from mbuild.core import meshes
from mbuild.inputs import sdf
from mbuild.inputs.sources import data_root

VERTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
QUAD_AND_TRI = ([0, 1, 2, 3, 0, 1, 3], [4, 7])


def _vtp(fmt: str, compressed: bool = False) -> str:
    conn, offs = QUAD_AND_TRI

    def arr(name, dtype, values, ncomp=None):
        a = np.asarray(values, dtype)
        attrs = f'type="{ {"f": "Float32", "i": "Int32"}[dtype[0]] }" Name="{name}"'
        attrs += f' NumberOfComponents="{ncomp}"' if ncomp else ""
        if fmt == "ascii":
            return f'<DataArray {attrs} format="ascii">{" ".join(map(str, a.ravel()))}</DataArray>'
        raw = a.astype("<" + dtype).tobytes()
        if compressed:
            comp = zlib.compress(raw)
            head = struct.pack("<4I", 1, len(raw), len(raw), len(comp))
            data = base64.b64encode(head + comp).decode()
        else:
            data = base64.b64encode(struct.pack("<I", len(raw)) + raw).decode()
        return f'<DataArray {attrs} format="binary">{data}</DataArray>'

    comp = ' compressor="vtkZLibDataCompressor"' if compressed else ""
    return (f'<?xml version="1.0"?><VTKFile type="PolyData" version="0.1" byte_order="LittleEndian"{comp}>'
            f'<PolyData><Piece NumberOfPoints="4" NumberOfPolys="2"><Points>{arr("Points", "f4", VERTS, 3)}</Points>'
            f'<Polys>{arr("connectivity", "i4", conn)}{arr("offsets", "i4", offs)}</Polys></Piece></PolyData></VTKFile>')


@pytest.mark.parametrize("fmt,compressed", [("ascii", False), ("binary", False), ("binary", True)])
def test_vtp_reader(tmp_path, fmt, compressed):
    path = tmp_path / "m.vtp"
    path.write_text(_vtp(fmt, compressed))
    v, f = meshes.read_vtp(path)
    assert np.allclose(v, VERTS)
    assert f.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 3]]
    mesh = meshes.load(path, scale=0.01)
    assert np.allclose(mesh.vertices, VERTS * 0.01)


def test_vtp_not_polydata(tmp_path):
    path = tmp_path / "m.vtp"
    path.write_text('<VTKFile type="UnstructuredGrid"></VTKFile>')
    with pytest.raises(MbuildError, match="not a readable VTK"):
        meshes.read_vtp(path)


def test_unknown_mesh_format(tmp_path):
    path = tmp_path / "m.xyz"
    path.write_text("0 0 0\n")
    with pytest.raises(MbuildError, match="unknown mesh format"):
        meshes.load(path)


SDF = """<?xml version="1.0"?><sdf version="1.6"><world name="w"><model name="m">
<link name="A"><pose>0 0 0 0 0 0</pose><visual name="v"><geometry><mesh><uri>a.stl</uri></mesh></geometry></visual></link>
<link name="RFemur_interim_0"><pose>0.1 0.2 0.3 0 0 0</pose></link>
<link name="RFemur"><pose>0.1 0.2 0.3 0 0 0</pose><visual name="v"><geometry><mesh><uri>b.stl</uri></mesh></geometry></visual></link>
<joint name="RHip_rotation" type="revolute"><parent>A</parent><child>RFemur_interim_0</child><pose>0 0 0 0 0 0</pose>
 <axis><xyz>0 0 1</xyz><limit><lower>0.5235987755982988</lower><upper>-0.17453292519943295</upper></limit></axis></joint>
<joint name="RHip_flexion" type="revolute"><parent>RFemur_interim_0</parent><child>RFemur</child><pose>0 0 0 0 0 0</pose>
 <axis><xyz>1 0 0</xyz><limit><lower>-0.5</lower><upper>0.5</upper></limit></axis></joint>
</model></world></sdf>"""


def test_sdf_interim_chain_becomes_one_joint(tmp_path):
    (tmp_path / "m.sdf").write_text(SDF.replace("<link name=\"A\">", "<link name=\"Pelvis\">").replace(
        "<parent>A</parent>", "<parent>Pelvis</parent>"))
    out = sdf.read_sdf(tmp_path / "m.sdf", tmp_path)
    names = [b["name"] for b in out["bodies"]]
    assert names == ["Pelvis", "RFemur"]
    femur = out["bodies"][1]
    assert femur["parent"] == "Pelvis" and femur["mesh"] == "b.stl" and femur["group"] == "hindlimb"
    assert femur["joint"]["name"] == "RHip"
    assert femur["joint"]["centre"] == pytest.approx([0.1, 0.2, 0.3])
    assert [d["name"] for d in femur["joint"]["dofs"]] == ["RHip_rotation", "RHip_flexion"]
    assert femur["joint"]["dofs"][0]["range"] == [-10.0, 30.0]
    assert any("RHip_rotation" in w for w in out["warnings"])


def test_sdf_bad_joint_type(tmp_path):
    (tmp_path / "m.sdf").write_text(SDF.replace('type="revolute"', 'type="prismatic"', 1))
    with pytest.raises(MbuildError, match="prismatic"):
        sdf.read_sdf(tmp_path / "m.sdf", tmp_path)


def test_data_root_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("MBUILD_DATA", str(tmp_path))
    assert data_root() == tmp_path.resolve()
    assert data_root(tmp_path / ".") == tmp_path.resolve()
    monkeypatch.setenv("MBUILD_DATA", str(tmp_path / "missing"))
    with pytest.raises(MbuildError, match=r"\$MBUILD_DATA"):
        data_root()
