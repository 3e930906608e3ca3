"""Every piece of a 2-rank run opens unchanged in the three usual readers: meshio.read, VTK's own
(the vtk wheel: vtkXMLUnstructuredGridReader per piece, vtkXMLPUnstructuredGridReader per step)
and ParaView's (pvpython). They give the same points and point fields, and the provenance reads
back from each (serial session: the run starts mpirun). isph_mpi's own read_piece reads the
pieces too, and pieces of the older format, whose field data were VTK String arrays."""
import json
import re
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from conftest import ROOT, needs_pvpython, run_pvpython
from isph_mpi.model.case import load_case
from isph_mpi.io.output import field_value, read_field_data, read_piece, read_pvd, read_pvtu_points
from test_output import FIELDS


def _vtk_arrays(data):
    """Point data and field data of a VTK dataset as numpy arrays / decoded values."""
    from vtkmodules.util.numpy_support import vtk_to_numpy

    pd, fd = data.GetPointData(), data.GetFieldData()
    points = {pd.GetArrayName(k): vtk_to_numpy(pd.GetArray(k)) for k in range(pd.GetNumberOfArrays())}
    fields = {fd.GetArrayName(k): field_value(vtk_to_numpy(fd.GetArray(k))) for k in range(fd.GetNumberOfArrays())}
    return vtk_to_numpy(data.GetPoints().GetData()), points, fields


def _vtk_read(reader_class, path):
    reader = reader_class()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def _check_provenance(fd, summary, t):
    prov = summary["provenance"]
    assert fd["git_hash"] == prov["git_hash"] and fd["case_sha256"] == prov["case_sha256"]
    assert fd["isph_mpi_version"] == prov["isph_mpi_version"] and fd["case_file"] == prov["case_file"]
    assert fd["n_ranks"] == 2 and "-ppe_pc_type gamg" in fd["petsc_options"]
    assert fd["TimeValue"] == pytest.approx(t)


def _steps(out):
    """(time, pvtu, its pieces) of a run, after checking the series has every snapshot."""
    summary = json.loads((out / "summary.json").read_text())
    steps = read_pvd(out / "particles.pvd")
    case = load_case(ROOT / "runs" / "heinrich1992.toml").with_overrides(end_s=summary["t_end"])
    assert [t for t, _ in steps] == pytest.approx(case.snapshot_times())
    return summary, [(t, pvtu, [pvtu.parent / p.attrib["Source"] for p in ET.parse(pvtu).getroot().iter("Piece")])
                     for t, pvtu in steps]


@pytest.mark.serial
def test_meshio_and_vtk_read_every_piece(heinrich_run):
    from vtkmodules.vtkIOXML import vtkXMLPUnstructuredGridReader, vtkXMLUnstructuredGridReader

    summary, steps = _steps(heinrich_run)
    for t, pvtu, pieces in steps:
        assert len(pieces) == 2
        n_step = 0
        for piece in pieces:
            mesh = meshio.read(piece)  # as it is: no isph_mpi code involved
            assert set(mesh.point_data) == FIELDS and len(mesh.points) > 0
            fd = {k: field_value(v) for k, v in mesh.field_data.items()}
            _check_provenance(fd, summary, t)
            pts, arrays, vfd = _vtk_arrays(_vtk_read(vtkXMLUnstructuredGridReader, piece))
            np.testing.assert_array_equal(pts, mesh.points)
            assert set(arrays) == FIELDS and vfd == fd
            for name in FIELDS:
                np.testing.assert_array_equal(arrays[name], mesh.point_data[name])
            own = read_piece(piece)
            np.testing.assert_array_equal(own.points, mesh.points)
            assert all(np.array_equal(own.point_data[k], mesh.point_data[k]) for k in FIELDS)
            assert read_field_data(piece) == fd
            n_step += len(mesh.points)
        pts, arrays, vfd = _vtk_arrays(_vtk_read(vtkXMLPUnstructuredGridReader, pvtu))
        assert len(pts) == n_step == summary["n_particles"]
        assert np.array_equal(np.sort(arrays["gid"]), np.arange(n_step))
        _check_provenance(vfd, summary, t)
        x, data = read_pvtu_points(pvtu)
        np.testing.assert_array_equal(x, pts[:, :2])
        assert all(np.array_equal(data[k], arrays[k]) for k in FIELDS)


@pytest.mark.serial
@needs_pvpython
def test_pvpython_reads_every_piece(heinrich_run):
    summary, steps = _steps(heinrich_run)
    pieces = [p for _, _, ps in steps for p in ps]
    r = run_pvpython(ROOT / "tests" / "pv_read_pieces.py", pieces)
    assert r.returncode == 0, r.stderr[-3000:]
    seen = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(seen) == len(pieces)
    for t, _, ps in steps:
        for piece in ps:
            pv = seen[str(piece)]
            mesh = meshio.read(piece)
            assert pv["n_points"] == len(mesh.points) and set(pv["point_sums"]) == FIELDS
            for name in FIELDS:
                assert np.allclose(pv["point_sums"][name], mesh.point_data[name].sum(axis=0), rtol=1e-12, atol=1e-9)
            fd = {k: field_value(np.array(v, dtype=mesh.field_data[k].dtype)) for k, v in pv["field_data"].items()}
            _check_provenance(fd, summary, t)


@pytest.mark.serial
def test_older_pieces_with_string_field_data_still_read(heinrich_run, tmp_path):
    """A piece as written before the field data was numeric (VTK String arrays, which meshio
    refuses): read_piece still reads it, read_field_data decodes it."""
    _, steps = _steps(heinrich_run)
    piece = steps[-1][2][0]
    old = ('    <FieldData>\n      <Array type="String" Name="git_hash" NumberOfTuples="1" format="ascii">'
           + " ".join(str(b) for b in b"abc123") + ' 0</Array>\n      <DataArray type="Int64" Name="n_ranks" '
           'NumberOfTuples="1" format="ascii">2</DataArray>\n    </FieldData>\n')
    text = re.sub(r"    <FieldData>.*?</FieldData>\n", old, piece.read_text(), count=1, flags=re.S)
    path = tmp_path / "old.vtu"
    path.write_text(text)
    with pytest.raises((SystemExit, meshio.ReadError)):  # meshio 5.3 prints "Illegal data type 'String'"
        meshio.read(path)
    mesh = read_piece(path)
    assert len(mesh.points) == len(meshio.read(piece).points) and set(mesh.point_data) == FIELDS
    assert read_field_data(path) == {"git_hash": "abc123", "n_ranks": 2}
