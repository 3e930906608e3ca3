"""Rigid slides: prescribed motion, free motion in air, buoyancy in still water."""
import math

import numpy as np
import pytest

from helpers import ROOT
from isph_mpi.model.case import parse_case
from isph_mpi.simulation.slide import SlideMotion
from isph_mpi.simulation.solver import SLIDE, Simulation

G = 9.81


def _case(slide_block, water="box_m = [0.0, 2.0, -1.0, 0.0]", extra="", spacing=0.02, end=0.2):
    text = f"""
[case]
name = "slide_test"
[time]
end_s = {end}
dt_max_s = 0.002
[particles]
spacing_m = {spacing}
[domain]
box_m = [-0.2, 2.2, -1.2, 1.0]
[[walls]]
name = "tank"
points_m = [[0.0, 0.5], [0.0, -1.0], [2.0, -1.0], [2.0, 0.5]]
[[water]]
name = "water"
{water}
[[slides]]
{slide_block}
{extra}
"""
    return parse_case(text, ROOT / "runs" / "inline.toml")


WEDGE = """name = "wedge"
polygon_m = [[0.5, -0.3], [0.9, -0.3], [0.9, -0.7]]
direction = [1.0, -1.0]
density_kg_m3 = 2000.0
stop_distance_m = 0.2
"""


TABLE = "[[0.0, 0.0], [0.1, 0.002], [0.2, 0.01], [0.3, 0.03], [0.4, 0.05]]"


@pytest.mark.parametrize("interp", ["linear", "pchip"])
def test_prescribed_table_is_reproduced(interp):
    c = _case(WEDGE + f'motion = "table"\ntable_s_m = {TABLE}\ntable_interpolation = "{interp}"\n'
              + "stop_deceleration_m_s2 = 0.0\n")
    m = SlideMotion(c.slides[0], (0.0, -G))
    t, s = np.array(c.slides[0].table)
    for tk, sk in zip(t[1:], s[1:]):
        st = m.advance(tk - 0.01, 0.01, (0.0, 0.0))
        assert st.s == pytest.approx(sk, abs=1e-12)
    st = m.advance(0.25, 0.0, (0.0, 0.0))
    if interp == "linear":
        assert st.s == pytest.approx(0.02, abs=1e-12) and st.v == pytest.approx(0.2, rel=1e-12)
    else:
        # monotone cubic: between the neighbouring values, velocity continuous across the knots
        assert 0.01 < st.s < 0.03 and st.v > 0
        for tk in t[1:-1]:
            assert m.advance(tk - 1e-7, 0.0, (0, 0)).v == pytest.approx(m.advance(tk + 1e-7, 0.0, (0, 0)).v, abs=1e-5)
    # after the table: at rest at its last value (no braking asked for)
    st = m.advance(0.5, 0.0, (0.0, 0.0))
    assert st.s == pytest.approx(0.05, abs=1e-12) and st.v == 0.0 and st.stopped


def test_table_end_brakes_to_rest():
    """Past its last time a table slide brakes at stop_deceleration_m_s2 from its last speed."""
    c = _case(WEDGE + f'motion = "table"\ntable_s_m = {TABLE}\nstop_deceleration_m_s2 = 2.0\n')
    m = SlideMotion(c.slides[0], (0.0, -G))
    s1, v1, _ = m._table(0.4)
    st = m.advance(0.4, 0.05, (0.0, 0.0))
    assert st.v == pytest.approx(v1 - 2.0 * 0.05) and st.a == -2.0 and not st.stopped
    st = m.advance(0.4 + v1 / 2.0, 0.01, (0.0, 0.0))
    assert st.v == 0.0 and st.stopped and st.s == pytest.approx(s1 + v1 * v1 / 4.0, rel=1e-12)


@pytest.mark.parametrize("brake", [0.0, 17.0])
def test_quadratic_motion_is_the_analytic_law(brake):
    """motion = "quadratic": s = a t^2/2 up to t_s (Zhou & Teng's a = 2.131 m/s2, t_s = 0.72 s),
    then at rest at once (stop_deceleration_m_s2 = 0) or braking from a t_s at b to rest at
    s(t_s) + (a t_s)^2/(2b), t_s + a t_s/b; no stop_distance_m needed."""
    a, ts = 2.131, 0.72
    block = WEDGE.replace("stop_distance_m = 0.2\n", "") + (f'motion = "quadratic"\nacceleration_m_s2 = {a}\n'
                                                           f'accelerate_until_s = {ts}\nstop_deceleration_m_s2 = {brake}\n')
    c = _case(block)
    assert c.slides[0].stop_distance_m == math.inf
    m = SlideMotion(c.slides[0], (0.0, -G))
    for t in np.linspace(0.0, ts, 37):
        st = m.advance(t, 0.0, (0.0, 0.0))
        assert (st.s, st.v, st.a) == pytest.approx((0.5 * a * t * t, a * t, a), rel=1e-14, abs=1e-15)
        assert not st.stopped
    s_ts, v_ts = 0.5 * a * ts * ts, a * ts
    if brake == 0.0:
        st = m.advance(ts, 1e-3, (0.0, 0.0))
        assert st.s == pytest.approx(s_ts, rel=1e-14) and st.v == 0.0 and st.stopped
        return
    for tau in (0.01, 0.05, 0.09):
        st = m.advance(ts + tau, 0.0, (0.0, 0.0))
        assert st.s == pytest.approx(s_ts + v_ts * tau - 0.5 * brake * tau * tau, rel=1e-14)
        assert st.v == pytest.approx(v_ts - brake * tau, rel=1e-14) and st.a == -brake and not st.stopped
    st = m.advance(ts + v_ts / brake, 1e-6, (0.0, 0.0))
    assert st.s == pytest.approx(s_ts + v_ts ** 2 / (2 * brake), rel=1e-14) and st.v == 0.0 and st.stopped


@pytest.mark.parametrize("interp", ["linear", "pchip"])
def test_stop_time_ends_a_table_motion_at_rest(interp):
    """stop_time_s = 0.6 s after a table ending at 0.4 s: the slide brakes from the table's last
    speed at the deceleration that brings it to rest at 0.6 s, and stays there."""
    t_stop = 0.6
    block = WEDGE.replace("stop_distance_m = 0.2\n", "") + (f'motion = "table"\ntable_s_m = {TABLE}\n'
                                                           f'table_interpolation = "{interp}"\nstop_time_s = {t_stop}\n')
    m = SlideMotion(_case(block).slides[0], (0.0, -G))
    s1, v1, _ = m._table(0.4)
    b = v1 / (t_stop - 0.4)
    ts = np.linspace(0.4, 0.7, 3001)
    s, v, stopped = np.array([[st.s, st.v, st.stopped] for st in (m.advance(t, 0.0, (0, 0)) for t in ts)]).T
    before = ts < t_stop - 1e-9
    assert np.all(v[before] > 0) and not stopped[before].any()
    assert np.allclose(v[before], v1 - b * (ts[before] - 0.4), rtol=0, atol=1e-12)
    assert np.all(v[~before] == 0.0) and stopped[~before].all()  # at rest from the stop time on
    assert np.allclose(s[~before], s1 + 0.5 * v1 * (t_stop - 0.4), rtol=1e-12)
    assert np.all(np.diff(s) >= -1e-15)


def test_stop_time_ends_an_lncosh_motion_at_rest():
    """With stop_time_s, the ln cosh slide starts braking at stop_deceleration_m_s2 when it must
    to be at rest at that time."""
    block = WEDGE.replace("stop_distance_m = 0.2\n", "") + ('motion = "lncosh"\nterminal_velocity_m_s = 1.1\n'
                                                           'stop_deceleration_m_s2 = 10.0\nstop_time_s = 0.8\n')
    m = SlideMotion(_case(block).slides[0], (0.0, -G))
    tb, b = m._braking()
    assert b == 10.0 and tb + m._lncosh(tb)[1] / b == pytest.approx(0.8, abs=1e-12)
    assert m.advance(0.8 - 1e-3, 0.0, (0, 0)).v == pytest.approx(1e-2, rel=1e-6)
    st = m.advance(0.8, 1e-9, (0, 0))
    assert st.v == 0.0 and st.stopped


def test_lncosh_law():
    """The ln cosh motion is the one of a body released from rest under its reduced weight with
    added mass and a quadratic drag that balances the weight at the terminal speed u_t (Watts
    1998): s'' = a0 (1 - s'^2/u_t^2), a0 = g sin(theta) (gamma - 1)/(gamma + C_m). Checked on
    that equation of motion, by finite differences of the slide's positions, not on the formula."""
    c = _case(WEDGE.replace("stop_distance_m = 0.2", "stop_distance_m = 2.0")
              + 'motion = "lncosh"\nterminal_velocity_m_s = 1.5\nadded_mass_coefficient = 1.0\n')
    m = SlideMotion(c.slides[0], (0.0, -G))
    gamma = 2.0  # the wedge's specific gravity in WEDGE
    a0 = G * math.sin(math.pi / 4) * (gamma - 1.0) / (gamma + 1.0)
    assert m.advance(0.0, 0.0, (0.0, 0.0)).s == 0.0
    d = 1e-4
    for t in [0.1, 0.5, 1.0, 1.5]:  # before the braking for the stop at 2 m
        s_m, s_0, s_p = (m.advance(t + e, 0.0, (0.0, 0.0)).s for e in (-d, 0.0, d))
        v = (s_p - s_m) / (2 * d)
        acc = (s_p - 2 * s_0 + s_m) / d ** 2
        assert v == pytest.approx(m.advance(t, 0.0, (0.0, 0.0)).v, rel=1e-6)
        assert acc == pytest.approx(a0 * (1.0 - v ** 2 / 1.5 ** 2), rel=1e-4), t


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_free_slide_in_air_follows_gravity_and_friction(comm, mu):
    """No water touches the wedge: s = g (sin t - mu cos t) t^2 / 2 (velocity Verlet: exact for a
    constant force, whatever the steps)."""
    block = WEDGE.replace("stop_distance_m = 0.2", "stop_distance_m = 0.5") + f'motion = "free"\nfriction_coefficient = {mu}\n'
    c = _case(block, water="box_m = [1.5, 2.0, -1.0, -0.8]")
    sim = Simulation(c, comm)
    sim.initialise()
    from helpers import run_to

    x0 = np.concatenate(comm.allgather(sim.owned.x[sim.owned.kind == SLIDE]))
    run_to(sim, 0.2)
    a = G * (math.sin(math.pi / 4) - mu * math.cos(math.pi / 4))
    st = sim.slides[0].state
    assert st.a == pytest.approx(a, rel=1e-9)
    assert st.v == pytest.approx(a * 0.2, rel=1e-9)
    assert st.s == pytest.approx(0.5 * a * 0.2 ** 2, rel=1e-9)
    x1 = np.concatenate(comm.allgather(sim.owned.x[sim.owned.kind == SLIDE]))
    # the particles moved rigidly by s along the incline
    shift = st.s * np.array([1.0, -1.0]) / math.sqrt(2)
    assert np.allclose(np.sort(x1, axis=0), np.sort(x0 + shift, axis=0), atol=1e-9)


@pytest.mark.parametrize("steps", [(0.01,), (0.004, 0.013, 0.007)])
def test_free_slide_integration_is_second_order(steps):
    """A free slide under a drag F = -(m / tau) v along the incline, the force computed from the
    velocity the slide carried through the last step (as the fluid force comes from the last
    pressure solve): v = v_t (1 - exp(-t/tau)), s = v_t (t - tau (1 - exp(-t/tau))), with
    v_t = g sin(theta) tau. Halving the steps (constant, or cycling through unequal ones) divides
    the error at t = 0.5 s by 3.5 or more (second order; a semi-implicit Euler step divides it
    by 2)."""
    block = WEDGE.replace("stop_distance_m = 0.2", "stop_distance_m = 50.0") + 'motion = "free"\n'
    spec = _case(block).slides[0]
    tau = 0.2
    v_t = G * math.sin(math.pi / 4) * tau

    def error(scale):
        m = SlideMotion(spec, (0.0, -G))
        t, k = 0.0, 0
        while t < 0.5 - 1e-12:
            dt = min(scale * steps[k % len(steps)], 0.5 - t)
            force = -(m.mass / tau) * m.state.v * m.t_hat
            m.advance(t, dt, force)
            t += dt
            k += 1
        st = m.state
        s_exact = v_t * (t - tau * (1.0 - math.exp(-t / tau)))
        return abs(st.s - s_exact), abs(st.v - v_t * (1.0 - math.exp(-t / tau)))

    (es1, ev1), (es2, ev2) = error(1.0), error(0.5)
    print(f"errors in s {es1:.3g} -> {es2:.3g} m, in v {ev1:.3g} -> {ev2:.3g} m/s")
    assert es1 / es2 > 3.5 and ev1 / ev2 > 3.5
    assert es1 < 2e-4  # measured 0.10 mm after 0.3 m of travel at dt = 10 ms


def _buoyancy(comm, t_end):
    block = WEDGE + 'motion = "table"\ntable_s_m = [[0.0, 0.0], [10.0, 0.0]]\n'
    c = _case(block, end=t_end)
    sim = Simulation(c, comm)
    sim.initialise()
    from helpers import run_to

    run_to(sim, t_end)
    fx, fy = sim.slide_force[0]
    return fx, fy, 1000.0 * G * c.slides[0].area_m2


def test_buoyancy_of_a_slide_at_rest(comm):
    """A wedge held at rest (table motion, s = 0) in still water: the fluid force is rho0 g V up.

    The face pressure is extrapolated from the fluid within 2h (first order): measured +0.7 %
    (and 3 N/m sideways) at dx = 2 cm and +0.5 % at dx = 1 cm after 0.02 s, hence 2 % here at
    2 cm."""
    fx, fy, b = _buoyancy(comm, 0.02)
    assert fy == pytest.approx(b, rel=0.02), (fx, fy, b)
    assert abs(fx) < 0.01 * b


def test_buoyancy_stays_after_a_tenth_of_a_second(comm):
    """The still water around the wedge stays still: the same force after 0.1 s (measured
    -0.05 % and 0.5 N/m sideways at dx = 2 cm)."""
    fx, fy, b = _buoyancy(comm, 0.1)
    assert fy == pytest.approx(b, rel=0.01) and abs(fx) < 0.01 * b


def test_lncosh_brakes_to_rest_at_the_stop():
    c = _case(WEDGE.replace("stop_distance_m = 0.2", "stop_distance_m = 0.693")
              + 'motion = "lncosh"\nterminal_velocity_m_s = 1.1\nstop_deceleration_m_s2 = 10.0\n')
    m = SlideMotion(c.slides[0], (0.0, -G))
    ts = np.linspace(0.0, 1.5, 15001)
    s, v = np.array([[m.advance(t, 0.0, (0, 0)).s, m.state.v] for t in ts]).T
    assert s[-1] == pytest.approx(0.693, abs=1e-9) and v[-1] == 0.0
    assert np.all(np.diff(s) >= -1e-12)  # never moves back
    assert np.max(np.abs(np.diff(v))) < 10.0 * 1e-4 * 1.01  # velocity continuous: |dv| <= b dt


def test_push_out_of_polygon():
    """A point inside a body goes to margin outside the nearest face, its velocity into that
    face (relative to the body) removed; points outside are untouched."""
    from isph_mpi.model.geometry import push_out_of_polygon

    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    x = np.array([[0.9, 0.5], [0.5, 0.05], [1.5, 0.5]])
    v = np.array([[-1.0, 0.3], [0.2, -0.5], [-1.0, 0.0]])
    for poly in (square, square[::-1]):  # either orientation
        xn, vn, moved = push_out_of_polygon(x, v, poly, np.array([0.5, 0.0]), 0.1)
        assert moved.tolist() == [True, True, False]
        assert np.allclose(xn[0], [1.1, 0.5]) and np.allclose(vn[0], [0.5, 0.3])  # u_rel.n = -1.5 removed
        assert np.allclose(xn[1], [0.5, -0.1]) and np.allclose(vn[1], [0.2, -0.5])  # moving out already
        assert np.array_equal(xn[2], x[2]) and np.array_equal(vn[2], v[2])


def test_lattice_fill_follows_the_incline():
    """The Zhou & Teng slide (a sampled cosine curve on a 10 deg incline) filled as a lattice:
    every particle inside the slide, rows parallel to the incline at dx, the lowest row dx/2
    above it, the particles dx apart along each row."""
    from conftest import ROOT
    from isph_mpi.model import geometry
    from isph_mpi.model.case import load_case

    c = load_case(ROOT / "runs" / "zhou_teng_2010_case_a.toml")
    sl, dx = c.slides[0], c.spacing_m
    pts, _ = geometry.slide_particles(sl, dx, 3)
    assert len(pts) > 100 and geometry.inside_polygon(pts, sl.polygon_m).all()
    t = np.asarray(sl.direction) / np.linalg.norm(sl.direction)
    assert math.degrees(math.atan2(-t[1], t[0])) == pytest.approx(10.0, abs=1e-3)
    n = np.array([-t[1], t[0]])
    height = pts @ n - np.asarray(sl.polygon_m[0]) @ n  # above the incline line through the slide's base
    rows = np.round(height / dx - 0.5)
    assert np.allclose(height, (rows + 0.5) * dx, atol=5e-6) and rows.min() == 0  # vertices to 1e-5 m
    steps = np.diff(np.sort(pts[rows == 0] @ t))
    assert np.allclose(steps, dx, atol=1e-9)


# the slides of runs/zhou_teng_2010_case_a.toml and runs/heinrich1992.toml by their vertices
ZT_POLYGON = """polygon_m = [[0.42399, -0.07476], [0.42415, -0.07390], [0.43395, -0.07500], [0.44379, -0.07596],
             [0.45364, -0.07679], [0.46352, -0.07750], [0.47341, -0.07812], [0.48332, -0.07866],
             [0.49323, -0.07914], [0.50316, -0.07960], [0.51308, -0.08004], [0.52300, -0.08050],
             [0.53292, -0.08100], [0.54282, -0.08155], [0.55271, -0.08218], [0.56258, -0.08292],
             [0.57243, -0.08377], [0.58226, -0.08476], [0.59206, -0.08589], [0.60184, -0.08718],
             [0.61158, -0.08863], [0.62130, -0.09026], [0.63098, -0.09205], [0.64064, -0.09402],
             [0.65027, -0.09615], [0.65986, -0.09844], [0.66944, -0.10087], [0.67899, -0.10344],
             [0.68851, -0.10613], [0.69803, -0.10892], [0.70752, -0.11178], [0.71701, -0.11471],
             [0.72649, -0.11767], [0.73596, -0.12065], [0.74544, -0.12361], [0.75493, -0.12655],
             [0.76442, -0.12943], [0.77393, -0.13223], [0.78345, -0.13494], [0.79300, -0.13753],
             [0.80257, -0.14000], [0.81216, -0.14232], [0.81201, -0.14318]]
direction = [0.98481, -0.17365]
"""
HEINRICH_POLYGON = """polygon_m = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]
direction = [1.0, -1.0]
"""


@pytest.mark.parametrize("name,vertices", [("zhou_teng_2010_case_a", ZT_POLYGON), ("heinrich1992", HEINRICH_POLYGON)])
def test_shapes_give_the_particles_of_their_polygons(name, vertices):
    """The truncated-cosine slide of Zhou & Teng and Heinrich's wedge given by their parameters
    (shape = ...) make the polygons the cases listed as vertices (to their 5 decimals), the same
    direction, and the same particles, fluid, walls and slide."""
    import re

    from isph_mpi.model.case import load_case
    from isph_mpi.simulation.solver import generate_particles

    path = ROOT / "runs" / f"{name}.toml"
    text = path.read_text()
    old_text, n = re.subn(r'shape = ".*?\nincline_deg = [^\n]*\n', vertices, text, flags=re.S)
    assert n == 1
    new, old = load_case(path), parse_case(old_text, path)
    a, b = new.slides[0], old.slides[0]
    assert a.shape != "polygon" and b.shape == "polygon"
    assert np.allclose(a.polygon_m, b.polygon_m, rtol=0, atol=6e-6)
    assert np.allclose(np.asarray(a.direction) / np.linalg.norm(a.direction),
                       np.asarray(b.direction) / np.linalg.norm(b.direction), rtol=0, atol=2e-6)
    assert a.area_m2 == pytest.approx(b.area_m2, rel=1e-4)
    xa, ka, _, sa = generate_particles(new)
    xb, kb, _, sb = generate_particles(old)
    assert len(xa) == len(xb) and np.array_equal(ka, kb) and np.array_equal(sa, sb)
    assert np.allclose(xa, xb, rtol=0, atol=1e-5)


def test_push_out_of_walls():
    """A point behind a wall line goes to margin in front of it, its velocity into the wall
    removed; points in front are untouched."""
    from isph_mpi.model.geometry import Wall
    from isph_mpi.model.geometry import push_out_of_walls

    floor = [Wall("floor", ((0.0, 0.0), (2.0, 0.0)), "left")]  # fluid above (left of +x)
    x = np.array([[1.0, -0.01], [1.0, 0.02], [1.5, -0.002]])
    v = np.array([[0.3, -1.0], [0.0, -1.0], [0.0, -1.0]])
    xn, vn, moved = push_out_of_walls(x, v, floor, 0.005, 0.004)
    assert moved.tolist() == [True, False, False]  # the third is behind by less than the depth
    assert np.allclose(xn[0], [1.0, 0.005]) and np.allclose(vn[0], [0.3, 0.0])
    assert np.array_equal(xn[1:], x[1:]) and np.array_equal(vn[1:], v[1:])
