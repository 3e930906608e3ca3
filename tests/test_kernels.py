"""Kernel normalisation, derivative and gradient consistency (cubic spline and Wendland C2)."""
import math

import numpy as np
import pytest

from isph_mpi.physics.kernels import CUBIC_SPLINE, WENDLAND_C2, dw, lattice_kernel_sum, w

KERNELS = [CUBIC_SPLINE, WENDLAND_C2]


@pytest.mark.parametrize("kernel", KERNELS)
def test_normalisation(kernel):
    h = 0.013
    # integral over the plane in polar coordinates: 2 pi int_0^2h W r dr
    r = np.linspace(0, 2 * h, 20001)
    vals = np.array([w(ri, h, kernel) for ri in r])
    integral = 2 * math.pi * np.trapezoid(vals * r, r)
    assert abs(integral - 1.0) < 1e-6
    assert w(2 * h, h, kernel) == 0.0 and w(2.5 * h, h, kernel) == 0.0


@pytest.mark.parametrize("kernel", KERNELS)
def test_derivative_matches_finite_difference(kernel):
    h = 0.02
    for q in [0.1, 0.5, 0.99, 1.01, 1.5, 1.9]:
        r = q * h
        e = 1e-7 * h
        fd = (w(r + e, h, kernel) - w(r - e, h, kernel)) / (2 * e)
        assert abs(dw(r, h, kernel) - fd) < 1e-5 * abs(fd) + 1e-6


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("h_factor", [1.3, 1.5])
def test_gradient_consistency_on_lattice(kernel, h_factor):
    """sum_j V_j grad_i W_ij (x) (x_j - x_i) = I and sum_j V_j grad_i W_ij = 0 on a full lattice."""
    dx = 0.01
    h = h_factor * dx
    V = 1.0 / lattice_kernel_sum(dx, h, kernel)  # volume per particle giving rho = rho0
    M = np.zeros((2, 2))
    g = np.zeros(2)
    n = 4
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            if i == 0 and j == 0:
                continue
            xji = np.array([i * dx, j * dx])  # x_j - x_i
            r = np.linalg.norm(xji)
            grad = dw(r, h, kernel) * (-xji) / r  # grad_i W_ij, x_ij = -xji
            M += V * np.outer(grad, xji)
            g += V * grad
    assert np.allclose(g, 0.0, atol=1e-10)
    # within 4 %: the Wendland C2 kernel at h/dx <= 1.3 is the least consistent (hence L_i)
    assert np.allclose(M, np.eye(2), atol=0.04)
    # the lattice kernel sum is close to 1/dx^2 (so masses are close to rho0 dx^2)
    assert abs(lattice_kernel_sum(dx, h, kernel) * dx * dx - 1.0) < 0.02
