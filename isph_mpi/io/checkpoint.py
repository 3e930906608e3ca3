"""Checkpoints: one HDF5 file per rank plus a JSON marker written last (docs/method.md §11).

Layout inside a run's output folder::

    checkpoints/step_00001234/rank_0000.h5   owned particles of rank 0, its PPE reuse state
                             /rank_0001.h5
                             /checkpoint.json  marker: time, step, ranks, the run's scalars

A checkpoint exists only once its marker does: every rank writes and closes its file, all ranks
meet at a barrier, then rank 0 writes the marker atomically (temporary file + rename) and removes
the oldest complete checkpoints beyond ``keep``. A run killed while writing leaves a folder
without a marker, which :func:`find_checkpoint` ignores and the next write of that step replaces.

PyPI's h5py is serial, hence one file per rank. Restarting on the same number of ranks reads
one's own file (and the exact preconditioner state, see :mod:`isph_mpi.parallel.ppe_solver`);
on a different number every rank reads all files and keeps the particles of its new slab
(transient memory O(N), as at start-up).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np

from .output import write_json

MARKER = "checkpoint.json"
FORMAT = 1


class CheckpointError(ValueError):
    """No usable checkpoint where one was asked for (a bad ``--restart`` argument)."""


def _rank_file(folder, rank):
    return Path(folder) / f"rank_{rank:04d}.h5"


def write_checkpoint(root, comm, step, arrays, attrs, csr, marker, keep):
    """Write checkpoint ``step`` under ``root`` (the run's ``checkpoints`` folder).

    ``arrays``: this rank's per-particle arrays (name -> array); ``attrs``: this rank's scalars
    (JSON-able); ``csr``: the rows behind this rank's preconditioner or None; ``marker``: the
    run's global state (rank 0's copy is written). Returns the checkpoint folder.
    """
    rank = comm.Get_rank()
    folder = Path(root) / f"step_{step:08d}"
    if rank == 0:
        if folder.exists():
            shutil.rmtree(folder)  # an incomplete write of the same step (killed run)
        folder.mkdir(parents=True)
    comm.Barrier()
    with h5py.File(_rank_file(folder, rank), "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["scalars"] = json.dumps(attrs)
        g = f.create_group("particles")
        for name, a in arrays.items():
            g.create_dataset(name, data=a)
        if csr is not None:
            p = f.create_group("ppe_setup_matrix")
            for name, a in zip(("indptr", "cols", "vals"), csr):
                p.create_dataset(name, data=a)
    comm.Barrier()
    if rank == 0:
        write_json(folder / MARKER, {"format": FORMAT, "step": step, "n_ranks": comm.Get_size(), **marker})
        complete = sorted(c.parent for c in Path(root).glob(f"step_*/{MARKER}"))
        for old in complete[:-keep] if keep > 0 else []:
            shutil.rmtree(old, ignore_errors=True)
    comm.Barrier()
    return folder


def find_checkpoint(path):
    """The checkpoint folder meant by ``path``: a checkpoint folder itself, a ``checkpoints``
    folder or a run's output folder (then its latest complete checkpoint)."""
    path = Path(path)
    if (path / MARKER).is_file():
        problem = _incomplete(path)
        if problem:
            raise CheckpointError(f"--restart: {path} is not a complete checkpoint ({problem}); give the run "
                                  f"folder ({path.parent.parent}) to take its latest complete checkpoint")
        return path
    root = path / "checkpoints" if (path / "checkpoints").is_dir() else path
    found = []
    for m in root.glob(f"step_*/{MARKER}"):
        if not _incomplete(m.parent):
            found.append((read_marker(m.parent)["step"], m.parent))
    if not found:
        raise CheckpointError(f"--restart: no complete checkpoint in {path}; give a run folder that has "
                              f"checkpoints/step_*/{MARKER} or start the run afresh")
    return max(found)[1]


def _incomplete(folder):
    """Why checkpoint ``folder`` cannot be restarted from (its marker unreadable, a rank's
    file missing), or None."""
    try:
        info = read_marker(folder)
        n_ranks, _ = int(info["n_ranks"]), int(info["step"])
    except (OSError, ValueError, KeyError, TypeError):
        return f"{MARKER} is not a checkpoint marker"
    missing = [_rank_file(folder, r).name for r in range(n_ranks) if not _rank_file(folder, r).is_file()]
    return f"{missing[0]} is missing" if missing else None


def read_marker(folder):
    return json.loads((Path(folder) / MARKER).read_text())


def read_rank(folder, rank, solver_state=True):
    """Per-particle arrays, scalars and the preconditioner rows (or None) written by ``rank``;
    ``solver_state=False`` reads the particles only (the scalars are then {} and the rows None)."""
    with h5py.File(_rank_file(folder, rank), "r") as f:
        arrays = {k: np.asarray(v[()]) for k, v in f["particles"].items()}
        if not solver_state:
            return arrays, {}, None
        attrs = json.loads(f.attrs["scalars"])
        csr = None
        if "ppe_setup_matrix" in f:
            g = f["ppe_setup_matrix"]
            csr = tuple(np.asarray(g[k][()]) for k in ("indptr", "cols", "vals"))
    return arrays, attrs, csr
