"""The viscous operator (Morris et al. 1997) and the Smagorinsky eddy viscosity on a lattice."""
import numpy as np
import pytest

from isph_mpi.physics.bundles import Pairs, Particles
from isph_mpi.physics.kernels import CUBIC_SPLINE, lattice_kernel_sum
from isph_mpi.physics.neighbours import build_pairs
from isph_mpi.physics.pressure_gradient import velocity_gradient
from isph_mpi.physics.viscosity import eddy_viscosity, viscous_acceleration

DX = 0.01
H = 1.3 * DX
RHO0 = 1000.0


def _lattice(n=15):
    g = (np.arange(n) - n // 2) * DX
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    m = np.full(len(x), RHO0 / lattice_kernel_sum(DX, H, CUBIC_SPLINE))
    kind = np.zeros(len(x), dtype=np.int8)
    ptr, idx, _, _ = build_pairs(x, len(x), len(x), H, CUBIC_SPLINE, 0, np.zeros(len(x), dtype=np.int8))
    centre = int(np.argmin(np.hypot(x[:, 0], x[:, 1])))
    return x, m, kind, ptr, idx, centre


def _pf(x, ptr, idx):
    """The pair kernels of the lists ``ptr, idx`` of :func:`_lattice` (the same search)."""
    p2, i2, _, pf = build_pairs(x, len(x), len(x), H, CUBIC_SPLINE, 0, np.zeros(len(x), dtype=np.int8))
    assert np.array_equal(p2, ptr) and np.array_equal(i2, idx)
    return pf


def _pairs(x, ptr, idx):
    return Pairs(ptr, idx, len(x), np.zeros(len(idx)), _pf(x, ptr, idx))


def _particles(x, v, m, rho, kind):
    return Particles(x, v, m, rho, kind, np.zeros_like(x))


def _eddy(x, v, m, kind, ptr, idx, length):
    n = len(x)
    grad_u = velocity_gradient(_particles(x, v, m, np.full(n, RHO0), kind), np.broadcast_to(np.eye(2), (n, 2, 2)).copy(),
                               _pairs(x, ptr, idx))
    return eddy_viscosity(grad_u, kind, length)


def test_laminar_operator_gives_nu_times_the_laplacian():
    x, m, kind, ptr, idx, i = _lattice()
    v = np.stack([x[:, 1] ** 2, 0.5 * x[:, 0] ** 2], axis=1)  # lap u = (2, 1)
    rho = np.full(len(x), RHO0)
    nu = 1e-3
    a = viscous_acceleration(_particles(x, v, m, rho, kind), _pairs(x, ptr, idx), H, nu, np.zeros(len(x)))
    assert a[i] == pytest.approx([2 * nu, nu], rel=0.03)


def test_eddy_viscosity_of_a_shear_flow_and_its_use_in_the_operator():
    x, m, kind, ptr, idx, i = _lattice()
    gamma = 3.0
    v = np.stack([gamma * x[:, 1], np.zeros(len(x))], axis=1)  # |S| = gamma
    length = 0.12 * DX
    nu_t = _eddy(x, v, m, kind, ptr, idx, length)
    assert nu_t[i] == pytest.approx(length ** 2 * gamma, rel=0.02)  # uncorrected gradient: +1.1 % here
    # a uniform eddy viscosity adds to the laminar one, pair by pair
    q = np.stack([x[:, 1] ** 2, x[:, 0] * x[:, 1]], axis=1)
    rho = np.full(len(x), RHO0)
    a1 = viscous_acceleration(_particles(x, q, m, rho, kind), _pairs(x, ptr, idx), H, 1e-6, np.full(len(x), 4e-6))
    a2 = viscous_acceleration(_particles(x, q, m, rho, kind), _pairs(x, ptr, idx), H, 5e-6, np.zeros(len(x)))
    assert np.allclose(a1, a2, rtol=1e-10, atol=1e-12 * np.max(np.abs(a2)))
    # at rest or in uniform translation there is no eddy viscosity
    still = _eddy(x, np.ones((len(x), 2)), m, kind, ptr, idx, length)
    assert np.max(np.abs(still)) < 1e-12
