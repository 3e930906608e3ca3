"""Post-processing measures: the series reader, interpolation, RMS, R^2, crests and leading
waves, the gauge comparison, the timing diagnostic and the Shepard probe (pure numpy/numba),
on synthetic series with answers known by hand or in closed form."""
import math

import numpy as np
import pytest

from isph_mpi.checks.analysis import (best_shift, compare_gauge, first_crest_above, leading_waves, on_times, r_squared,
                               read_series, rms)
from isph_mpi.physics.indicator import shepard_average
from isph_mpi.physics.kernels import CUBIC_SPLINE


def test_best_shift_recovers_a_known_delay():
    t = np.arange(0.0, 2.0, 0.01)
    data = np.exp(-((t - 0.6) / 0.1) ** 2) - 0.5 * np.exp(-((t - 1.0) / 0.15) ** 2)
    t_model = np.arange(0.0, 2.2, 0.003)
    model = np.interp(t_model - 0.075, t, data)  # the same record 0.075 s late
    s, err = best_shift(t, data, t_model, model, (0.0, 1.8))
    assert s == pytest.approx(0.075, abs=0.0026)
    assert err < 0.05 * rms(data)


def test_r_squared_by_hand():
    """measured 1, 2, 3, 4 (mean 2.5, SS_tot = 5), model 1, 2, 3, 5 (SS_res = 1): R^2 = 0.8; a
    sample the model does not cover (NaN) is left out; the record's mean scores 0."""
    d = np.array([1.0, 2.0, 3.0, 4.0])
    assert r_squared([1.0, 2.0, 3.0, 5.0], d) == pytest.approx(0.8, abs=1e-15)
    assert r_squared([1.0, 2.0, 3.0, 5.0, np.nan], [*d, 7.0]) == pytest.approx(0.8, abs=1e-15)
    assert r_squared(np.full(4, 2.5), d) == 0.0
    assert np.isnan(r_squared([1.0, 2.0], [3.0, 3.0]))  # a flat record: undefined
    # compare_gauge scores at the measured times, the model interpolated onto them
    c = compare_gauge(np.arange(4.0), d, np.array([0.0, 2.0, 3.0]), np.array([1.0, 3.0, 5.0]), (0.0, 3.0))
    assert c["r2"] == pytest.approx(0.8, abs=1e-15)


def test_shepard_average_is_exact_for_constant_and_linear_fields_on_a_lattice():
    dx, h = 0.01, 0.013
    g = (np.arange(-10, 11) * dx)
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    kind = np.zeros(len(x), dtype=np.int8)
    values = np.stack([np.full(len(x), 3.5), 2.0 + 5.0 * x[:, 0] - 7.0 * x[:, 1]], axis=1)
    pts = np.array([[0.0, 0.0], [0.03, -0.02], [0.004, 0.007], [1.0, 1.0]])
    out = shepard_average(pts, x, values, kind, h, CUBIC_SPLINE)
    assert np.allclose(out[:3, 0], 3.5, rtol=0, atol=1e-12)
    # at lattice points the weights are symmetric: a linear field comes out exactly
    assert np.allclose(out[:2, 1], 2.0 + 5.0 * pts[:2, 0] - 7.0 * pts[:2, 1], rtol=0, atol=1e-12)
    assert abs(out[2, 1] - (2.0 + 5.0 * 0.004 - 7.0 * 0.007)) < 1e-3  # between points: 3e-4 off
    assert np.all(np.isnan(out[3]))  # no fluid within 2h
    # boundary particles do not count
    kind[:] = 1
    assert np.all(np.isnan(shepard_average(pts[:1], x, values, kind, h, CUBIC_SPLINE)))


def test_read_series(tmp_path):
    """Comment lines (the provenance header) and blank lines are skipped, the first line left is
    the header, a file with one data row still gives a 2-D array."""
    f = tmp_path / "gauges.csv"
    f.write_text("# isph_mpi 0.1.0 abc123\ntime_s,g1_eta_m,g2_eta_m\n0.000000,0.001000,-0.002500\n\n"
                 "0.050000,-0.000125,1e-3\n# a restart appends here\n0.100000,0.0,0.0\n")
    names, data = read_series(f)
    assert names == ["time_s", "g1_eta_m", "g2_eta_m"]
    assert data.shape == (3, 3)
    assert np.array_equal(data, [[0.0, 0.001, -0.0025], [0.05, -0.000125, 0.001], [0.1, 0.0, 0.0]])
    f.write_text("time_s,x\n1.5,2.5\n")
    names, data = read_series(f)
    assert names == ["time_s", "x"] and data.shape == (1, 2) and data[0, 1] == 2.5


def test_on_times_and_rms():
    """Linear interpolation is exact for a linear series, NaN outside the model's range; RMS
    leaves NaN out: of (3, 4) sqrt(12.5), of a sine over whole periods amplitude / sqrt 2."""
    t_model = np.array([0.0, 0.5, 1.0])
    y = on_times(t_model, 2.0 - 3.0 * t_model, np.array([-0.1, 0.0, 0.25, 0.8, 1.0, 1.2]))
    assert np.isnan(y[0]) and np.isnan(y[-1])
    assert np.allclose(y[1:-1], [2.0, 1.25, -0.4, -1.0], rtol=0, atol=1e-15)
    assert rms([3.0, 4.0, np.nan]) == pytest.approx(math.sqrt(12.5), rel=1e-15)
    assert math.isnan(rms([np.nan])) and math.isnan(rms([]))
    t = np.arange(1000) / 1000.0
    assert rms(0.7 * np.sin(2 * np.pi * 3 * t)) == pytest.approx(0.7 / math.sqrt(2), rel=1e-12)


def test_first_crest_above():
    """The first local maximum above the threshold: a 3 mm bump first (below 5 mm), then the 4 cm
    crest at 1.0 s, then a higher one at 2.0 s; None if nothing is above the threshold."""
    t = np.arange(0.0, 3.0001, 0.01)
    eta = 0.003 * np.exp(-((t - 0.4) / 0.05) ** 2) + 0.04 * np.exp(-((t - 1.0) / 0.1) ** 2) \
        + 0.06 * np.exp(-((t - 2.0) / 0.1) ** 2)
    tc, ec = first_crest_above(t, eta, 0.005)
    assert tc == pytest.approx(1.0, abs=1e-9) and ec == pytest.approx(0.04, rel=1e-6)
    assert first_crest_above(t, eta, 0.002)[0] == pytest.approx(0.4, abs=1e-9)
    assert first_crest_above(t, eta, 0.1) == (None, None)


def test_leading_waves():
    """Trough 4 mm at 0.30 s, crest 3 mm at 0.80 s, trough 2 mm at 1.15 s, a higher crest of 5 mm
    at 1.5 s and a 1 mm precursor crest at 0.1 s (below 0.3 of the largest |eta|, 1.5 mm): the
    leading trough and crest are the first ones beyond the level, not the largest nor the
    precursor; NaN samples (a model that has not reached a time) are left out; a record of
    zeros has none. A wave runs from zero crossing to zero crossing: two crests with no
    crossing between them are one wave, whose extreme is the higher crest."""
    t = np.arange(0.0, 2.0001, 0.01)

    def bump(a, t0, s):
        return a * np.exp(-((t - t0) / s) ** 2)

    eta = bump(0.001, 0.1, 0.03) + bump(-0.004, 0.3, 0.08) + bump(0.003, 0.8, 0.1) + bump(-0.002, 1.15, 0.08) \
        + bump(0.005, 1.5, 0.1)
    w = leading_waves(t, eta)
    assert w["trough"][0] == pytest.approx(0.30, abs=1e-9) and w["trough"][1] == pytest.approx(-0.004, rel=1e-3)
    assert w["crest"][0] == pytest.approx(0.80, abs=1e-9) and w["crest"][1] == pytest.approx(0.003, rel=1e-3)
    eta[:5] = np.nan
    assert leading_waves(t, eta) == w
    # with the level below the precursor it is the leading crest
    assert leading_waves(t, eta, fraction=0.1)["crest"][0] == pytest.approx(0.10, abs=1e-9)
    assert leading_waves(t, np.zeros_like(t)) == {"trough": None, "crest": None}
    assert leading_waves(t, np.abs(eta))["trough"] is None
    merged = leading_waves(t, bump(0.003, 0.8, 0.1) + bump(0.005, 1.5, 0.1))["crest"]
    assert merged == pytest.approx((1.5, 0.005), rel=1e-6)


def _pulses(t, shift=0.0):
    """A 4 mm trough at 0.5 s (sigma 0.1 s) and a 3 mm crest at 1.0 s (sigma 0.15 s), delayed by ``shift``."""
    return -4.0 * np.exp(-((t - 0.5 - shift) / 0.1) ** 2) + 3.0 * np.exp(-((t - 1.0 - shift) / 0.15) ** 2)


PULSES = ((-4.0, 0.5, 0.1), (3.0, 1.0, 0.15))


def _overlap(tau):
    """int p(t) p(t - tau) dt of the two pulses in closed form (Gaussian products)."""
    return sum(a * b * math.sqrt(math.pi) * s * r / math.sqrt(s * s + r * r)
               * math.exp(-(ti - tj - tau) ** 2 / (s * s + r * r))
               for a, ti, s in PULSES for b, tj, r in PULSES)


def test_compare_gauge_scaled_model():
    """The model 1.25 times the record: RMS 0.25 RMS(record), R^2 = 1 - 0.0625 sum d^2 / SS_tot,
    both leading waves 25 % too large (the trough -25 %: deeper) on time; the record sampled
    every 0.05 s, the model every 0.01 s on the same instants (no interpolation error). A 2 mm
    crest of the model at -0.06 s, before the window, is no leading wave."""
    td = np.arange(-0.5, 2.5001, 0.05)
    tm = np.arange(-0.1, 2.1001, 0.01)  # beyond the window: a model ending on t_end can miss the last sample
    early = 2.0 * np.exp(-((tm + 0.06) / 0.01) ** 2)  # 5e-16 mm at t = 0
    c = compare_gauge(td, _pulses(td), tm, 1.25 * _pulses(tm) + early, (0.0, 2.0))
    d = _pulses(td[(td > -1e-9) & (td < 2.0 + 1e-9)])
    assert len(d) == 41
    assert c["rms"] == pytest.approx(0.25 * math.sqrt(np.mean(d * d)), rel=1e-12)
    assert c["max_abs_measured"] == np.max(np.abs(d)) == pytest.approx(4.0, rel=2e-5)  # the crest's tail: 4.5e-5 mm
    assert c["rms_over_max"] == pytest.approx(c["rms"] / np.max(np.abs(d)), rel=1e-12)
    assert c["r2"] == pytest.approx(1.0 - 0.0625 * np.sum(d * d) / np.sum((d - d.mean()) ** 2), rel=1e-12)
    tr, cr = c["leading_trough"], c["leading_crest"]
    assert tr["measured"] == pytest.approx((0.5, d.min()), rel=1e-12)
    assert tr["model"] == pytest.approx((0.5, 1.25 * d.min()), rel=1e-12)
    assert cr["measured"] == pytest.approx((1.0, d.max()), rel=1e-12)
    for wave, sign in ((tr, -1.0), (cr, 1.0)):
        assert wave["amplitude_error"] == pytest.approx(sign * 0.25, rel=1e-12)
        assert wave["time_error_s"] == pytest.approx(0.0, abs=1e-12)


def test_compare_gauge_delayed_model():
    """The model the record 0.06 s late: the leading waves 0.06 s late at the same amplitude;
    SS_res = (2 int p^2 - 2 int p(t) p(t - 0.06)) / dt and SS_tot = int p^2 / dt - n mean^2 in
    closed form (the sums over 0.01 s samples of these smooth pulses are their integrals to
    round-off): R^2 = 0.74903 and RMS 0.48080 mm, both matched to 1e-15 (bound 1e-9); the model
    every 2 ms, so on the record's instants; best_shift finds 0.06 s (its step is 5 ms)."""
    dt, tau = 0.01, 0.06
    td = np.arange(-1.0, 3.0001, dt)
    tm = np.arange(-1.0, 3.0001, 0.002)
    c = compare_gauge(td, _pulses(td), tm, _pulses(tm, tau), (-1.0, 3.0))
    n = len(td)
    ss_res = (2 * _overlap(0.0) - 2 * _overlap(tau)) / dt
    mean = sum(a * s * math.sqrt(math.pi) for a, _, s in PULSES) / dt / n
    ss_tot = _overlap(0.0) / dt - n * mean * mean
    assert c["r2"] == pytest.approx(1.0 - ss_res / ss_tot, abs=1e-9)
    assert c["rms"] == pytest.approx(math.sqrt(ss_res / n), rel=1e-9)
    print(f"R^2 {c['r2']:.5f} (closed form {1 - ss_res / ss_tot:.5f}), RMS {c['rms']:.5f} mm "
          f"({math.sqrt(ss_res / n):.5f})")
    for name in ("leading_trough", "leading_crest"):
        assert c[name]["time_error_s"] == pytest.approx(tau, abs=1e-9)
        assert c[name]["amplitude_error"] == pytest.approx(0.0, abs=1e-12)
    s, err = best_shift(td, _pulses(td), tm, _pulses(tm, tau), (-1.0, 3.0))
    assert s == pytest.approx(tau, abs=1e-9) and err < 1e-3
    s, _ = best_shift(td, _pulses(td), tm, _pulses(tm, -0.1), (-1.0, 3.0))
    assert s == pytest.approx(-0.1, abs=1e-9)  # early: a negative shift


def test_running_median_drops_a_spike_and_keeps_gaps():
    from isph_mpi.checks.analysis import running_median

    y = np.array([0.0, 1.0, 2.0, 30.0, 4.0, 5.0, np.nan, 7.0])
    r = running_median(y)
    assert r[3] == 4.0 and r[1] == 1.5 and np.isnan(r[6])  # r[1]: the median of 0, 1, 2, 30
    assert r[7] == 6.0  # the median of 5 and 7 (the NaN skipped)


def test_fluid_area_counts_drops_by_their_own_squares():
    """The fluid area (``wet_points`` on a raster of dx/4, as ``Simulation.fluid_volume``) of a
    20 x 10 block of lattice water is its 200 dx^2; three lone particles and a pair one spacing
    apart beside it add 5 dx^2, which the indicator alone reads as no water (a lone particle
    peaks at c = 0.27, the pair at 0.39)."""
    from isph_mpi.physics.indicator import fluid_indicator, wet_points

    dx = 0.01
    h = 1.3 * dx
    block = np.array([[(i + 0.5) * dx, (j + 0.5) * dx] for i in range(20) for j in range(10)])
    drops = np.array([[0.40, 0.05], [0.45, 0.30], [0.05, 0.40], [0.30, 0.40], [0.31, 0.40]])
    for x, expected in ((block, 200), (np.vstack([block, drops]), 205)):
        m = np.full(len(x), 1000.0 * dx * dx)
        kind = np.zeros(len(x), dtype=np.int8)
        step = 0.25 * dx
        g = np.arange(-0.05, 0.55, step) + 0.5 * step
        pts = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
        wet, drop = wet_points(pts, x, m, kind, len(x), h, "cubic_spline", 1000.0)
        area = wet.sum() * step * step / dx ** 2
        c_only = np.sum(fluid_indicator(pts, x, m, kind, len(x), h, "cubic_spline", 1000.0) >= 0.5) * step * step / dx ** 2
        print(f"{len(x)} particles: area {area:.2f} dx^2 (indicator alone {c_only:.2f}), drops {drop.sum()}")
        assert drop.sum() == expected - 200
        assert abs(area - expected) < 0.01 * expected
        assert abs(c_only - 200) < 0.01 * 200
