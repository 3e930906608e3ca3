"""The linear potential-flow reference (isph_mpi.checks.potential_flow) against exact linear theory:
the standing-wave period, and a slide moving over a flat bed against the modal solution; the
moving-bottom mode against the modal solution carried to second order in the slide's
thickness over the depth, at two amplitudes and two grids; the water volume.

It is the independent check that the Zhou & Teng comparison leans on (test_zhou_teng.py), so it
is checked first on problems with exact answers."""
from types import SimpleNamespace

import numpy as np
import pytest

from isph_mpi.model.geometry import Wall
from isph_mpi.checks.potential_flow import LinearPotentialFlow, SlideProfile, bottom_height, rk4_step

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

    kt = k * np.tanh(k * depth)

    def rates(e, phi, t):
        return kt * phi, -G * (e + b_modes(t) / ch)

    return _integrate_modes(rates, b_modes, ch, k, gauges, t_end, dt)


def _integrate_modes(rates, b_modes, ch, k, gauges, t_end, dt):
    """RK4 from rest (e = -b/cosh(kh), phi = 0); eta at the gauges after every step."""
    e, phi = -b_modes(0.0) / ch, np.zeros(len(k))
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
    from isph_mpi.model.case import parse_case
    from isph_mpi.checks.potential_flow import from_case

    text = (ROOT / "runs" / "zhou_teng_2010_case_a.toml").read_text()
    old = "points_m = [[-0.4, 0.07053], [1.98495, -0.35]"
    assert old in text
    case = parse_case(text.replace(old, "points_m = [[0.0, 0.0], [1.98495, -0.35]"),
                      ROOT / "runs" / "zhou_teng_2010_case_a.toml")
    model = from_case(case, dx_m=0.01, n_layers=6)
    assert 0.0 < model.x[0] < 0.01 and np.all(np.isfinite(model.b0)) and np.all(model.b0 < 0)
    t, eta = model.run(0.05, 1e-3, [g.x_m for g in case.gauges], sample_s=0.01)
    assert np.all(np.isfinite(eta)) and len(t) >= 5


# ---------------------------------------------------------------------------------------------
# the moving-bottom mode: the mesh on the instantaneous bottom, the flux on the slide's surface
def _second_order_modal(profile, kin, depth, length, gauges, t_end, dt, n_modes=200, n_x=2001):
    """The flat-tank modal solution of :func:`_modal` with the bottom condition carried from
    the slide's surface y = -depth + d(x - X) to the bed y = -depth to first order in d: the
    kinematic condition phi_y - d_x phi_x = b_t on the surface, Taylor-expanded (phi_yy = -phi_xx),
    is phi_y = b_t + (d phi_x)_x on the bed, phi_x taken from the modal state. This is the
    moving-bottom problem to second order in d/depth (the linear solution is the first).

    Per cosine mode k, with q_k the bed flux's coefficients: eta' = k tanh(kh) P + q_k/cosh(kh),
    P' = -g eta (P the surface potential; e = eta - b_k/cosh(kh) as in :func:`_modal`, then
    e' = k tanh(kh) P + (q_k - b_k')/cosh(kh)); on the bed phi_k = P/cosh(kh) - tanh(kh) q_k/k.
    The cosine coefficient of (d phi_x)_x is (2/L) k int d phi_x sin(kx) dx."""
    xf = np.linspace(0.0, length, n_x)
    k = np.arange(n_modes) * np.pi / length
    ch = np.cosh(np.minimum(k * depth, 700.0))
    kt = k * np.tanh(k * depth)
    th_k = np.tanh(k * depth) / np.where(k == 0, 1.0, k)  # k = 0 only multiplies 0
    cos_b, sin_b = np.cos(np.outer(k, xf)), np.sin(np.outer(k, xf))
    weights = np.full(len(xf), xf[1] - xf[0])
    weights[[0, -1]] *= 0.5
    norm = np.where(k == 0, 1.0 / length, 2.0 / length)

    def b_modes(t):
        return norm * (cos_b @ (weights * profile.thickness(xf - kin(t)[0])))

    def second_order_flux(phi, t):
        s, v = kin(t)
        d = profile.thickness(xf - s)
        db = -v * k * norm * (sin_b @ (weights * d))  # b_k' of b = -depth + d(x - X(t))
        phi_x_bed = -(k * (phi / ch - th_k * db)) @ sin_b
        return norm * k * (sin_b @ (weights * d * phi_x_bed))

    def rates(e, phi, t):
        return kt * phi + second_order_flux(phi, t) / ch, -G * (e + b_modes(t) / ch)

    return _integrate_modes(rates, b_modes, ch, k, gauges, t_end, dt)


HUMP = dict(depth=0.2, length=2.0, x_mid=0.5, accel=2.0, t_go=0.5, gauges=[0.5, 1.0, 1.5], dt=2e-3, t_end=0.8)


def _hump_kin(t):
    tau = min(t, HUMP["t_go"])
    return (0.5 * HUMP["accel"] * tau * tau, HUMP["accel"] * tau if t < HUMP["t_go"] else 0.0)


@pytest.fixture(scope="module")
def moving_hump():
    """The hump of test_slide_over_flat_bed_matches_modal_solution at heights 2 cm and 1 cm
    (d/depth = 0.1 and 0.05): per height the linear and second-order modal solutions, and the FE
    solutions, moving and fixed bottom, on 201 columns x 8 layers (and moving on 101 x 4)."""
    p = HUMP
    walls = (Wall("bed", ((-1.0, -p["depth"]), (3.0, -p["depth"]))),)
    out, linear = {}, None
    for height in (0.02, 0.01):
        profile = SlideProfile(_cosine_slide(p["depth"], p["x_mid"], height=height), walls)
        args = (profile, _hump_kin, p["depth"], p["length"], np.array(p["gauges"]), p["t_end"], p["dt"])
        linear = _modal(*args) if linear is None else 0.5 * linear  # linear in the height
        res = {"linear": linear, "second": _second_order_modal(*args)}
        for nx, layers in ((201, 8), (101, 4)) if height == 0.02 else ((201, 8),):
            x = np.linspace(0.0, p["length"], nx)
            model = LinearPotentialFlow(x, bottom_height(walls, x), n_layers=layers, slide=(profile, _hump_kin, 1.0))
            for moving in (True, False) if nx == 201 else (True,):
                res[(nx, moving)] = model.run(p["t_end"], p["dt"], p["gauges"], moving=moving, sample_s=p["dt"])[1][1:]
                res[(nx, moving, "volume")] = model.surface_mass @ model.eta
        res["peak"] = np.max(np.abs(res["linear"]))
        out[height] = res
    return out


def _err(a, b, peak):
    return float(np.max(np.abs(a - b)) / peak)


def test_moving_bottom_matches_second_order_theory(moving_hump):
    """The moving-bottom FE solution against theory carried to second order in d/depth (the
    bottom condition on the slide's surface, not on the bed): a 2 cm hump in 20 cm of water
    differs from the linear solution by 11 % of the peak, the second-order solution accounts for
    it to 1.3 % (the fixed-bottom FE error against the linear one is 1.0 % on this grid), and the
    moving-minus-fixed FE difference is the second-order correction to 0.75 % of the peak."""
    r = moving_hump[0.02]
    mov, fix, peak = r[(201, True)], r[(201, False)], r["peak"]
    print(f"moving vs linear {_err(mov, r['linear'], peak):.4f}, vs second order {_err(mov, r['second'], peak):.4f}; "
          f"(moving - fixed) vs (second - linear) {_err(mov - fix, r['second'] - r['linear'], peak):.4f}")
    assert _err(mov, r["linear"], peak) > 0.08  # the moving bottom matters at d/depth = 0.1
    assert _err(mov, r["second"], peak) < 0.025
    assert _err(mov - fix, r["second"] - r["linear"], peak) < 0.015
    assert abs(r[(201, True, "volume")]) < 1e-9 * peak * HUMP["length"]


def test_moving_bottom_tends_to_the_linear_solution(moving_hump):
    """Halving the hump (2 cm -> 1 cm): the moving-bottom solution's departure from the linear
    one (moving minus fixed FE solution on one grid), relative to the peak, halves (it is first
    order in d/depth: 11.4 % -> 5.5 %, ratio 2.06), and what is left after the second-order
    correction falls fourfold (third order: 0.74 % -> 0.18 %, ratio 4.1)."""
    big, small = moving_hump[0.02], moving_hump[0.01]

    def first(r):
        return _err(r[(201, True)] - r[(201, False)], 0.0, r["peak"])

    def rest(r):
        return _err(r[(201, True)] - r[(201, False)], r["second"] - r["linear"], r["peak"])

    print(f"departure {first(big):.4f} -> {first(small):.4f}; after second order {rest(big):.4f} -> {rest(small):.4f}")
    assert 1.8 < first(big) / first(small) < 2.3
    assert rest(big) / rest(small) > 3.0
    assert rest(small) < 0.004


def test_moving_bottom_grid_convergence(moving_hump):
    """The moving-bottom FE solution against the second-order modal one at two grids: 101 columns
    x 4 layers 4.1 % of the peak, 201 x 8 1.3 %: the error falls threefold (3.2)."""
    r = moving_hump[0.02]
    coarse, fine = _err(r[(101, True)], r["second"], r["peak"]), _err(r[(201, True)], r["second"], r["peak"])
    print(f"coarse {coarse:.4f}, fine {fine:.4f}, ratio {coarse / fine:.2f}")
    assert coarse < 0.08 and fine < 0.025
    assert coarse / fine > 2.5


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


def test_moving_bottom_uses_the_incline_direction():
    """The slide's displacement is along the incline, s, its horizontal part X = s t_x (from_case
    passes t_x = cos 10 deg for Zhou & Teng): the hump moved by s = X / 0.8 with t_x = 0.8 is the
    hump moved by X with t_x = 1, in the mesh and in the flux, to round-off (measured 1e-15 of
    the peak, bound 1e-10), moving bottom and fixed."""
    p = HUMP
    walls = (Wall("bed", ((-1.0, -p["depth"]), (3.0, -p["depth"]))),)
    profile = SlideProfile(_cosine_slide(p["depth"], p["x_mid"]), walls)
    x = np.linspace(0.0, p["length"], 101)

    def along(t):
        X, V = _hump_kin(t)
        return X / 0.8, V / 0.8

    for moving in (True, False):
        series = [LinearPotentialFlow(x, bottom_height(walls, x), n_layers=4, slide=(profile, kin, t_x))
                  .run(0.4, p["dt"], p["gauges"], moving=moving, sample_s=0.02)[1] for kin, t_x in
                  ((_hump_kin, 1.0), (along, 0.8))]
        peak = np.max(np.abs(series[0]))
        print(f"moving={moving}: peak {peak:.2e}, difference {np.max(np.abs(series[1] - series[0])) / peak:.1e}")
        assert peak > 1e-3 and np.max(np.abs(series[1] - series[0])) < 1e-10 * peak


def test_from_case_zhou_teng_slide():
    """from_case on Zhou & Teng Case A: the incline direction t_x = cos 10 deg; the slide's
    vertical thickness over the incline integrates to the truncated cosine's area (b_m/2)
    (L_m + (L_0/pi) sin(pi L_m/L_0)) = 43.23 cm^2 (its 41-point polygon: 1.6e-4 off, bound
    3e-4); its final displacement is where the table ends plus the stop; a slide whose path
    leaves the straight incline is refused."""
    from conftest import ROOT
    from isph_mpi.model.case import CaseError, load_case, parse_case
    from isph_mpi.checks.potential_flow import from_case

    path = ROOT / "runs" / "zhou_teng_2010_case_a.toml"
    case = load_case(path)
    model = from_case(case, dx_m=0.01, n_layers=4)
    profile, kin, t_x = model.slide
    assert t_x == pytest.approx(np.cos(np.radians(10.0)), rel=1e-12)
    bm, lm, l0 = 0.019, 0.394, 0.457
    area = 0.5 * bm * (lm + l0 / np.pi * np.sin(np.pi * lm / l0))
    print(f"slide area {profile.area:.6e} m2, truncated cosine {area:.6e} m2 ({profile.area / area - 1:+.1e})")
    assert profile.area == pytest.approx(area, rel=3e-4)
    # the table ends at 449.33 mm, 1.12 m/s, then 17 m/s2 to rest: 449.33 mm + v^2 / (2 a)
    s_end, v_end = kin(1e9)
    assert v_end == 0.0 and 0.449 + 0.5 * 1.0 ** 2 / 17.0 < s_end < 0.4494 + 0.5 * 1.2 ** 2 / 17.0
    # a kink in the incline under the slide's path (at x = 1.0 m) is refused
    text = path.read_text()
    old = "points_m = [[-0.4, 0.07053], [1.98495, -0.35]"
    assert old in text
    kinked = parse_case(text.replace(old, "points_m = [[-0.4, 0.07053], [1.0, -0.17633], [1.98495, -0.30]"), path)
    with pytest.raises(CaseError, match="straight incline"):
        from_case(kinked, dx_m=0.01, n_layers=4)
