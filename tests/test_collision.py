"""The collision model (isph_mpi.physics.collision) and the wall rule of shifting
(isph_mpi.physics.shifting) on hand-built particles."""
import numpy as np

from isph_mpi.physics.bundles import Pairs, Particles
from isph_mpi.physics.collision import collision_velocity_change
from isph_mpi.physics.neighbours import build_neighbour_lists
from isph_mpi.physics.shifting import Shifting, shifting_displacement

DX = 0.01
RC = 0.85 * DX


def _pairs(ptr, idx, n):
    """The lists as pairs (these passes read no kernel values)."""
    return Pairs(ptr, idx, n, np.zeros(len(idx)), np.zeros(len(idx)))


def _collide(x, v, kind, normal=None, e=0.2):
    x, v = np.asarray(x, float), np.asarray(v, float)
    kind = np.asarray(kind, np.int8)
    normal = np.zeros_like(x) if normal is None else np.asarray(normal, float)
    n = len(x)
    ptr, idx = build_neighbour_lists(x, n, n, 2.6 * DX)
    m = np.ones(n)
    return collision_velocity_change(Particles(x, v, m, m, kind, normal), _pairs(ptr, idx, n), RC, e)


def test_head_on_pair_keeps_momentum_and_separates_at_e_times_its_approach():
    x = [[0.0, 0.0], [0.6 * DX, 0.0]]
    v = [[1.0, 0.3], [-1.0, 0.3]]  # approaching at 2 m/s, a common sideways drift
    dv, n = _collide(x, v, [0, 0], e=0.2)
    u = np.asarray(v) + dv
    assert n == 2
    np.testing.assert_allclose(u.sum(axis=0), np.sum(v, axis=0), atol=1e-14)  # momentum
    np.testing.assert_allclose(u[1, 0] - u[0, 0], 0.2 * 2.0, rtol=1e-12)  # separating at e * 2 m/s
    np.testing.assert_allclose(u[:, 1], 0.3, atol=1e-14)  # the tangential part is untouched
    ke0, ke1 = 0.5 * np.sum(np.asarray(v) ** 2), 0.5 * np.sum(u ** 2)
    assert ke1 < ke0  # dissipative: (1 - e^2) of the relative normal energy is lost
    np.testing.assert_allclose(ke0 - ke1, 0.25 * (1 - 0.2 ** 2) * 2.0 ** 2, rtol=1e-12)


def test_separating_pairs_far_pairs_and_a_lattice_at_rest_are_left_alone():
    # separating, then approaching but farther than r_c, then a lattice at rest (pairs at dx)
    for x, v in (([[0, 0], [0.5 * DX, 0]], [[-1, 0], [1, 0]]),
                 ([[0, 0], [0.9 * DX, 0]], [[1, 0], [-1, 0]])):
        dv, n = _collide(x, v, [0, 0])
        assert n == 0 and not dv.any()
    g = np.stack(np.meshgrid(np.arange(5) * DX, np.arange(5) * DX), -1).reshape(-1, 2)
    dv, n = _collide(g, np.zeros_like(g), np.zeros(len(g)))
    assert n == 0 and not dv.any()


def test_a_wall_acts_along_its_normal_only_and_once():
    # a floor of boundary particles at y = -dx/2 (normal +y); a fluid particle 0.3 dx above the
    # wall line, falling at 1 m/s and sliding at 2 m/s: it bounces at e, keeps its slide
    wall = np.stack([np.arange(-4, 5) * DX, np.full(9, -0.5 * DX)], axis=1)
    x = np.concatenate([[[0.1 * DX, 0.3 * DX]], wall])
    v = np.zeros_like(x)
    v[0] = [2.0, -1.0]
    kind = np.r_[0, np.ones(len(wall))]
    normal = np.zeros_like(x)
    normal[1:, 1] = 1.0
    dv, n = _collide(x, v, kind, normal, e=0.2)
    assert n == 1
    np.testing.assert_allclose(v[0] + dv[0], [2.0, 0.2], atol=1e-14)
    v[0] = [2.0, 0.5]  # moving away from the wall: nothing
    dv, n = _collide(x, v, kind, normal)
    assert n == 0


def test_shifting_never_moves_fluid_towards_a_near_wall():
    """A fluid particle 0.2 dx above the wall line (closer than dx to the floor's first layer)
    whose concentration gradient points away from the floor and sideways would be shifted down
    and along; it keeps only the part along the floor. One on the lattice (dx from the layer)
    keeps its whole shift."""
    wall = np.stack([np.arange(-4, 5) * DX, np.full(9, -0.5 * DX)], axis=1)
    fluid = np.array([[0.0, 0.2 * DX], [0.05, 0.5 * DX]])
    x = np.concatenate([fluid, wall])
    n_all, n = len(x), 2
    kind = np.r_[0, 0, np.ones(len(wall))].astype(np.int8)
    wall_normal = np.zeros_like(x)
    wall_normal[2:, 1] = 1.0
    ptr, idx = build_neighbour_lists(x, n, n_all, 2.6 * DX)
    grad_c = np.array([[-10.0, 10.0], [-10.0, 10.0]])  # dr = -D grad C: down (into the floor) and +x
    v = np.array([[1.0, 0.0], [1.0, 0.0]])
    h, dt = 1.3 * DX, 1e-3
    pr = Particles(x, np.zeros_like(x), np.ones(n_all), np.ones(n_all), kind, wall_normal)
    dr = shifting_displacement(pr, _pairs(ptr, idx, n), grad_c, v, np.zeros(n, bool), np.zeros((n, 2)), h, DX, dt,
                               Shifting(2.0, 1.0, True))
    d = 2.0 * h * 1.0 * dt * 10.0
    np.testing.assert_allclose(dr[0], [d, 0.0], rtol=1e-12)  # the part into the floor removed
    np.testing.assert_allclose(dr[1], [d, -d], rtol=1e-12)  # at the lattice's rest distance: all of it


def test_shifting_at_the_surface_tangential_or_none():
    """Next to the free surface (outward normal +y) a shift ``dr = -D grad C`` of (+d, +d) keeps
    only its tangential part (+d, 0) with ``solver.shifting_surface = "tangential"`` and none of
    it with ``"none"``; an interior particle keeps all of it either way."""
    x = np.array([[0.0, 0.0], [1.0, 0.0]])  # far apart: no boundary near either
    kind = np.zeros(2, np.int8)
    near = np.array([True, False])
    normal = np.array([[0.0, 1.0], [0.0, 1.0]])
    ptr, idx = build_neighbour_lists(x, 2, 2, 2.6 * DX)
    grad_c = np.array([[-10.0, -10.0], [-10.0, -10.0]])
    v = np.array([[1.0, 0.0], [1.0, 0.0]])
    h, dt = 1.3 * DX, 1e-3
    d = 2.0 * h * 1.0 * dt * 10.0
    for surface, expected in ((True, [d, 0.0]), (False, [0.0, 0.0])):
        pr = Particles(x, np.zeros_like(x), np.ones(2), np.ones(2), kind, np.zeros_like(x))
        dr = shifting_displacement(pr, _pairs(ptr, idx, 2), grad_c, v, near, normal, h, DX, dt,
                                   Shifting(2.0, 1.0, surface))
        np.testing.assert_allclose(dr[0], expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(dr[1], [d, d], rtol=1e-12)
