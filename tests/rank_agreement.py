"""Run under ``mpirun -n N`` by tests/test_ranks.py: the dam break without shifting, with a tight
PPE tolerance, on all N ranks and (on rank 0) on one rank; prints one JSON line with the
largest position difference, the step counts and the slab cut positions of the N-rank run."""
import json
import sys
from pathlib import Path

import petsc4py

petsc4py.init([])
from mpi4py import MPI  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from helpers import case, gather_by_gid, run_to  # noqa: E402

from isph_mpi.simulation.solver import Simulation  # noqa: E402

T_END = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1


def run(comm):
    c = case("dambreak", end_s=T_END, spacing_m=0.146 / 20)
    c.petsc_options = {"ksp_rtol": 1e-12, "ksp_atol": 1e-10}
    c.shifting_coefficient = 0.0
    sim = Simulation(c, comm)
    sim.initialise()
    run_to(sim, T_END)
    return gather_by_gid(comm, sim), sim


world = MPI.COMM_WORLD
par, sim = run(world)
owned = world.gather(int(sim.owned.n_local))
if world.rank == 0:
    ref, ref_sim = run(MPI.COMM_SELF)
    same = bool(np.array_equal(ref["gid"], par["gid"]))
    dev = float(np.max(np.abs(ref["x"] - par["x"]))) if same else float("inf")
    print(json.dumps({"ranks": world.size, "max_position_difference_m": dev, "same_particles": same,
                      "steps": [ref_sim.step_count, sim.step_count], "owned_per_rank": owned}))
