"""Open a run in ParaView's own Python (pvpython) and split it into fluid, walls and slide.

    pvpython postprocess/paraview_parts.py output/heinrich1992            # a pipeline, printed
    pvpython postprocess/paraview_parts.py output/heinrich1992 --json     # counts as JSON (tests)
    pvpython postprocess/paraview_parts.py output/heinrich1992 --png f.png  # fluid coloured by speed

In the ParaView GUI the same is: File > Open ``particles.pvd``, Apply, then Filters > Threshold
on ``kind`` (0 fluid, 1 walls, 2 slide), Representation "Points" or "Point Gaussian". The
provenance (version, git hash, case hash, ranks, PETSc options) is in the field data: numbers,
and text as arrays of UTF-8 byte codes, which this script prints as text.

This script runs inside pvpython (Debian's ``python3-paraview``), not in the project's venv.
"""
import argparse
import json
import sys
from pathlib import Path

from paraview import servermanager as sm
from paraview import simple as pv

PARTS = {"fluid": 0, "walls": 1, "slide": 2}


def field_data(block):
    """A dataset's field data as name -> str (UInt8 arrays of UTF-8 codes ended by 0, as
    ``isph_mpi.io.output`` writes text) or number."""
    fd = block.GetFieldData()
    out = {}
    for k in range(fd.GetNumberOfArrays()):
        arr = fd.GetAbstractArray(k)
        values = [arr.GetVariantValue(i).ToDouble() for i in range(arr.GetNumberOfTuples())]
        if arr.GetDataTypeAsString() == "unsigned char":
            out[arr.GetName()] = bytes(int(v) for v in values).rstrip(b"\0").decode("utf-8")
        elif values:
            out[arr.GetName()] = int(values[0]) if arr.GetDataTypeAsString() in ("long long", "long", "int") \
                else values[0]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run's output folder (with particles.pvd)")
    p.add_argument("--json", action="store_true", help="print counts as JSON")
    p.add_argument("--png", help="render the last step (fluid coloured by velocity) to this PNG")
    args = p.parse_args(argv)
    pvd = Path(args.run) / "particles.pvd"
    if not pvd.is_file():
        sys.exit(f"paraview_parts: {pvd} not found; give a run's output folder")
    reader = pv.PVDReader(FileName=str(pvd))
    times = list(reader.TimestepValues) if hasattr(reader.TimestepValues, "__len__") else [reader.TimestepValues]
    reader.UpdatePipeline(times[-1])
    out = {"n_steps": len(times), "times": times,
           "point_arrays": sorted(reader.PointData.keys()),
           "n_points": reader.GetDataInformation().GetNumberOfPoints(), "parts": {}}
    # provenance from the field data of the last step
    data = sm.Fetch(reader)
    block = data.GetBlock(0) if data.IsA("vtkMultiBlockDataSet") else data
    out["field_data"] = field_data(block)
    for name, kind in PARTS.items():
        th = pv.Threshold(registrationName=name, Input=reader, Scalars=["POINTS", "kind"])
        th.LowerThreshold = kind
        th.UpperThreshold = kind
        th.UpdatePipeline(times[-1])
        out["parts"][name] = th.GetDataInformation().GetNumberOfPoints()
    if args.png:
        view = pv.CreateRenderView(ViewSize=[1600, 600])
        fluid = pv.FindSource("fluid")
        disp = pv.Show(fluid, view)
        disp.SetRepresentationType("Points")
        pv.ColorBy(disp, ("POINTS", "velocity", "Magnitude"))
        pv.Show(pv.FindSource("walls"), view).DiffuseColor = [0.4, 0.4, 0.4]
        pv.Show(pv.FindSource("slide"), view).DiffuseColor = [0.6, 0.3, 0.1]
        view.CameraPosition = [3.5, 0.5, 10]
        view.CameraFocalPoint = [3.5, 0.5, 0]
        view.ResetCamera()
        view.ViewTime = times[-1]
        pv.SaveScreenshot(args.png, view)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{pvd}: {out['n_steps']} steps ({times[0]:g} .. {times[-1]:g} s), {out['n_points']} points")
        print("  point arrays:", ", ".join(out["point_arrays"]))
        print("  parts at the last step:", ", ".join(f"{k} {v}" for k, v in out["parts"].items()))
        for k, v in out["field_data"].items():
            print(f"  {k}: {v}")


if __name__ == "__main__":
    main()
