"""The kinematic wall condition (isph_mpi.physics.no_penetration) on hand-built particles."""
import numpy as np

from isph_mpi.physics.bundles import Pairs, Particles
from isph_mpi.physics.neighbours import build_neighbour_lists
from isph_mpi.physics.no_penetration import remove_wall_approach

DX, DT = 0.01, 1e-3


def _run(fluid_x, fluid_v, fluid_x_old, wall_v=(0.0, 0.0)):
    """Fluid particles above a floor row of boundary particles at y = -dx/2 (normal +y)."""
    wall = np.stack([np.arange(-5, 6) * DX, np.full(11, -0.5 * DX)], axis=1)
    n = len(fluid_x)
    x_all = np.concatenate([np.asarray(fluid_x, float), wall])
    v_all = np.concatenate([np.asarray(fluid_v, float), np.tile(wall_v, (len(wall), 1))])
    kind = np.concatenate([np.zeros(n, np.int8), np.ones(len(wall), np.int8)])
    normal = np.zeros_like(x_all)
    normal[n:, 1] = 1.0
    ptr, idx = build_neighbour_lists(x_all, n, len(x_all), 2.6 * DX)
    x_new, v_new = x_all[:n].copy(), v_all[:n].copy()
    particles = Particles(x_all, v_all, np.ones(len(x_all)), np.ones(len(x_all)), kind, normal)
    pairs = Pairs(ptr, idx, n, np.zeros(len(idx)), np.zeros(len(idx)))
    count = remove_wall_approach(np.asarray(fluid_x_old, float), x_new, v_new, particles, pairs, DX, DT)
    return count, x_new, v_new


def test_approaching_normal_velocity_and_displacement_removed_near_a_wall():
    # particle 0 closer than dx to the floor's particles, moving down and sideways; particle 1 on
    # the lattice (exactly dx from them) and particle 2 farther up: left alone
    x = [[0.0, 0.3 * DX], [0.02, 0.5 * DX], [0.0, 3 * DX]]
    x_old = [[-0.001, 0.3 * DX + 0.002], [0.02, 0.5 * DX + 0.001], [0.0, 3 * DX + 0.001]]
    v = [[1.0, -2.0], [0.0, -1.0], [0.0, -1.0]]
    count, x_new, v_new = _run(x, v, x_old)
    assert count == 1
    assert np.allclose(v_new[0], [1.0, 0.0]) and np.allclose(v_new[1:], v[1:])
    assert np.allclose(x_new[0], [0.0, 0.3 * DX + 0.002])  # the step's approach is undone, the slide kept
    assert np.allclose(x_new[1:], x[1:])


def test_receding_particle_and_moving_wall():
    x = [[0.0, 0.3 * DX]]
    count, _, v_new = _run(x, [[0.5, 1.0]], [[0.0, 0.3 * DX - 0.001]])
    assert count == 0 and np.allclose(v_new, [[0.5, 1.0]])
    # a floor rising at 2 m/s under a particle rising at 1 m/s: relative approach -1 m/s removed,
    # the particle leaves with the floor's normal velocity
    count, _, v_new = _run(x, [[0.0, 1.0]], [[0.0, 0.3 * DX - 0.001]], wall_v=(0.0, 2.0))
    assert count == 1 and np.allclose(v_new, [[0.0, 2.0]])

