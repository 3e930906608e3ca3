"""The linear potential-flow reference (isph_mpi.potential_flow) against exact linear theory:
the standing-wave period, and a slide moving over a flat bed against the modal solution.

It is the independent check that the Zhou & Teng comparison leans on (test_zhou_teng.py), so it
is checked first on problems with exact answers."""
from types import SimpleNamespace

import numpy as np
import pytest

from isph_mpi.case import Wall
from isph_mpi.potential_flow import LinearPotentialFlow, SlideProfile, bottom_height, rk4_step

pytestmark = pytest.mark.serial
G = 9.81


def test_standing_wave_period():
    """First mode of a 1 m tank, 0.35 m deep: T = 2 pi / sqrt(g k tanh(k h)) within 0.3 %."""
    length, depth = 1.0, 0.35
    k = np.pi / length
    period = 2 * np.pi / np.sqrt(G * k * np.tanh(k * depth))
    x = np.linspace(0.0, length, 101)
    model = LinearPotentialFlow(x, np.full_like(x, -depth), n_layers=12)
    dt = 2e-3
    t, eta = model.run(2.2 * period, dt, [0.0], sample_s=dt, eta0=1e-3 * np.cos(k * x))
    e = eta[:, 0]
    peaks = [i for i in range(1, len(e) - 1) if e[i] > e[i - 1] and e[i] >= e[i + 1]]
    # parabola through the samples around each maximum
    times = [t[i] + 0.5 * dt * (e[i - 1] - e[i + 1]) / (e[i - 1] - 2 * e[i] + e[i + 1]) for i in peaks]
    assert len(times) == 2
    assert times[-1] / 2 == pytest.approx(period, rel=3e-3)


def _cosine_slide(depth, x_mid, length=0.4, height=0.02, n=81):
    """A cosine hump of the given height sitting on a flat bed at y = -depth."""
    xi = np.linspace(-length / 2, length / 2, n)
    top = -depth + 0.5 * height * (1 + np.cos(2 * np.pi * xi / length))
    poly = [(x_mid + a, b) for a, b in zip(xi, top)]
    return SimpleNamespace(polygon_m=tuple(poly))


def _modal(profile, kin, depth, length, gauges, t_end, dt, n_modes=400):
    """Exact linear solution in a closed flat tank [0, length] with the bottom
    b = -depth + d(x - X(t)) (d over the slide's position at rest): per cosine mode, e = eta - b/cosh(kh), e' = k tanh(kh) phi,
    phi' = -g (e + b/cosh(kh))."""
    xf = np.linspace(0.0, length, 8001)
    k = np.arange(n_modes) * np.pi / length
    ch = np.cosh(np.minimum(k * depth, 700.0))
    basis = np.cos(np.outer(k, xf))
    weights = np.full(len(xf), xf[1] - xf[0])
    weights[[0, -1]] *= 0.5
    norm = np.where(k == 0, 1.0 / length, 2.0 / length)

    def b_modes(t):
        return norm * (basis @ (weights * profile.thickness(xf - kin(t)[0])))

    e, phi = -b_modes(0.0) / ch, np.zeros(n_modes)
    kt = k * np.tanh(k * depth)

    def rates(e, phi, t):
        return kt * phi, -G * (e + b_modes(t) / ch)

    at_gauges = np.cos(np.outer(k, gauges))
    out = []
    for n in range(int(round(t_end / dt))):
        e, phi = rk4_step(rates, e, phi, n * dt, dt)
        out.append(at_gauges.T @ (e + b_modes((n + 1) * dt) / ch))
    return np.array(out)


def test_slide_over_flat_bed_matches_modal_solution():
    """A 2 cm cosine hump accelerating at 2 m/s2 for 0.5 s, then stopping, in a 2 m tank 0.2 m
    deep: the FE solution (bottom flux on the bed) against the exact modal one, within 1.5 % of
    the peak at gauges over and ahead of the hump; and no net water gained or lost."""
    depth, length, x_mid, accel, t_go = 0.2, 2.0, 0.5, 2.0, 0.5
    walls = (Wall("bed", ((-1.0, -depth), (3.0, -depth))),)
    profile = SlideProfile(_cosine_slide(depth, x_mid), walls)

    def kin(t):
        tau = min(t, t_go)
        return (0.5 * accel * tau * tau, accel * tau if t < t_go else 0.0)

    x = np.linspace(0.0, length, 401)
    model = LinearPotentialFlow(x, bottom_height(walls, x), n_layers=16, slide=(profile, kin, 1.0))
    gauges = [0.5, 1.0, 1.5]
    dt, t_end = 2e-3, 0.8
    t, fe = model.run(t_end, dt, gauges, moving=False, sample_s=dt)
    exact = _modal(profile, kin, depth, length, np.array(gauges), t_end, dt)
    peak = np.max(np.abs(exact))
    assert peak > 2e-3  # a few mm: the hump does make waves
    assert np.max(np.abs(fe[1:] - exact)) < 0.015 * peak
    volume = model.surface_mass @ model.eta
    assert abs(volume) < 1e-9 * (model.surface_mass @ np.abs(model.eta))


def test_incline_through_the_still_water_line():
    """The Zhou & Teng incline written to pass exactly through (0, 0), where the still-water
    level meets it: the column at x = 0 is dry (it used to get a bottom of -inf, count as wet
    and make the factorisation singular); the model starts at the first wet column and runs."""
    from conftest import ROOT
    from isph_mpi.case import parse_case
    from isph_mpi.potential_flow import from_case

    text = (ROOT / "runs" / "zhou_teng_2010_case_a.toml").read_text()
    old = "points_m = [[-0.4, 0.07053], [1.98495, -0.35]"
    assert old in text
    case = parse_case(text.replace(old, "points_m = [[0.0, 0.0], [1.98495, -0.35]"),
                      ROOT / "runs" / "zhou_teng_2010_case_a.toml")
    model = from_case(case, dx_m=0.01, n_layers=6)
    assert 0.0 < model.x[0] < 0.01 and np.all(np.isfinite(model.b0)) and np.all(model.b0 < 0)
    t, eta = model.run(0.05, 1e-3, [g.x_m for g in case.gauges], sample_s=0.01)
    assert np.all(np.isfinite(eta)) and len(t) >= 5


def test_volume_of_a_slide_moving_in_through_an_end_wall():
    """A 2 cm cosine hump, 0.4 m long, half of it beyond the left wall of a 1 m tank 0.2 m deep,
    moves 0.2 m in over 2 s (X = 0.1 (1 - cos(pi t / 2 s))): the water it displaces in the tank,
    (a/2) (X + (l/2 pi) sin(2 pi X/l)) per unit width, 2 cm^2 at the end, must show as the
    integral of eta at every sample, with the mesh moving and with the flux on the fixed bed
    (the water comes in through the bottom flux's end term at the wall; without it the
    integral stays 0). Measured: within 1.7e-6 of the final 2 cm^2 in both modes, bound 4e-6."""
    depth, length, a, ell, t_move = 0.2, 1.0, 0.02, 0.4, 2.0
    walls = (Wall("bed", ((-1.0, -depth), (3.0, -depth))),)
    profile = SlideProfile(_cosine_slide(depth, 0.0, length=ell, height=a, n=801), walls)

    def kin(t):
        tau = min(t, t_move)
        return (0.1 * (1 - np.cos(np.pi * tau / t_move)),
                0.1 * np.pi / t_move * np.sin(np.pi * tau / t_move) if t < t_move else 0.0)

    x = np.linspace(0.0, length, 51)
    model = LinearPotentialFlow(x, bottom_height(walls, x), n_layers=4, slide=(profile, kin, 1.0))
    X = np.array([kin(t)[0] for t in np.arange(0.0, t_move + 1e-9, 0.05)])
    displaced = 0.5 * a * (X + ell / (2 * np.pi) * np.sin(2 * np.pi * X / ell))
    for moving in (True, False):
        t, eta = model.run(t_move, 5e-3, x, moving=moving, sample_s=0.05)
        volume = eta @ model.surface_mass
        err = np.max(np.abs(volume - displaced)) / displaced[-1]
        print(f"moving={moving}: displaced {displaced[-1]:.3e} m2, volume error {err:.2e} of it")
        assert len(t) == len(X) and displaced[-1] == pytest.approx(0.5 * a * ell / 2, rel=1e-12)
        assert err < 4e-6
