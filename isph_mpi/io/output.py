"""Output folder: VTK particle snapshots (.vtu pieces, .pvtu per step, one .pvd series), CSV series, JSON.

Each rank writes its own ``.vtu`` piece (meshio, binary, VTK_VERTEX cells); rank 0 writes the
``.pvtu`` that lists the pieces of one step and rewrites the ``.pvd`` time series. Files that
are rewritten during a run (.pvd, CSV, JSON) go through a temporary file and ``os.replace``, so
a killed run leaves files that open.

The ``.pvd`` lists every step's ``.vtu`` pieces themselves, one ``part`` per rank (ParaView
shows one block per rank), not the step's ``.pvtu``: ParaView 5.11's ``.pvtu`` reader (VTK 9.2)
leaves part of its cell-type array uninitialised, and a Threshold on ``kind`` then crashed in 4 to
6 of 8 runs of a time series; the serial ``.vtu`` reader has no such step. The ``.pvtu`` files
stay, for readers that take one file per step. Record: docs/notes/output.md.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import meshio
import numpy as np

VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
             np.dtype(np.int8): "Int8", np.dtype(np.int32): "Int32", np.dtype(np.int64): "Int64"}


def atomic_write_text(path, text):
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_json(path, obj):
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o))


def point_fields(v, p, rho, kind, gid, rank, fs):
    """The point data of a snapshot, in the documented names and types."""
    n = len(p)
    vel = np.zeros((n, 3))
    vel[:, :2] = v
    return {
        "velocity": vel,
        "pressure": np.asarray(p, dtype=np.float64),
        "density": np.asarray(rho, dtype=np.float64),
        "kind": np.asarray(kind, dtype=np.int8),
        "gid": np.asarray(gid, dtype=np.int64),
        "rank": np.full(n, rank, dtype=np.int32),
        "free_surface": np.asarray(fs, dtype=np.int8),
    }


def vtk_field_data(prov):
    """The run's provenance as VTK field data, name -> str or number (see :func:`_field_data_xml`)."""
    fd = {
        "isph_mpi_version": prov["isph_mpi_version"],
        "git_hash": prov["git_hash"],
        "case_file": prov["case_file"] or "",
        "case_sha256": prov["case_sha256"],
        "n_ranks": int(prov["n_ranks"]),
        "petsc_options": " ".join(f"-{k} {v}".strip() for k, v in prov["petsc_options"].items()),
    }
    if prov.get("restarted_from"):
        fd["restarted_from"] = prov["restarted_from"]
    return fd


def _field_data_xml(field_data):
    """``<FieldData>`` for a .vtu: numbers as one-tuple Int64 / Float64 arrays, a string as a
    UInt8 array of its UTF-8 bytes ended by a 0 byte (:func:`field_value` turns it back).

    Why numbers, not VTK's String arrays: meshio, the usual Python reader, knows no String type
    and refuses the whole file ("Illegal data type 'String'"), while every reader (meshio,
    VTK's vtkXMLUnstructuredGridReader and the .pvtu reader, ParaView) reads numeric field data.
    So the provenance stays inside every piece, readable by all of them; the same as text is in
    the run's ``provenance.json`` next to the ``.pvd``. ParaView's Information panel lists these
    arrays with their byte ranges; ``postprocess/paraview_parts.py`` prints them as text."""
    rows = []
    for name, v in field_data.items():
        if isinstance(v, str):
            codes = list(v.encode("utf-8")) + [0]
            rows.append(f'      <DataArray type="UInt8" Name="{name}" NumberOfTuples="{len(codes)}" format="ascii">'
                        f'{" ".join(map(str, codes))}</DataArray>')
        else:
            typ = "Int64" if isinstance(v, (int, np.integer)) else "Float64"
            rows.append(f'      <DataArray type="{typ}" Name="{name}" NumberOfTuples="1" format="ascii">{v!r}</DataArray>')
    return ("    <FieldData>\n" + "\n".join(rows) + "\n    </FieldData>\n").encode()


def field_value(values):
    """One field-data array as written by :func:`_field_data_xml`, as a reader returns it (a
    sequence of numbers: meshio's numpy array, VTK's array turned into a list), back to its str
    (UInt8 codes ended by 0) or number."""
    a = np.asarray(values).ravel()
    if a.dtype == np.uint8:
        return bytes(a[:-1] if len(a) and a[-1] == 0 else a).decode("utf-8")
    return a[0].item()


class SnapshotWriter:
    """Writes one step's pieces and keeps the ``.pvd`` series up to date (rank 0).

    Every piece carries ``field_data`` (the run's provenance, :func:`vtk_field_data`) and the
    step's ``TimeValue`` as VTK field data; meshio writes point data only, so the
    ``<FieldData>`` element is put into meshio's file before it is renamed into place."""

    def __init__(self, out_dir, comm, name="particles", field_data=None):
        self.out = Path(out_dir)
        self.vtk_dir = self.out / "vtk"
        self.comm = comm
        self.name = name
        self.field_data = dict(field_data or {})
        self.entries = []  # (time, relative pvtu path)
        self._pieces = {}  # relative pvtu path -> its pieces (relative to the output folder)
        if comm.Get_rank() == 0:
            self.vtk_dir.mkdir(parents=True, exist_ok=True)
        comm.Barrier()

    def write(self, index, time, x, fields):
        rank, size = self.comm.Get_rank(), self.comm.Get_size()
        stem = f"{self.name}_{index:05d}"
        pts = np.zeros((len(x), 3))
        pts[:, :2] = x
        cells = [("vertex", np.arange(len(x), dtype=np.int64).reshape(-1, 1))]
        piece = self.vtk_dir / f"{stem}_r{rank:04d}.vtu"
        tmp = piece.with_name(f".{piece.name}.tmp.vtu")
        meshio.write(tmp, meshio.Mesh(pts, cells, point_data=fields), binary=True, compression="zlib")
        text = tmp.read_bytes()
        tag = b"<UnstructuredGrid>"
        at = text.index(tag) + len(tag)
        tmp.write_bytes(text[:at] + b"\n" + _field_data_xml({**self.field_data, "TimeValue": float(time)}) + text[at:])
        os.replace(tmp, piece)
        self.comm.Barrier()
        if rank == 0:
            arrays = "\n".join(
                f'      <PDataArray type="{VTK_TYPES[np.dtype(a.dtype)]}" Name="{k}"'
                + (f' NumberOfComponents="{a.shape[1]}"' if a.ndim == 2 else "") + "/>"
                for k, a in fields.items())
            pieces = "\n".join(f'    <Piece Source="{stem}_r{r:04d}.vtu"/>' for r in range(size))
            pvtu = (f'<?xml version="1.0"?>\n<VTKFile type="PUnstructuredGrid" version="0.1" '
                    f'byte_order="LittleEndian">\n  <PUnstructuredGrid GhostLevel="0">\n'
                    f'    <PPointData>\n{arrays}\n    </PPointData>\n'
                    f'    <PPoints>\n      <PDataArray type="Float64" NumberOfComponents="3"/>\n    </PPoints>\n'
                    f'{pieces}\n  </PUnstructuredGrid>\n</VTKFile>\n')
            atomic_write_text(self.vtk_dir / f"{stem}.pvtu", pvtu)
            self.entries = [e for e in self.entries if e[0] < time - 1e-12]
            self.entries.append((time, f"vtk/{stem}.pvtu"))
            self._pieces[f"vtk/{stem}.pvtu"] = [f"vtk/{stem}_r{r:04d}.vtu" for r in range(size)]
            self._write_pvd()

    def _write_pvd(self):
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="{r}" file="{piece}"/>'
                         for t, f in self.entries for r, piece in enumerate(self._step_pieces(f)))
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        atomic_write_text(self.out / f"{self.name}.pvd", text)

    def _step_pieces(self, pvtu):
        """The pieces of a step written here, or (a step from before a restart, on any number
        of ranks) those its ``.pvtu`` lists."""
        if pvtu not in self._pieces:
            import xml.etree.ElementTree as ET

            folder = Path(pvtu).parent
            self._pieces[pvtu] = [str(folder / p.attrib["Source"])
                                  for p in ET.parse(self.out / pvtu).getroot().iter("Piece")]
        return self._pieces[pvtu]


def read_piece(path):
    """One .vtu piece with meshio (``mesh.field_data`` holds the provenance as arrays, see
    :func:`read_field_data`). A piece whose field data are VTK String arrays (as earlier versions
    of this writer made them), which meshio refuses, is read without its ``<FieldData>``."""
    import re
    import tempfile

    text = Path(path).read_bytes()
    if b'<Array type="String"' not in text:
        return meshio.read(path, file_format="vtu")
    text = re.sub(rb"<FieldData>.*?</FieldData>\s*", b"", text, count=1, flags=re.S)
    with tempfile.NamedTemporaryFile(suffix=".vtu") as tmp:  # meshio reads from paths only
        tmp.write(text)
        tmp.flush()
        return meshio.read(tmp.name, file_format="vtu")


def read_field_data(path):
    """The field data of a .vtu piece written by :class:`SnapshotWriter` (name -> str or number)."""
    import re

    text = Path(path).read_bytes()
    block = re.search(rb"<FieldData>(.*?)</FieldData>", text, flags=re.S)
    out = {}
    for m in re.finditer(rb'<(?:Data)?Array type="(\w+)" Name="([^"]+)"[^>]*>([^<]*)<', block.group(1) if block else b""):
        typ, name, body = m.group(1).decode(), m.group(2).decode(), m.group(3).split()
        if typ == "String":  # pieces of earlier versions
            out[name] = bytes(int(c) for c in body[:-1]).decode("utf-8")
        else:
            out[name] = field_value(np.array(body, dtype={"UInt8": np.uint8, "Int64": np.int64}.get(typ, np.float64)))
    return out


def read_pvtu_points(pvtu_path):
    """Read all pieces of one ``.pvtu`` step (for tests and post-processing): points and point data."""
    import xml.etree.ElementTree as ET

    pvtu_path = Path(pvtu_path)
    root = ET.parse(pvtu_path).getroot()
    pts, data = [], {}
    for piece in root.iter("Piece"):
        mesh = read_piece(pvtu_path.parent / piece.attrib["Source"])
        pts.append(mesh.points[:, :2])
        for k, v in mesh.point_data.items():
            data.setdefault(k, []).append(v)
    return np.concatenate(pts), {k: np.concatenate(v) for k, v in data.items()}


def read_pvd(pvd_path):
    """List of (time, pvtu path) of a ``.pvd`` series: one entry per time, the ``.pvtu`` that
    groups the step's pieces (the ``.pvd`` lists the pieces themselves, see the module's
    docstring; a series written before that lists the ``.pvtu``)."""
    import re
    import xml.etree.ElementTree as ET

    pvd_path = Path(pvd_path)
    steps = {}
    for d in ET.parse(pvd_path).getroot().iter("DataSet"):
        pvtu = re.sub(r"_r\d+\.vtu$", ".pvtu", d.attrib["file"])
        steps.setdefault(float(d.attrib["timestep"]), pvd_path.parent / pvtu)
    return list(steps.items())


def read_snapshots(out_dir):
    """Iterate ``(time, points (n, 2), point data dict)`` over the particle series of the run in
    ``out_dir`` (its ``particles.pvd``), oldest first."""
    for t, path in read_pvd(Path(out_dir) / "particles.pvd"):
        x, data = read_pvtu_points(path)
        yield t, x, data
