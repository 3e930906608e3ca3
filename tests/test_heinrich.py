"""Heinrich (1992) free wedge at the case's spacing (2 cm), 3 s, with no safety valve: it
accelerates from rest, reaches the floor and stops between 0.75 and 1.1 s; hardly any fluid is
found behind the walls or inside the wedge; the leading crest travels near sqrt(gh); the splash
above the wedge stays water (fluid volume conserved, no spray) and the waves run up the beach
and down again."""
import numpy as np
import pytest
from mpi4py import MPI

from helpers import case, gauge_series, run_to
from isph_mpi.model import geometry
from isph_mpi.checks.analysis import first_crest_above, running_median
from isph_mpi.simulation.monitors import Monitors
from isph_mpi.simulation.solver import FLUID, Simulation


@pytest.fixture(scope="module")
def wedge_run():
    comm = MPI.COMM_WORLD
    sim = Simulation(case("heinrich1992"), comm)
    sim.initialise()
    series, inside, gauges, runup, fast = [], [], [], [], []
    monitors = Monitors(sim, None)
    assert not sim.case.push_out and sim.case.max_speed_m_s == 0  # no safety valve

    def watch(s):
        vals = monitors.sample()
        if vals:
            gauges.append([s.t, *vals["gauges"]])
            runup.append([s.t, *vals["runup"]])
        m = s.slides[0]
        series.append((s.t, m.state.s, m.state.v))
        o = s.owned
        fl = o.kind == FLUID
        poly = np.asarray(m.spec.polygon_m) + m.state.s * m.t_hat
        n_in = int(geometry.inside_polygon(o.x[fl], poly).sum())
        n_wall = int(np.sum(geometry.signed_wall_distance(o.x[fl], s.case.walls) < -0.25 * s.dx))
        inside.append(comm.allreduce(n_in + n_wall, op=MPI.SUM))
        if s.t > 1.5:
            fast.append(comm.allreduce(int(np.sum(np.hypot(*o.v[fl].T) > 3.0))))

    vol0 = sim.fluid_volume()
    run_to(sim, 3.0, on_step=watch)
    sim.gauge_series = np.array(gauges)
    sim.runup_series = np.array(runup)
    sim.volume_change = sim.fluid_volume() / vol0 - 1.0
    sim.fast_after_1_5 = np.array(fast)
    return sim, np.array(series), np.array(inside)


def test_wedge_accelerates_and_stops_on_the_floor(wedge_run):
    sim, series, _ = wedge_run
    t, s, v = series.T
    m = sim.slides[0]
    # the stop itself (s = 0.693 m) is the case's stop_distance_m: not asserted, it is the input
    assert m.state.stopped
    print(f"stop time {m.stop_time:.3f} s")
    assert 0.93 <= m.stop_time <= 1.02, m.stop_time  # measured 0.984 s (2 ranks)
    early = t < 0.2
    assert np.all(np.diff(v[early]) > 0)  # accelerates from rest
    a0 = v[early][-1] / t[early][-1]
    # initial acceleration below the frictionless-in-air value g sin 45 and above the
    # buoyancy-and-added-mass estimate of the ln cosh law (gamma = 2, C_m = 1: g sin45 / 3)
    assert 9.81 * 0.7071 / 3 * 0.7 < a0 < 9.81 * 0.7071 * 0.5
    print(f"peak speed {m.peak_speed:.3f} m/s, stop time {m.stop_time:.3f} s")
    assert 0.95 < m.peak_speed < 1.15  # measured 1.074 m/s (2 ranks)


def test_hardly_any_fluid_inside_wedge_or_walls(wedge_run):
    """The detector (Simulation.counters.wall_crossings, fluid behind a wall line or inside the wedge at
    the end of a step) with no push-out valve: measured 1.3e-4 (1 rank) to 1.4e-4 (2 ranks) of
    the fluid particle-steps at 2 cm (the target is 1e-5, not met), and at no
    step more than 4 particles more than dx/4 past a wall line or inside the wedge.

    Where they are (dx = 4 cm, 3 s, 1,051 particle-steps): 90 % are fluid particles at rest inside
    the wedge's outline after it stops, within about 1.3 dx of its two 45 deg corners (on the floor
    and where its top meets the slope), where the face layers of slide particles do not reach; the
    rest are the run-down film at the beach's water line after 2.7 s."""
    sim, _, inside = wedge_run
    crossings = sim.comm.allreduce(sim.counters.wall_crossings)
    n_fluid = sim.global_counts()[0]
    frac = crossings / (n_fluid * sim.step_count)
    print(f"wall crossings {crossings} = {frac:.2e} of the fluid particle-steps; at most {inside.max()} at once")
    assert frac < 3e-4
    assert inside.max() <= 8, f"{inside.max()} fluid particles inside the wedge or a wall"


def test_leading_crest_travels_near_the_long_wave_speed(wedge_run):
    """The leading crest (first maximum above 5 mm) reaches x = 3, 4, 5 m at times whose slope is
    0.91 sqrt(g h) within 0.03, h = 1 m (measured 0.91 at 2 cm: the crest slows a little between the
    gauges, dispersion)."""
    sim = wedge_run[0]
    g = sim.gauge_series
    crests = [first_crest_above(g[:, 0], g[:, k + 1], 0.005) for k in range(3)]
    arrivals = [c[0] for c in crests]
    assert None not in arrivals, arrivals
    speed = np.polyfit(arrivals, [3.0, 4.0, 5.0], 1)[0]
    heights = np.array([c[1] for c in crests])
    print(f"crest arrivals {arrivals}, heights {np.round(100 * heights, 2)} cm, speed {speed:.3f} m/s = "
          f"{speed / np.sqrt(9.81):.3f} sqrt(gh)")
    assert abs(speed / np.sqrt(9.81) - 0.91) < 0.03


def test_leading_crest_heights(wedge_run):
    """The leading crest's height at x = 3, 4 and 5 m, against the figures the README gives for
    2 cm (6.73 / 4.57 / 3.88 cm on 2 ranks): within 3 mm, about twice the spread between rank
    counts and runs (shifting makes the particle arrangement chaotic)."""
    g = wedge_run[0].gauge_series
    heights = np.array([first_crest_above(g[:, 0], g[:, k + 1], 0.005)[1] for k in range(3)])
    print(f"leading crest heights {np.round(100 * heights, 2)} cm")
    assert np.all(np.abs(heights - np.array([0.0673, 0.0457, 0.0388])) < 0.003), heights


def test_splash_stays_water_and_waves_run_up_and_down(wedge_run):
    """The splash above the wedge settles instead of turning into a cloud of fast particles (the
    defect of the plain corrected pressure gradient, see isph_mpi.physics.pressure_gradient):
    with no speed limit, after 1.5 s at most 0.1 % of the fluid particles are faster than 3 m/s
    at any step (measured: 2 particles, 0.015 %), and the fluid volume is kept within 0.3 %
    (measured +0.12 %, drops counted by their own squares). The leading wave runs up the 15 deg
    beach by 7-17.5 cm at 1.8-2.4 s and runs down again to less than 3 cm by 3 s (measured
    1.9 cm).

    The largest run-up is a film's or a drop's, and the flow over the wedge is chaotic after
    1.5 s. Two builds whose sums differ only in round-off (kernels evaluated in the pair loops,
    or once per neighbour list) agree at the gauges to 7 um until 1 s, 0.7 mm at 1.5 s and
    41 mm at 3 s, and their largest run-up in runup.csv is 15.3 and 16.5 cm. Here, with the
    PPE's preconditioner options changed as well, this test measured 12.0 cm at 1.99 s before
    and 15.0 cm at 2.20 s after. The collision model (isph_mpi.physics.collision), which takes
    energy out of the approaching pairs of the splash and of the film on the beach, lowered it:
    9.5 cm at 2.12 s here, and 7.6-10.6 cm in runs of the case with its coefficients changed
    (restitution 0.2 or 0.5, range 0.75 or 0.85 dx). The band is that spread, not a tolerance
    on one figure."""
    sim = wedge_run[0]
    n_fluid = sim.global_counts()[0]
    worst = int(sim.fast_after_1_5.max())
    print(f"at most {worst} fluid particles faster than 3 m/s after 1.5 s ({100 * worst / n_fluid:.3f} %), "
          f"volume change {100 * sim.volume_change:+.2f} %")
    assert worst <= 0.001 * n_fluid, f"{worst} fluid particles faster than 3 m/s"
    assert abs(sim.volume_change) < 0.003, f"fluid volume changed by {100 * sim.volume_change:.2f} %"
    t, r = sim.runup_series[:, 0], sim.runup_series[:, 1]
    ok = np.isfinite(r)
    r = running_median(r)  # over 0.05 s: drops the one-sample spikes of a film or a drop on the beach
    k = int(np.argmax(np.where(ok, r, -np.inf)))
    print(f"largest run-up {r[k]:.3f} m at {t[k]:.2f} s; at 3 s {r[ok][-1]:.3f} m")
    assert 0.07 < r[k] < 0.175 and 1.8 < t[k] < 2.4
    assert r[ok][-1] < 0.03


def _wedge_at_two_steps(slide_response_cfl):
    """Heinrich at 4 cm to 1.2 s at CFL 0.2 and 0.1 (time.dt_max_s scaled alike): for each, the
    gauges on a common 0.01 s grid and the wedge's travel at 0.5 s."""
    comm = MPI.COMM_WORLD
    t = np.arange(0.0, 1.2 + 1e-9, 0.01)
    out = []
    for cfl in (0.2, 0.1):
        c = case("heinrich1992", spacing_m=0.04, cfl=cfl, dt_max_s=0.025 * cfl,
                 slide_response_cfl=slide_response_cfl)
        travel = []

        def watch(s):
            if not travel and s.t >= 0.5:
                travel.append(s.slides[0].state.s)

        g, _ = gauge_series(c, comm, 1.2, on_step=watch)
        out.append((np.column_stack([np.interp(t, g[:, 0], g[:, k]) for k in (1, 2, 3)]), travel[0]))
    return out


def test_slide_faces_make_the_waves_independent_of_the_step():
    """The slides' faces answer a fluid particle's approach over a CFL-0.2 time
    (``solver.slide_response_cfl = 0.2``, :func:`isph_mpi.physics.ppe.extension_dp`), not within
    the step. Heinrich at 4 cm to 1.2 s, CFL 0.2 against 0.1: the gauges at x = 3 / 4 / 5 m differ
    by at most 1.2 mm RMS, the leading crest at x = 3 m by 2 mm and the wedge's travel at 0.5 s
    by 3 mm (measured 0.67 / 0.46 / 0.24 mm, crest 6.75 / 6.68 cm, travel 271.8 / 270.9 mm).
    With the one-step response (0) the same pair differs by 2.53 / 1.56 / 0.67 mm, crest 6.56 /
    6.16 cm and travel 265.1 / 252.3 mm: a harder face at every halving of the step."""
    (g2, s2), (g1, s1) = _wedge_at_two_steps(0.2)
    rms = np.sqrt(np.mean((g2 - g1) ** 2, axis=0))
    crest = abs(g2[:, 0].max() - g1[:, 0].max())
    print(f"CFL 0.2 against 0.1: gauge RMS {np.round(1000 * rms, 2)} mm, crest g3 {100 * g2[:, 0].max():.2f} / "
          f"{100 * g1[:, 0].max():.2f} cm, wedge travel at 0.5 s {1000 * s2:.1f} / {1000 * s1:.1f} mm")
    assert np.all(rms < 0.0012), rms
    assert crest < 0.002 and abs(s2 - s1) < 0.003


@pytest.mark.multirank
def test_gauges_on_one_and_two_ranks_agree():
    """The Heinrich gauges (x = 3, 4, 5 m: on both sides of the 2-rank slab cut) over the first
    0.2 s, sampled every 0.01 s, on one rank (each rank runs it on its own core) and on the world
    communicator, with a tight PPE tolerance: the series agree to 1e-12 m (measured 2.3e-15 m on
    1 against 2 ranks: round-off, which shifting amplifies only later)."""
    world = MPI.COMM_WORLD
    tight = {"ksp_rtol": 1e-12, "ksp_atol": 1e-10}

    def run(comm):
        c = case("heinrich1992", spacing_m=0.04)
        c.petsc_options = tight
        return gauge_series(c, comm, 0.2)

    ref, _ = run(MPI.COMM_SELF)
    par, sim = run(world)
    assert ref.shape == par.shape and ref.shape[0] >= 20
    assert np.array_equal(ref[:, 0], par[:, 0])
    assert np.all(np.isfinite(par[:, 1:]))
    dev = world.allreduce(float(np.max(np.abs(ref[:, 1:] - par[:, 1:]))), op=MPI.MAX)
    print(f"1 vs {world.Get_size()} ranks: gauges differ by at most {dev:.2e} m over 0.2 s; "
          f"slab cuts {sim.cuts[1:-1]}")
    assert dev < 1e-12
