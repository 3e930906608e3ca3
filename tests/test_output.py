"""The output folder: a .pvd time series of .pvtu steps with one .vtu piece per rank and the
documented point fields, summary.json with its keys, provenance, and the CSV monitors."""
import json

import numpy as np
from mpi4py import MPI

from helpers import case
from isph_mpi.io.output import read_pvd, read_pvtu_points
from isph_mpi.simulation.run import run_case

FIELDS = {"velocity", "pressure", "density", "kind", "gid", "rank", "free_surface"}
SUMMARY_KEYS = {"n_fluid", "n_boundary", "n_ranks", "steps", "t_end", "wall_seconds", "phase_seconds",
                "ppe_iterations_mean", "particle_steps_per_second", "provenance"}


def test_output_folder(shared_dir):
    comm = MPI.COMM_WORLD
    c = case("hydrostatic", end_s=0.3)
    summary, sim = run_case(c, shared_dir, comm)
    comm.Barrier()
    steps = read_pvd(shared_dir / "particles.pvd")
    times = [t for t, _ in steps]
    assert np.allclose(times, [0.0, 0.1, 0.2, 0.3])
    x, data = read_pvtu_points(steps[-1][1])
    assert set(data) == FIELDS
    assert len(x) == summary["n_fluid"] + summary["n_boundary"]
    assert np.array_equal(np.sort(data["gid"]), np.arange(len(x)))
    assert set(np.unique(data["rank"])) == set(range(comm.Get_size()))
    assert set(np.unique(data["kind"])) == {0, 1}
    s = json.loads((shared_dir / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s) and s["n_ranks"] == comm.Get_size() and s["status"] == "completed"
    assert s["t_end"] == 0.3 and s["steps"] == summary["steps"]
    prov = s["provenance"]
    assert prov["case_sha256"] and prov["git_hash"] and "ppe_ksp_type" in prov["petsc_options"]
    assert (shared_dir / "case.toml").read_text() == c.text


def test_provenance_in_vtk_field_data(shared_dir):
    """Every .vtu piece carries the run's provenance and its time as VTK field data."""
    from isph_mpi.io.output import read_field_data

    comm = MPI.COMM_WORLD
    summary, _ = run_case(case("hydrostatic", end_s=0.1), shared_dir, comm, progress=None)
    comm.Barrier()
    prov = summary["provenance"]
    for t, pvtu in read_pvd(shared_dir / "particles.pvd"):
        for r in range(comm.Get_size()):
            fd = read_field_data(pvtu.parent / f"{pvtu.stem}_r{r:04d}.vtu")
            assert fd["git_hash"] == prov["git_hash"] and fd["case_sha256"] == prov["case_sha256"]
            assert fd["n_ranks"] == comm.Get_size() and fd["TimeValue"] == t
            assert "-ppe_pc_type gamg" in fd["petsc_options"]
