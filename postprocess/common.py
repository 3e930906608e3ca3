"""Shared readers for post-processing scripts (no MPI, no PETSc: plain numpy + meshio)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from isph_mpi import cmdline  # noqa: E402
from isph_mpi.io.output import read_snapshots  # noqa: E402

DATA = ROOT / "tests" / "data"


SCRIPT = Path(sys.argv[0]).name


def fail(message):
    """The scripts' answer to a bad folder, file or option: one line on stderr, exit status 2
    (:func:`isph_mpi.cmdline.fail`, as the command line answers)."""
    cmdline.fail(SCRIPT, message)


class ArgumentParser(cmdline.OneLineParser):
    """The command line's one-line argparse, its lines starting with the script's name."""

    label = SCRIPT


#: why a run's output folder lacks a file, for the files some runs do not write
_WHY_MISSING = {"summary.json": "the run has not finished (it writes summary.json at the end; a stopped run "
                                "goes on with --restart)",
                "particles.pvd": "the run wrote no particle snapshots (it was run with --no-vtk)",
                "case.toml": "every run writes it when it starts: the folder is not a whole run's output"}


def run_folder(out, *needed):
    """``out`` as a Path, once it is known to be a run's output folder that holds the files
    ``needed``; otherwise :func:`fail` with what is missing and why."""
    out = Path(out)
    if not out.is_dir():
        fail(f"{out}: {'is not a folder' if out.exists() else 'no such folder'}; give a run's output folder "
             "(output/CASE_NAME, or the run's --out)")
    for name in needed:
        if not (out / name).is_file():
            if not (out / "provenance.json").is_file() and not (out / "run.log").is_file():
                why = "not an isph_mpi output folder; give a run's output folder"
            else:
                why = _WHY_MISSING.get(name, "this run's case does not write it; is it the right kind of case?")
            fail(f"{out}: no {name}: {why}")
    return out


def guarded(main):
    """Run a script's ``main``; a file that exists but cannot be read ends it with one line
    (:func:`fail`) instead of a traceback."""
    try:
        main()
    except OSError as exc:
        fail(f"{exc.filename}: {exc.strerror}" if exc.filename else str(exc))
    except json.JSONDecodeError as exc:
        fail(f"a JSON file of the run is not valid JSON ({exc}); the run may have been stopped while writing it")


def load_summary(out_dir):
    return json.loads((Path(out_dir) / "summary.json").read_text())


snapshots = read_snapshots  # (time, points (n, 2), point data) over a run's particle series


def pyplot():
    """matplotlib.pyplot with the Agg backend, or None (with a message) if it is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plots (tools/setup.sh installs it; or pip install matplotlib)")
        return None
    return plt
