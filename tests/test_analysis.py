"""Post-processing measures: the timing diagnostic and the Shepard probe (pure numpy/numba)."""
import numpy as np
import pytest

from isph_mpi.analysis import best_shift, compare_gauge, r_squared, rms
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
