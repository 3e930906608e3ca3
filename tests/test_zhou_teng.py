"""Zhou & Teng (2010) Case A (NTHMP BP11), prescribed measured motion, at dx = 6 mm on the
ranks of the session: the leading trough over the slide (gauge g1) forms as measured.

The run goes to 0.5 s, past the modelled trough (0.38 s at 6 mm). Over 0 <= t <= 0.35 s (the
slide accelerating from rest, up to the measured trough at 0.30-0.35 s): RMS of (model -
measured) at g1 at most 22 % of the measured largest |eta| (11 % measured on 2 ranks), and g2,
not reached yet by the waves, within 1 mm of still water. The trough's depth within 20 % of the
measured one: -4.17 mm against -3.90 mm (+7 %) since the slide's faces extend the fluid's own
tangential pressure gradient (``solver.slide_tangential_gradient = "fluid"``, the case's
setting); with the slide frame's hydrostatic estimate it was -5.76 mm (+48 %), a known defect
this test held as a strict xfail. The full 2 s comparison is postprocess/bp11_compare.py on a
run of runs/zhou_teng_2010_case_a.toml (dx = 4 mm, README).

The same inputs (geometry, measured motion) solved independently by linear potential flow
(isph_mpi.checks.potential_flow, checked against exact linear theory in test_potential_flow.py) give
a trough too deep and late (-5.06 mm at 0.41 s): g1 is held to that reference over the whole
0.5 s too, the deepest point within 0.03 s (0.028 s measured) and the RMS within 20 % of its
largest |eta| (15.5 % measured). The bound was 15 % (14 % measured) while the model shared the
reference's too-deep trough; the model now lies between the reference and the measurement, so
the reference checks that it follows its inputs, not where it departs from them towards the
measurement."""
import numpy as np
import pytest
from mpi4py import MPI

from conftest import DATA
from helpers import case, gauge_series
from isph_mpi.checks.analysis import on_times, rms
from isph_mpi.checks.potential_flow import from_case

W = DATA / "nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide" / "Case_A" / "W080518_05B.dat"
T_END = 0.5
T_RISE = 0.35  # the measured trough is reached by then


@pytest.fixture(scope="module")
def early():
    rows, _ = gauge_series(case("zhou_teng_2010_case_a", spacing_m=0.006, end_s=T_END), MPI.COMM_WORLD, T_END)
    return rows, np.loadtxt(W)


@pytest.fixture(scope="module")
def potential_flow():
    """Gauge series of the linear potential-flow reference (moving bottom), computed on rank 0."""
    comm = MPI.COMM_WORLD
    res = None
    if comm.Get_rank() == 0:
        c = case("zhou_teng_2010_case_a")
        res = from_case(c).run(T_END, 0.002, [g.x_m for g in c.gauges], sample_s=0.01)
    return comm.bcast(res)


def _g1(early):
    g, w = early
    sel = (w[:, 0] >= 0) & (w[:, 0] <= T_END + 1e-9)
    return g, w[sel, 0], w[sel, 1] / 1000.0


def _until(t, t_end):
    return t <= t_end + 1e-9


def test_g1_follows_the_measured_drop_over_the_slide(early):
    g, td, g1 = _g1(early)
    rise = _until(td, T_RISE)
    err = rms(on_times(g[:, 0], g[:, 1], td[rise]) - g1[rise]) / np.max(np.abs(g1[rise]))
    k = np.argmin(g[:, 1])
    print(f"g1 to {T_RISE} s: RMS {100 * err:.0f} % of max |eta|; deepest {1000 * g[k, 1]:.2f} mm at "
          f"{g[k, 0]:.3f} s (measured {1000 * g1.min():.2f} mm)")
    assert err <= 0.22  # measured 11 % (2 ranks)
    assert np.all(np.abs(g[_until(g[:, 0], T_RISE), 2]) < 1e-3)


def test_leading_trough_depth(early):
    g, td, g1 = _g1(early)
    assert g[:, 1].min() == pytest.approx(g1.min(), rel=0.2)  # measured -4.17 against -3.90 mm (2 ranks)


def test_g1_follows_linear_potential_flow(early, potential_flow):
    g, _ = early
    t_ref, eta_ref = potential_flow
    err = rms(on_times(g[:, 0], g[:, 1], t_ref) - eta_ref[:, 0]) / np.max(np.abs(eta_ref[:, 0]))
    k, j = np.argmin(g[:, 1]), np.argmin(eta_ref[:, 0])
    print(f"g1 against linear potential flow to {T_END} s: RMS {100 * err:.0f} %; deepest {1000 * g[k, 1]:.2f} mm "
          f"at {g[k, 0]:.3f} s (potential flow {1000 * eta_ref[j, 0]:.2f} mm at {t_ref[j]:.3f} s)")
    assert err <= 0.20  # measured 15.5 % (2 ranks); see the module docstring
    assert abs(g[k, 0] - t_ref[j]) <= 0.03  # measured 0.028 s (0.382 against 0.410 s)
