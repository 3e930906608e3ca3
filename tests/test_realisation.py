"""Realisations (``--realisation K``): the lattice displaced by a deterministic 1e-6 dx pattern,
the same on any rank count, so that a chaotic figure can be sampled more than once."""
import numpy as np

from helpers import case, gather_by_gid
from isph_mpi.simulation.solver import REALISATION_SCALE, Simulation, realisation_offset


def test_offset_is_a_bounded_pattern_of_each_particle_alone():
    gid = np.arange(10_000, dtype=np.int64)
    d1 = realisation_offset(gid, 1, 1.0)
    assert np.array_equal(realisation_offset(gid, 0, 1.0), np.zeros((len(gid), 2)))
    assert np.all(np.abs(d1) <= 1.0) and abs(float(d1.mean())) < 0.02  # centred
    assert 0.55 < float(d1.std()) < 0.60  # uniform on [-1, 1]: standard deviation 1/sqrt(3) = 0.577
    assert abs(np.corrcoef(d1[:, 0], d1[:, 1])[0, 1]) < 0.05  # the two components independent
    perm = np.random.default_rng(0).permutation(len(gid))
    assert np.array_equal(realisation_offset(gid[perm], 1, 1.0), d1[perm])  # any order, any rank
    assert not np.allclose(realisation_offset(gid, 2, 1.0), d1)
    assert np.array_equal(realisation_offset(gid, 1, 1e-6), 1e-6 * d1)


def test_a_realisation_starts_from_the_displaced_lattice(comm):
    """Start-up on this communicator: the fluid sits at the lattice plus the pattern of its gids
    (scale 1e-6 dx), the walls where they were; the first steps then differ from the
    unperturbed run's, by no more than a perturbation of that size would (dam break, 10 steps)."""
    runs = []
    for k in (0, 1):
        sim = Simulation(case("dambreak", spacing_m=0.0073, realisation=k), comm)
        sim.initialise()
        start = gather_by_gid(comm, sim)
        for _ in range(10):
            sim.step(sim.next_dt())
        runs.append((start, gather_by_gid(comm, sim), sim.dx))
    (a0, a1, dx), (b0, b1, _) = runs
    fluid = a0["kind"] == 0
    assert np.array_equal(a0["gid"], b0["gid"])
    assert np.array_equal(a0["x"][~fluid], b0["x"][~fluid])
    expect = realisation_offset(a0["gid"][fluid], 1, REALISATION_SCALE * dx)
    assert np.allclose(b0["x"][fluid] - a0["x"][fluid], expect, rtol=0, atol=1e-12 * dx)
    assert np.abs(expect).max() > 0.5 * REALISATION_SCALE * dx
    moved = np.abs(b1["x"] - a1["x"]).max()
    assert 0 < moved < 1e-3 * dx, moved
