"""Wall sensors (``probes.patch_m > 0``, isph_mpi.simulation.monitors) and the wall-pressure
measures of isph_mpi.checks.analysis (impulse, time mean, box filter, resampling), which
postprocess/dambreak_pressure.py applies to the dam breaks.

The MPI tests run on any rank count and assert on reduced values: the sensor is one reduction
of owned sums, so it reads the same on 1 and 2 ranks."""
import math

import numpy as np
import pytest

from conftest import ROOT, run_isph
from helpers import case, gather_by_gid, run_to
from isph_mpi.checks import analysis
from isph_mpi.model.case import Probe
from isph_mpi.physics.kinds import WALL

RHO0, G, H, DX = 1000.0, 9.81, 1.0, 0.02


@pytest.fixture(scope="module")
def tank():
    """The still tank (1 m of water, 1 m wide, dx = 2 cm) after 0.3 s of steps."""
    from mpi4py import MPI

    from isph_mpi.simulation.solver import Simulation

    sim = Simulation(case("hydrostatic"), MPI.COMM_WORLD)
    sim.initialise()
    return run_to(sim, 0.3)


def _readings(sim, points, patch):
    from isph_mpi.simulation.monitors import Monitors

    saved = sim.case.probes, sim.case.probe_patch_m
    sim.case.probes = tuple(Probe(f"s{k}", pt) for k, pt in enumerate(points))
    sim.case.probe_patch_m = patch
    try:
        return Monitors(sim, None).readings()
    finally:
        sim.case.probes, sim.case.probe_patch_m = saved


def test_still_tank_sensors_read_the_hydrostatic_pressure(tank):
    """Sensors 5 cm across on the right wall read rho0 g (H - y): the mean of the wall
    particles' own pressure (the Neumann extension of the fluid's, kept by the step) over the
    patch; measured 9.6 Pa (1e-3 rho0 g H) below it at every depth. On the floor the first row
    lies dx/2 below the wall line and reads the pressure there, rho0 g (H + dx/2) (measured
    -10 Pa). The probes' point readings stay as they were (within 1 Pa)."""
    depths = [0.9, 0.5, 0.1]
    pts = [(1.0, H - d) for d in depths] + [(0.5, 0.0)]
    point, sensor = _readings(tank, pts, 0.05)
    exact = np.array([RHO0 * G * d for d in depths] + [RHO0 * G * (H + 0.5 * DX)])
    print("sensors", np.round(sensor, 1), "exact", exact, "points", np.round(point, 1))
    assert np.all(np.abs(sensor - exact) < 2e-3 * RHO0 * G * H), sensor - exact
    assert np.all(np.abs(point[:3] - exact[:3]) < 1.0)


def _reference(all_, site_a, t, n, s_p, patch):
    """The sensor's reading from every particle (gathered): the first wall row behind the
    segment, within max(patch/2, the nearest one's distance) of the probe along it."""
    rel = all_["x"] - np.asarray(site_a)
    s, d = rel @ t, rel @ n
    row = (all_["kind"] == WALL) & (np.abs(d + 0.5 * DX) <= 0.25 * DX) & (s >= 0) & (s <= 1.3 + 1e-12)
    dist = np.abs(s - s_p)
    half = max(0.5 * patch, dist[row].min()) + 1e-6 * DX
    sel = row & (dist <= half)
    return all_["p"][sel].mean(), int(sel.sum())


def test_sensor_patch_selection(tank):
    """On a wall pressure set to a linear field, each sensor reads the mean over its patch of the
    first row (checked against a selection of all particles gathered on every rank): a 9 cm patch
    centred on a particle takes 5, one smaller than dx the nearest particle, and a probe half-way
    between two particles their mean, which for a linear field is its value at the probe's foot
    on the first row. Deeper rows and the floor's particles are never taken."""
    from mpi4py import MPI

    sim = tank
    o = sim.owned
    wall = o.kind == WALL
    saved = o.p.copy()
    field = lambda x: 1000.0 + 3000.0 * x[:, 1] + 500.0 * x[:, 0]  # noqa: E731
    o.p[wall] = field(o.x[wall])
    try:
        all_ = gather_by_gid(MPI.COMM_WORLD, sim)
        # right wall (from (1, 0) up to (1, 1.3), water on its left): rows at y = (k + 1/2) dx
        cases = [((1.0, 0.31), 0.09, 5), ((1.0, 0.31), 0.005, 1), ((1.0, 0.5), 0.005, 2), ((1.0, 0.5), 0.05, 2),
                 ((1.0, 0.3), 0.05, 2), ((1.0, 0.3), 0.07, 4)]
        for pt, patch, count in cases:
            _, sensor = _readings(sim, [pt], patch)
            ref, n_sel = _reference(all_, (1.0, 0.0), np.array([0.0, 1.0]), np.array([-1.0, 0.0]), pt[1], patch)
            foot = field(np.array([[1.0 + 0.5 * DX, pt[1]]]))[0]
            print(pt, patch, sensor[0], ref, n_sel, foot)
            assert n_sel == count
            assert sensor[0] == pytest.approx(ref, rel=1e-12)
            assert sensor[0] == pytest.approx(foot, rel=1e-12)  # every patch here is symmetric
        # the floor (from (0, 0) to (1, 0), water above): a sensor at x = 0.5 lies between two
        _, sensor = _readings(sim, [(0.5, 0.0)], 0.01)
        assert sensor[0] == pytest.approx(field(np.array([[0.5, -0.5 * DX]]))[0], rel=1e-12)
    finally:
        o.p[:] = saved


def test_point_probe_unchanged_without_patch(tank):
    """``probes.patch_m = 0`` (the default) reads the point probes only: no sensor readings."""
    point, sensor = _readings(tank, [(1.0, 0.5)], 0.0)
    assert sensor is None and point[0] == pytest.approx(RHO0 * G * 0.5, abs=1.0)


# ----------------------------------------------------------------------------------- measures
def _gauss(T, A=3.0, T0=2.45, w=0.02):
    return A * np.exp(-((T - T0) / w) ** 2)


def _gauss_integral(lo, hi, A=3.0, T0=2.45, w=0.02):
    return A * w * math.sqrt(math.pi) / 2 * (math.erf((hi - T0) / w) - math.erf((lo - T0) / w))


def test_impulse_of_a_synthetic_impact():
    """The impulse over [2.3, 3.2] of a narrow impact pulse on a slow plateau, sampled at
    uneven steps as a probe sampled every step is: the piecewise-linear integral matches the
    analytic one to the sampling's accuracy, and exactly for the linear part; the time mean
    weights time, not samples."""
    rng = np.random.default_rng(1)
    T = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 4.0, 40000)), [4.0]])
    P = _gauss(T) + 0.2 * T
    exact = _gauss_integral(2.3, 3.2) + 0.1 * (3.2 ** 2 - 2.3 ** 2)
    assert analysis.impulse(T, P, 2.3, 3.2) == pytest.approx(exact, rel=1e-5)
    lin = 0.2 * T + 1.0
    assert analysis.impulse(T, lin, 2.3, 3.2) == pytest.approx(0.1 * (3.2 ** 2 - 2.3 ** 2) + 0.9, rel=1e-12)
    assert analysis.time_mean(T, lin, 3.0, 5.0) == pytest.approx(0.2 * 3.5 + 1.0, rel=1e-12)  # clipped to [3, 4]
    # samples crowded where the series is high do not raise its time mean
    Tc = np.concatenate([np.linspace(0, 1, 11), np.linspace(1.001, 2, 1000)])
    step = np.where(Tc > 1.0, 1.0, 0.0)
    assert analysis.time_mean(Tc, step, 0.0, 2.0) == pytest.approx(0.5, abs=1e-3)
    assert np.mean(step) > 0.95


def test_box_filter_and_sampling():
    """The box filter over 0.01 is exact for a linear series, and turns a spike of base 2b < 0.01
    and height A into its area over the width, A b / 0.01, while the impulse holds; sampling every
    0.01 (as a probe with that interval) keeps the first sample at or after each due time."""
    T = np.linspace(0.0, 1.0, 100001)
    lin = 3.0 * T - 1.0
    inner = (T > 0.01) & (T < 0.99)
    assert np.allclose(analysis.box_filter(T, lin, 0.01)[inner], lin[inner], rtol=0, atol=1e-12)
    A, b = 10.0, 0.002
    spike = np.maximum(0.0, A * (1 - np.abs(T - 0.5) / b))
    f = analysis.box_filter(T, spike, 0.01)
    assert f.max() == pytest.approx(A * b / 0.01, rel=1e-6)
    assert analysis.impulse(T, f, 0.3, 0.7) == pytest.approx(analysis.impulse(T, spike, 0.3, 0.7), rel=1e-9)
    assert analysis.impulse(T, spike, 0.3, 0.7) == pytest.approx(A * b, rel=1e-9)
    steps = np.array([0.0, 0.004, 0.009, 0.0125, 0.019, 0.021, 0.03, 0.031])
    ts, ys = analysis.resample_like_probes(steps, 2 * steps, 0.01)
    assert list(ts) == [0.0, 0.0125, 0.021, 0.03] and np.allclose(ys, 2 * ts)
    assert analysis.window_max(steps, -steps, 0.01, 0.02) == [-0.0125, 0.0125]


# ----------------------------------------------------------------------------------- the file
@pytest.mark.serial
def test_sensors_csv_beside_an_unchanged_pressure_csv(tmp_path):
    """A run with probes.patch_m writes sensors.csv (<name>_sensor_Pa) at the probes' times, its
    comment line stating the patch and the sampling; pressure.csv keeps its columns for its
    readers. In the still tank the sensor on the wall reads the hydrostatic pressure."""
    text = (ROOT / "runs" / "hydrostatic.toml").read_text()
    text += "\n[probes]\ninterval_s = 0.01\npatch_m = 0.05\npoints_m = { w = [1.0, 0.5] }\n"
    path = tmp_path / "tank.toml"
    path.write_text(text)
    out = tmp_path / "out"
    r = run_isph([path, "--out", out, "--end-time", "0.05", "--no-vtk", "--quiet"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = (out / "sensors.csv").read_text().splitlines()
    assert lines[0].startswith("# isph_mpi")
    assert "probes.patch_m = 0.05 m" in lines[1] and "probes.interval_s = 0.01 s" in lines[1]
    assert lines[2] == "time_s,w_sensor_Pa"
    names, rows = analysis.read_series(out / "pressure.csv")
    assert names == ["time_s", "w_Pa"]
    snames, srows = analysis.read_series(out / "sensors.csv")
    assert np.array_equal(srows[:, 0], rows[:, 0]) and len(rows) == 6
    assert srows[0, 1] == 0.0  # before the first step the wall carries no pressure
    assert np.all(np.abs(srows[1:, 1] - RHO0 * G * 0.5) < 0.01 * RHO0 * G * 0.5)
