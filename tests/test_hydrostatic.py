"""Hydrostatic tank, 1 m of water in a 1 m wide tank at dx = 2 cm, 2 s."""
import numpy as np
import pytest

from helpers import case, gather_by_gid, run_to
from isph_mpi.simulation.solver import FLUID, Simulation

RHO0, G, H = 1000.0, 9.81, 1.0


@pytest.fixture(scope="module")
def tank():
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    sim = Simulation(case("hydrostatic"), comm)
    sim.initialise()
    start = gather_by_gid(comm, sim)
    vol0 = sim.fluid_volume()
    speeds = []
    run_to(sim, 2.0, on_step=lambda s: speeds.append(
        comm.allreduce(float(np.max(np.hypot(*s.owned.v[s.owned.kind == FLUID].T))), op=MPI.MAX)))
    end = gather_by_gid(comm, sim)
    return dict(sim=sim, start=start, end=end, vol0=vol0, speeds=np.array(speeds))


def test_pressure_is_hydrostatic(tank):
    e = tank["end"]
    fl = e["kind"] == FLUID
    err = e["p"][fl] - RHO0 * G * (H - e["x"][fl, 1])
    rms = np.sqrt(np.mean(err ** 2))
    print(f"RMS of p - rho0 g (H - y): {rms:.3f} Pa")
    # measured 0.26 Pa (2 ranks); the surface offset rho0 g dx/2 this rule removed was 98.1 Pa
    assert rms < 0.6, f"RMS pressure error {rms:.2f} Pa"


def test_particles_stay_at_rest(tank):
    print(f"largest speed over 2 s: {tank['speeds'].max():.3g} m/s")
    # measured 3.4e-4 m/s, at the first step (the start from the lattice); 1.1e-4 m/s at 2 s
    assert tank["speeds"].max() < 7e-4, f"largest speed {tank['speeds'].max():.3g} m/s"
    assert tank["speeds"][-1] < 2.5e-4, f"speed at 2 s {tank['speeds'][-1]:.3g} m/s"


def test_free_surface_flat(tank):
    e = tank["end"]
    dx = tank["sim"].dx
    top = (e["kind"] == FLUID) & (e["fs"] == 1) & (e["x"][:, 1] > 0.5)
    assert top.sum() >= 45  # the whole top row is detected
    level = e["x"][top, 1] + 0.5 * dx  # a surface particle sits dx/2 below the surface
    assert np.all(np.abs(level - H) < 0.5 * dx), (level.min(), level.max())


def test_no_particle_inside_a_wall(tank):
    e = tank["end"]
    x = e["x"][e["kind"] == FLUID]
    assert np.all((x[:, 0] > 0.0) & (x[:, 0] < 1.0) & (x[:, 1] > 0.0))


def test_conservation(tank):
    s, e = tank["start"], tank["end"]
    sim = tank["sim"]
    assert np.array_equal(s["gid"], e["gid"]) and np.array_equal(s["kind"], e["kind"])
    # (every particle keeps its mass: a total-mass check would re-add fixed numbers)
    change = sim.fluid_volume() / tank["vol0"] - 1
    print(f"fluid volume change {100 * change:+.4f} %")
    assert abs(change) < 1e-3
    # what the valves and the clamp would act on: nothing in still water (2 ranks: all zero)
    c = sim.counters
    counts = [sim.comm.allreduce(k) for k in (c.clamped, c.wall_crossings, c.fast_steps, c.speed_limited, c.pushed_out)]
    assert counts == [0, 0, 0, 0, 0], counts


def test_wall_probes_read_the_hydrostatic_pressure(tank):
    """Probes on the tank's right wall (and one on the floor) read rho0 g (H - y) after 2 s of
    steps: the kernel average carries each particle's pressure to the wall point along the
    gradient the last corrector applied (isph_mpi.simulation.monitors), rho0 g in still water. Within 1 Pa
    (measured 0.3 Pa: 1e-4 of rho0 g H); a probe above the water reads 0."""
    from isph_mpi.model.case import Probe
    from isph_mpi.simulation.monitors import Monitors

    sim = tank["sim"]
    depths = [0.9, 0.5, 0.1]
    sim.case.probes = tuple(Probe(f"p{k}", (1.0, H - d)) for k, d in enumerate(depths)) + (
        Probe("floor", (0.5, 0.0)), Probe("air", (1.0, 1.2)))
    p = Monitors(sim, None).probes()
    exact = [RHO0 * G * d for d in depths] + [RHO0 * G * H, 0.0]
    err = np.abs(p - exact)
    print("probes", np.round(p, 1), "exact", exact)
    assert np.all(err < 1.0), err
    assert p[-1] == 0.0


def test_probes_carry_the_pressure_along_its_gradient(tank):
    """A linear pressure field that is not hydrostatic (the wall-normal gradient of an impact,
    3 rho0 g towards the right wall, over the hydrostatic one) is read exactly at points on the
    walls, in a corner and in the water: the first-order carry is exact for a linear field
    however the kernel is truncated, and each rank's owned sums combine to the same value on any
    rank count."""
    from isph_mpi.model.case import Probe
    from isph_mpi.simulation.monitors import Monitors

    sim = tank["sim"]
    saved = sim.last_pressure_field
    grad = np.array([3.0 * RHO0 * G, -RHO0 * G])
    p0 = 5000.0
    x = sim.owned.x.copy()
    sim.last_pressure_field = (x, p0 + x @ grad, np.tile(grad, (len(x), 1)))
    pts = [(1.0, 0.3), (1.0, 0.0), (0.0, 0.5), (0.5, 0.0), (0.4, 0.6)]
    try:
        sim.case.probes = tuple(Probe(f"q{k}", pt) for k, pt in enumerate(pts))
        p = Monitors(sim, None).probes()
    finally:
        sim.last_pressure_field = saved
    exact = np.maximum(p0 + np.array(pts) @ grad, 0.0)
    print("probes", np.round(p, 3), "exact", exact)
    assert np.allclose(p, exact, rtol=0, atol=1e-6 * RHO0 * G * H)


def test_slower_wall_response_keeps_the_tank_at_rest():
    """``solver.wall_response_cfl = 0.2`` (the walls answer an approach over a CFL-0.2 time,
    floored by sqrt(g h)): the tank stays hydrostatic and at rest (measured 0.26 Pa RMS,
    1.1e-4 m/s at 2 s). Without the floor the response time of water at rest was seconds:
    10.9 Pa RMS and 0.045 m/s after 2 s."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    c = case("hydrostatic", wall_response_cfl=0.2)
    sim = Simulation(c, comm)
    sim.initialise()
    run_to(sim, 2.0)
    e = gather_by_gid(comm, sim)
    fl = e["kind"] == FLUID
    rms = np.sqrt(np.mean((e["p"][fl] - RHO0 * G * (H - e["x"][fl, 1])) ** 2))
    speed = float(np.max(np.hypot(*e["v"][fl].T)))
    print(f"wall_response_cfl 0.2: RMS {rms:.3f} Pa, largest speed {speed:.3g} m/s at 2 s")
    assert rms < 1.0 and speed < 5e-4
