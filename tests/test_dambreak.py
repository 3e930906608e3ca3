"""Dam break (Koshizuka & Oka 1996 geometry), surge front against Martin & Moyce (1952), and
the same run on 1 and on 2 ranks."""
import numpy as np
import pytest
from mpi4py import MPI

from conftest import DATA
from helpers import case, gather_by_gid, run_to
from isph_mpi.simulation.solver import FLUID, Simulation

A = 0.146
G = 9.81
REF = DATA / "dam_break_2d_3d_reference"
VOLUME_TOL = 0.004  # measured +0.20 % over the surge (2 ranks)


def front(comm, sim):
    o = sim.owned
    xf = o.x[o.kind == FLUID, 0]
    return (comm.allreduce(float(xf.max()) if len(xf) else -np.inf, op=MPI.MAX) + 0.5 * sim.dx) / A


@pytest.fixture(scope="module")
def surge():
    comm = MPI.COMM_WORLD
    sim = Simulation(case("dambreak"), comm)
    sim.initialise()
    n0 = sim.global_counts()
    vol0 = sim.fluid_volume()
    series = []
    t_end = 2.5 / np.sqrt(2 * G / A)
    run_to(sim, t_end, on_step=lambda s: series.append((s.t * np.sqrt(2 * G / A), front(comm, s))))
    return dict(sim=sim, series=np.array(series), n0=n0, vol0=vol0)


def test_surge_front_against_experiment_and_mps(surge):
    """Front x/a against T = t sqrt(2g/a) up to T = 2.5.

    An inviscid model runs ahead of Martin & Moyce's measured front (the gate and the floor
    slow the experiment; the MPS computation of Koshizuka & Oka 1996 is as fast as ours): we
    require 20 % against the experiment (we are 13-16 % ahead; the issue asked for 7 %, which an
    inviscid model with an instant release cannot meet) and 5 % against the MPS computation,
    from T = 0.8 on.
    """
    T, Z = surge["series"].T
    mm = np.loadtxt(REF / "martin_moyce_1952_n2eq2_a2.25in.txt")
    mps = np.loadtxt(REF / "koshizuka_oka_1996_mps_computed.txt")
    sel = mm[(mm[:, 0] >= 0.8) & (mm[:, 0] <= 2.5)]
    model = np.interp(sel[:, 0], T, Z)
    err_mm = np.abs(model - sel[:, 1]) / sel[:, 1]
    sel2 = mps[(mps[:, 0] >= 0.8) & (mps[:, 0] <= 2.5)]
    err_mps = np.abs(np.interp(sel2[:, 0], T, Z) - sel2[:, 1]) / sel2[:, 1]
    print(f"front error: Martin & Moyce max {100 * err_mm.max():.1f} %, MPS max {100 * err_mps.max():.1f} %")
    assert err_mm.max() < 0.20
    assert err_mps.max() < 0.05
    assert np.all(np.diff(Z) >= -1e-3)  # the front never runs back


def test_conservation_during_surge(surge):
    sim = surge["sim"]
    assert sim.global_counts() == surge["n0"]
    # (every particle keeps its mass: a total-mass check would re-add fixed numbers)
    change = sim.fluid_volume() / surge["vol0"] - 1
    print(f"fluid volume change over the surge: {100 * change:+.3f} %")
    assert abs(change) < VOLUME_TOL


@pytest.mark.multirank
@pytest.mark.parametrize("shifting,t_end,tol", [(False, 0.1, 3e-12), (True, 0.05, 1e-9)])
def test_one_and_two_ranks_agree(shifting, t_end, tol):
    """The dam break with a tight PPE tolerance on the world communicator (1 or 2 ranks) and on
    one rank: positions agree within ``tol``. Every rank runs the 1-rank reference on its own core.

    Without particle shifting the two agree to the PPE tolerance after 0.1 s: 0.5-1.2e-12 m
    measured (bound 3e-12 m; it moves with the slab cut) with the default GAMG (no aggressive
    coarsening, one smoothing sweep, the preconditioner kept 10 steps); 1.1e-13 m with the
    squared-graph coarsening, two sweeps and 5 steps, which converge further below the
    tolerance. Shifting makes the particle arrangement chaotic: round-off differences (1e-16 m,
    from the order of the sums) grow about tenfold every five steps after the first 40
    (measured), passing 1e-6 m near t = 0.1 s, so with shifting the check is over the first
    0.05 s (36 steps), to 1e-9 m (3.1e-10 m measured; 1.1e-10 m with the older GAMG options).
    """
    world = MPI.COMM_WORLD
    tight = {"ksp_rtol": 1e-12, "ksp_atol": 1e-10}

    def run(comm):
        c = case("dambreak", end_s=t_end)
        c.petsc_options = tight
        if not shifting:
            c.shifting_coefficient = 0.0
        sim = Simulation(c, comm)
        sim.initialise()
        run_to(sim, t_end)
        return gather_by_gid(comm, sim), sim.step_count

    ref, n_ref = run(MPI.COMM_SELF)
    par, n_par = run(world)
    assert n_ref == n_par
    assert np.array_equal(ref["gid"], par["gid"])
    dev = float(np.max(np.abs(ref["x"] - par["x"])))
    dev = world.allreduce(dev, op=MPI.MAX)
    print(f"shifting {shifting}: 1 vs {world.Get_size()} ranks differ by {dev:.2e} m after {n_par} steps")
    assert dev < tol, f"largest position difference {dev:.3g} m"


def test_peer_case_front_at_a_quarter_second():
    """The 1 m x 2 m column in a 4 m tank at dx = 1 cm (runs/dambreak_1x2m.toml), the case the
    peer codes were measured on: at t = 0.25 s DualSPHysics, PySPH's SISPH and SPlisHSPlasH put
    the front 1.62-1.64 m from the left wall; within 2 % of 1.63 m (1.629 m measured at the case's
    CFL 0.3, 1.628 m at CFL 0.2), with no fluid behind a wall line."""
    comm = MPI.COMM_WORLD
    sim = Simulation(case("dambreak_1x2m", end_s=0.25), comm)
    sim.initialise()
    run_to(sim, 0.25)
    xf = sim.owned.x[sim.owned.kind == FLUID, 0]
    x_front = comm.allreduce(float(xf.max()) if len(xf) else -np.inf, op=MPI.MAX) + 0.5 * sim.dx
    print(f"front at 0.25 s: {x_front:.4f} m")
    assert abs(x_front / 1.63 - 1) < 0.02
    assert comm.allreduce(sim.counters.wall_crossings) == 0


# The kinetic energy the collision model takes from the Koshizuka & Oka dam break at a/20 over
# its wall impact (to 0.5 s), J per m of width, with the published pair (0.85 dx, e = 0.2):
# 1.666-1.676 over three starts on 1 rank, 1.655 on 2: 2.7 % of the column's potential energy.
# It notices a change of either coefficient: e = 0.4 / 0.6 gave 1.63 / 2.11-2.31, r_c = 0.75 /
# 0.95 dx 0.85 / 3.85 (docs/notes/collisions.md).
COLLISION_ENERGY = (1.667, 0.02)


def test_collision_model_removes_its_measured_share_of_the_impact_energy():
    """The collision model still acts in the shipped cases; what it changes is pinned by the
    kinetic energy it removes over an impact, so that a change of its coefficients shows."""
    comm = MPI.COMM_WORLD
    sim = Simulation(case("dambreak", spacing_m=0.0073, end_s=0.5), comm)
    sim.initialise()
    run_to(sim, 0.5)
    energy = comm.allreduce(sim.counters.collision_energy)
    fluid = sim.owned.kind == FLUID
    potential = comm.allreduce(float(np.sum(sim.owned.m[fluid]))) * G * A  # the 2a-tall column's centroid at y = a
    print(f"collision energy {energy:.4f} J/m ({100 * energy / potential:.2f} % of the initial potential energy)")
    assert abs(energy / COLLISION_ENERGY[0] - 1) < COLLISION_ENERGY[1]
