"""Run by pvpython from tests/test_readers.py: read each .vtu piece named on the command line
with ParaView's XML unstructured-grid reader; print one JSON line: per piece the point count,
the point arrays (sum of each component) and the field data (number arrays as lists)."""
import json
import sys

from paraview import servermanager as sm
from paraview import simple as pv
from vtkmodules.util.numpy_support import vtk_to_numpy

out = {}
for path in sys.argv[1:]:
    reader = pv.XMLUnstructuredGridReader(FileName=[path])
    reader.UpdatePipeline()
    data = sm.Fetch(reader)
    pd, fd = data.GetPointData(), data.GetFieldData()
    out[path] = {
        "n_points": data.GetNumberOfPoints(),
        "point_sums": {pd.GetArrayName(k): vtk_to_numpy(pd.GetArray(k)).sum(axis=0).tolist()
                       for k in range(pd.GetNumberOfArrays())},
        "field_data": {fd.GetArrayName(k): vtk_to_numpy(fd.GetArray(k)).tolist() for k in range(fd.GetNumberOfArrays())},
    }
    pv.Delete(reader)
print(json.dumps(out))
