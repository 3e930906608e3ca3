"""Shared readers for post-processing scripts (no MPI, no PETSc: plain numpy + meshio)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from isph_mpi.io.output import read_pvd, read_pvtu_points  # noqa: E402

DATA = ROOT / "tests" / "data"


def load_summary(out_dir):
    return json.loads((Path(out_dir) / "summary.json").read_text())


def snapshots(out_dir):
    """Iterate (time, points (n, 2), point data dict) over a run's particle series."""
    for t, path in read_pvd(Path(out_dir) / "particles.pvd"):
        x, data = read_pvtu_points(path)
        yield t, x, data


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
