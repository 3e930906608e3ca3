"""Checkpoints and restart (issue 4), on the Heinrich wedge at dx = 5 cm (slide, gauges, run-up).

* N steps straight, and N/2 steps + restart + the rest, on the same ranks: the particle fields
  are identical bit for bit and so are gauges.csv, runup.csv and slide.csv (the restart rebuilds
  the very preconditioner the first run was reusing).
* The same checkpoint restarted on 1 rank agrees to the PPE tolerance.
* Only the last ``keep`` complete checkpoints stay; a folder without its marker is not one.
"""
import json
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mpi4py import MPI

from helpers import case, gather_by_gid
from isph_mpi.io.checkpoint import MARKER, CheckpointError, find_checkpoint
from isph_mpi.io.output import read_pvd
from isph_mpi.simulation.run import run_case

N = 57  # odd: the checkpoint at step 28 falls inside a preconditioner-reuse window


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    comm = MPI.COMM_WORLD
    base = tmp_path_factory.mktemp("restart") if comm.rank == 0 else None
    base = comm.bcast(base, root=0)
    c = case("heinrich1992", spacing_m=0.05)
    _, sim_a = run_case(c, base / "straight", comm, max_steps=N, progress=None)
    straight = gather_by_gid(comm, sim_a)
    run_case(c, base / "restarted", comm, max_steps=N // 2, progress=None)
    comm.Barrier()
    if comm.rank == 0:
        shutil.copytree(base / "restarted", base / "one_rank")
    comm.Barrier()
    ckpt = find_checkpoint(base / "restarted")
    summary, sim_b = run_case(c, base / "restarted", comm, max_steps=N, progress=None, restart=ckpt)
    restarted = gather_by_gid(comm, sim_b)
    return c, base, straight, restarted, summary


def test_restart_on_the_same_ranks_is_bit_for_bit(runs):
    c, base, straight, restarted, summary = runs
    assert summary["steps"] == N and summary["steps_this_run"] == N - N // 2
    assert summary["restarted_from"].endswith(f"step_{N // 2:08d}")
    for k in ("x", "v", "p", "rho", "fs"):
        assert np.array_equal(straight[k], restarted[k]), k
    for name in ("gauges.csv", "runup.csv", "slide.csv"):
        a = (base / "straight" / name).read_text()
        b = (base / "restarted" / name).read_text()
        assert a == b, name
    rows = np.loadtxt(base / "restarted" / "gauges.csv", delimiter=",", comments="#", skiprows=2)
    assert np.all(np.diff(rows[:, 0]) > 0)  # no repeated sample
    # the .pvd lists every snapshot once, in time order, each file present
    steps = read_pvd(base / "restarted" / "particles.pvd")
    times = [t for t, _ in steps]
    assert times == sorted(set(times)) and all(f.is_file() for _, f in steps)


@pytest.mark.multirank
def test_restart_on_one_rank_agrees_to_solver_tolerance(runs):
    c, base, straight, _, _ = runs
    comm = MPI.COMM_WORLD
    err = None
    if comm.rank == 0:
        folder = base / "one_rank"
        ckpt = find_checkpoint(folder)
        assert json.loads((ckpt / MARKER).read_text())["n_ranks"] == comm.size
        _, sim = run_case(c, folder, MPI.COMM_SELF, max_steps=N, progress=None, restart=ckpt)
        one = gather_by_gid(MPI.COMM_SELF, sim)
        assert np.array_equal(one["gid"], straight["gid"])
        err = (float(np.max(np.abs(one["x"] - straight["x"]))), float(np.max(np.abs(one["p"] - straight["p"]))))
        g1 = np.loadtxt(folder / "gauges.csv", delimiter=",", comments="#", skiprows=2)
        g2 = np.loadtxt(base / "straight" / "gauges.csv", delimiter=",", comments="#", skiprows=2)
        assert g1.shape == g2.shape
        err += (float(np.nanmax(np.abs(g1 - g2))),)
        # the .pvd lists each step's pieces: those of the steps before the restart, then one
        listed = [folder / d.attrib["file"] for d in ET.parse(folder / "particles.pvd").getroot().iter("DataSet")]
        pieces = (all(f.is_file() for f in listed), sorted({f.stem[-5:] for f in listed}), listed[-1].stem[-5:])
    err, pieces = comm.bcast((err, pieces if comm.rank == 0 else None), root=0)
    print(f"1-rank restart vs 2-rank run: |dx| {err[0]:.2e} m, |dp| {err[1]:.2e} Pa, gauges {err[2]:.2e} m")
    # measured 1.9e-10 m, 2.1e-4 Pa and 0 m (PPE rtol 1e-8 on a different rank count)
    assert err[0] < 1e-9 and err[1] < 1e-3 and err[2] < 1e-9
    assert pieces == (True, [f"r{r:04d}" for r in range(comm.size)], "r0000")


def test_checkpoints_kept_and_incomplete_ignored(runs):
    _, base, _, _, _ = runs
    comm = MPI.COMM_WORLD
    root = base / "restarted" / "checkpoints"
    complete = sorted(p.parent.name for p in root.glob(f"step_*/{MARKER}"))
    assert complete == [f"step_{40:08d}", f"step_{N:08d}"]  # keep = 2: the t = 0.2 s one and the last
    comm.Barrier()
    if comm.rank == 0:
        (root / "step_99999999").mkdir()  # a write killed before its marker
        (root / "step_99999999" / "rank_0000.h5").write_bytes(b"")
    comm.Barrier()
    assert find_checkpoint(base / "restarted").name == f"step_{N:08d}"
    with pytest.raises(CheckpointError):
        find_checkpoint(base / "no_such_run")


def test_nan_stops_the_run_and_keeps_the_last_good_checkpoint(shared_dir):
    """A NaN put into one velocity (on purpose) stops the run on every rank with cause "nan";
    the newest checkpoint is from before it and holds finite fields."""
    from isph_mpi.io.checkpoint import read_marker, read_rank
    from isph_mpi.simulation.solver import RunFailure

    comm = MPI.COMM_WORLD
    c = case("hydrostatic", end_s=0.2)
    c.checkpoint_interval_s = 0.02

    def poison(sim):
        if sim.t > 0.05 and sim.rank == 0:
            sim.owned.v[0] = np.nan

    with pytest.raises(RunFailure) as err:
        run_case(c, shared_dir, comm, on_step=poison, progress=None)
    assert err.value.cause == "nan" and "non-finite" in str(err.value)
    comm.Barrier()
    summary = json.loads((shared_dir / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failure"]["cause"] == "nan"
    ckpt = find_checkpoint(shared_dir)
    assert read_marker(ckpt)["t"] == pytest.approx(0.04, abs=1e-9)
    arrays, _, _ = read_rank(ckpt, comm.rank)
    assert np.all(np.isfinite(arrays["v"])) and np.all(np.isfinite(arrays["x"]))
