"""Pressure gradient for the corrector step.

* ``corrected_difference`` (default): ``grad p_i = L_i sum_j V_j (p_j - p_i) grad_i W_ij``,
  ``V_j = m_j / rho_j`` (Bonet & Lok 1999 correction): exact for linear pressure, so the
  free-surface and wall-adjacent particles feel the right hydrostatic force.
* ``symmetric``: ``grad p_i = rho_i sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij``
  (Monaghan 1992): conserves momentum, but is inconsistent where the kernel is truncated.
"""
import numba as nb
import numpy as np

from .kernels import dw
from .ppe import neumann_dp

GRADIENT_IDS = {"corrected_difference": 0, "symmetric": 1}


@nb.njit(cache=True)
def pressure_gradient(x, m, rho, p, kind, g_minus_a, u_star, normal, dt, L, nbr_ptr, nbr_idx, n_local, h, kernel,
                      rho0, form):
    """Pressure gradient (Pa/m) at the first ``n_local`` particles.

    A boundary neighbour ``j`` of fluid particle ``i`` carries the pressure of the Neumann pair
    of :func:`isph_mpi.physics.ppe.neumann_dp`.
    """
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        gx = 0.0
        gy = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if j == i:
                continue
            x_ij = x[i, 0] - x[j, 0]
            y_ij = x[i, 1] - x[j, 1]
            r_ij = np.sqrt(x_ij * x_ij + y_ij * y_ij)
            if r_ij == 0.0:
                continue
            f = dw(r_ij, h, kernel) / r_ij
            p_j = p[j]
            if kind[j] != 0:
                p_j = p[i] - neumann_dp(i, j, x_ij, y_ij, u_star, g_minus_a, normal, rho0, dt)
            if form == 0:
                c = m[j] / rho[j] * (p_j - p[i]) * f
            else:
                c = rho[i] * m[j] * (p[i] / (rho[i] * rho[i]) + p_j / (rho[j] * rho[j])) * f
            gx += c * x_ij
            gy += c * y_ij
        if form == 0:
            out[i, 0] = L[i, 0, 0] * gx + L[i, 0, 1] * gy
            out[i, 1] = L[i, 1, 0] * gx + L[i, 1, 1] * gy
        else:
            out[i, 0] = gx
            out[i, 1] = gy
    return out


@nb.njit(cache=True)
def velocity_gradient(x, v, m, rho, L, nbr_ptr, nbr_idx, n_local, h, kernel):
    """Corrected velocity gradient ``G[i, a, b] = d u_a / d x_b`` at owned particles."""
    out = np.zeros((n_local, 2, 2))
    for i in range(n_local):
        g00 = 0.0
        g01 = 0.0
        g10 = 0.0
        g11 = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if j == i:
                continue
            x_ij = x[i, 0] - x[j, 0]
            y_ij = x[i, 1] - x[j, 1]
            r_ij = np.sqrt(x_ij * x_ij + y_ij * y_ij)
            if r_ij == 0.0:
                continue
            f = m[j] / rho[j] * dw(r_ij, h, kernel) / r_ij
            du = v[j, 0] - v[i, 0]
            dv = v[j, 1] - v[i, 1]
            g00 += du * f * x_ij
            g01 += du * f * y_ij
            g10 += dv * f * x_ij
            g11 += dv * f * y_ij
        # G = raw . L^T  (grad f = L raw)
        out[i, 0, 0] = g00 * L[i, 0, 0] + g01 * L[i, 0, 1]
        out[i, 0, 1] = g00 * L[i, 1, 0] + g01 * L[i, 1, 1]
        out[i, 1, 0] = g10 * L[i, 0, 0] + g11 * L[i, 0, 1]
        out[i, 1, 1] = g10 * L[i, 1, 0] + g11 * L[i, 1, 1]
    return out
