"""Open a run in ParaView's own Python (pvpython) and split it into fluid, walls and slide.

    pvpython postprocess/paraview_parts.py output/heinrich1992            # a pipeline, printed
    pvpython postprocess/paraview_parts.py output/heinrich1992 --json     # counts as JSON (tests)
    pvpython postprocess/paraview_parts.py output/heinrich1992 --png f.png  # fluid coloured by speed

In the ParaView GUI the same is: File > Open ``particles.pvd``, Apply, then Filters > Threshold
on ``kind`` (0 fluid, 1 walls, 2 slide), Representation "Points" or "Point Gaussian". The
provenance (version, git hash, case hash, ranks, PETSc options) is in the field data: numbers,
and text as arrays of UTF-8 byte codes, which this script prints as text.

``--png`` renders off-screen. Debian's ParaView 5.11 renders through X only (it has no EGL or
OSMesa window), so where no X display is set (``DISPLAY``) the script starts a virtual one,
``Xvfb`` (Debian package ``xvfb``, which ``tools/setup.sh`` installs with ParaView), for its
own use and stops it at the end. It must do so before it imports ``paraview.simple``: the
session that import opens asks the display what it can render once, and a render window made
without one dies with SIGSEGV in XSync at the first render.

With ``--png`` this script renders in a second pvpython process, and where it started the
display itself, a render that dies by a signal is tried again on a fresh Xvfb, up to ten times;
any other failure is final. Some of the renders that died (SIGABRT "bad X server connection",
SIGSEGV in XSync; a CI run failed five attempts of five) were on an Xvfb that had already exited: this
script closed the pipe on which Xvfb reports its display number after the number's first byte,
before the newline, and Xvfb exits when that second write fails. It now reads up to the newline:
8 of 8 servers started answered, against 3 of 8 before. Renders still die on a live server now
and then ("bad X server connection" at the first window, 3 of 9 attempts on one busy afternoon,
with or without a pause after the server's start), independently from attempt to attempt, so
ten attempts leave a failure of all of them at well under one in a thousand.

This script runs inside pvpython (Debian's ``python3-paraview``), not in the project's venv.
"""
import argparse
import atexit
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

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


def _display():
    """Make sure there is an X display to render into (see the module's docstring); returns the
    function that stops the Xvfb started here (it also stops at exit), or None."""
    if os.environ.get("DISPLAY"):
        return None
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        sys.exit("paraview_parts: --png needs an X display: DISPLAY is not set and Xvfb is not installed "
                 "(Debian package xvfb; tools/setup.sh installs it with ParaView)")
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    # Xvfb writes its display number and a newline once it is ready, in two writes: read up to
    # the newline before closing the pipe, or the second write fails and Xvfb exits ("Cannot
    # write display number to fd"), leaving a display number with no server behind it
    data = b""
    while not data.endswith(b"\n"):
        chunk = os.read(r, 32)
        if not chunk:
            break
        data += chunk
    os.close(r)
    number = data.decode().strip()
    if not number:
        sys.exit("paraview_parts: Xvfb did not start; set DISPLAY to an X display")
    def stop():
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=10)
        os.environ.pop("DISPLAY", None)

    atexit.register(stop)
    os.environ["DISPLAY"] = f":{number}"
    return stop


RENDERER = "ISPH_PARAVIEW_RENDERER"  # set in the process that renders (see the module docstring)
ATTEMPTS = 10  # renders tried, each on a fresh Xvfb (module docstring)


def _render_in_child(argv):
    """``--png`` in the parent: a display here (a fresh Xvfb for each attempt, where none is
    set), the work in a child pvpython; returns the child's exit status."""
    exe = os.path.realpath("/proc/self/exe") if os.path.exists("/proc/self/exe") else shutil.which("pvpython")
    for attempt in range(1, ATTEMPTS + 1):
        stop = _display()
        display = os.environ.get("DISPLAY")
        r = subprocess.run([exe, os.path.abspath(__file__), *argv], env=dict(os.environ, **{RENDERER: "1"}))
        if stop is not None:
            stop()
        if r.returncode >= 0:
            return r.returncode
        print(f"paraview_parts: pvpython died by signal {-r.returncode} while rendering on display {display} "
              f"(attempt {attempt} of {ATTEMPTS})", file=sys.stderr)
    return 1


def render(png, time, bounds):
    """The fluid coloured by speed, walls grey, slide brown, at ``time``, into ``png``."""
    from paraview import simple as pv

    view = pv.CreateRenderView(ViewSize=[1600, 600])
    view.ViewTime = time  # before Show: the parts are drawn as they are at ``time``
    view.InteractionMode = "2D"
    view.OrientationAxesVisibility = 0
    disp = pv.Show(pv.FindSource("fluid"), view)
    disp.SetRepresentationType("Points")
    disp.PointSize = 3
    pv.ColorBy(disp, ("POINTS", "velocity", "Magnitude"))
    disp.RescaleTransferFunctionToDataRange(True, False)
    disp.SetScalarBarVisibility(view, True)
    for name, colour in (("walls", [0.4, 0.4, 0.4]), ("slide", [0.6, 0.3, 0.1])):
        d = pv.Show(pv.FindSource(name), view)
        d.SetRepresentationType("Points")
        d.PointSize = 3
        d.AmbientColor = d.DiffuseColor = colour
    cx, cy = 0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3])
    view.CameraPosition = [cx, cy, 10.0]
    view.CameraFocalPoint = [cx, cy, 0.0]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    view.CameraParallelProjection = 1
    view.ResetCamera()
    width, height = view.ViewSize
    view.CameraParallelScale = 0.55 * max(bounds[3] - bounds[2], (bounds[1] - bounds[0]) * height / width)
    pv.SaveScreenshot(png, view)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="a run's output folder (with particles.pvd)")
    p.add_argument("--json", action="store_true", help="print counts as JSON")
    p.add_argument("--png", help="render the last step (fluid coloured by velocity) to this PNG")
    args = p.parse_args(argv)
    pvd = Path(args.run) / "particles.pvd"
    if not pvd.is_file():
        sys.exit(f"paraview_parts: {pvd} not found; give a run's output folder")
    if args.png and not os.environ.get(RENDERER):
        sys.exit(_render_in_child(sys.argv[1:] if argv is None else list(argv)))
    from paraview import servermanager as sm
    from paraview import simple as pv

    reader = pv.PVDReader(FileName=str(pvd))
    times = list(reader.TimestepValues) if hasattr(reader.TimestepValues, "__len__") else [reader.TimestepValues]
    reader.UpdatePipeline(times[-1])
    info = reader.GetDataInformation()
    out = {"n_steps": len(times), "times": times,
           "point_arrays": sorted(reader.PointData.keys()),
           "n_points": info.GetNumberOfPoints(), "parts": {}}
    # provenance from the field data of the last step: rank 0's piece, the first leaf of the
    # blocks (one per part, each holding its piece)
    data = sm.Fetch(reader)
    while data.IsA("vtkMultiBlockDataSet"):
        data = data.GetBlock(0)
    out["field_data"] = field_data(data)
    for name, kind in PARTS.items():
        th = pv.Threshold(registrationName=name, Input=reader, Scalars=["POINTS", "kind"])
        th.LowerThreshold = kind
        th.UpperThreshold = kind
        th.UpdatePipeline(times[-1])
        out["parts"][name] = th.GetDataInformation().GetNumberOfPoints()
    if args.png:
        render(args.png, times[-1], info.GetBounds())
        out["png"] = str(args.png)
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{pvd}: {out['n_steps']} steps ({times[0]:g} .. {times[-1]:g} s), {out['n_points']} points")
        print("  point arrays:", ", ".join(out["point_arrays"]))
        print("  parts at the last step:", ", ".join(f"{k} {v}" for k, v in out["parts"].items()))
        for k, v in out["field_data"].items():
            print(f"  {k}: {v}")
        if args.png:
            print(f"  picture of t = {times[-1]:g} s: {args.png}")


if __name__ == "__main__":
    main()
