"""Laminar viscous acceleration, Morris, Fox & Zhu (1997), J. Comput. Phys. 136, eq. (30).

    (nu lap u)_i = sum_j 4 m_j nu (x_ij . grad_i W_ij) u_ij / ((rho_i + rho_j)(r_ij^2 + eta^2))

with ``u_ij = u_i - u_j``, ``eta = 0.1 h``. Walls take part with their own (rigid) velocity,
which gives a no-slip condition.
"""
import numba as nb
import numpy as np

from .kernels import dw


@nb.njit(cache=True)
def viscous_acceleration(x, v, m, rho, kind, nbr_ptr, nbr_idx, n_local, h, kernel, nu):
    """Viscous acceleration (m/s^2) of the first ``n_local`` particles, zero for non-fluid."""
    out = np.zeros((n_local, 2))
    eta2 = (0.1 * h) ** 2
    for i in range(n_local):
        if kind[i] != 0:
            continue
        ax = 0.0
        ay = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if j == i:
                continue
            x_ij = x[i, 0] - x[j, 0]
            y_ij = x[i, 1] - x[j, 1]
            r2_ij = x_ij * x_ij + y_ij * y_ij
            r_ij = np.sqrt(r2_ij)
            # x_ij . grad_i W_ij = r dW/dr
            f = 4.0 * m[j] * nu * r_ij * dw(r_ij, h, kernel) / ((rho[i] + rho[j]) * (r2_ij + eta2))
            ax += f * (v[i, 0] - v[j, 0])
            ay += f * (v[i, 1] - v[j, 1])
        out[i, 0] = ax
        out[i, 1] = ay
    return out
