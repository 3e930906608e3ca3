"""Laminar viscous acceleration, Morris, Fox & Zhu (1997), J. Comput. Phys. 136, eq. (30).

    (nu lap u)_i = sum_j 4 m_j nu (x_ij . grad_i W_ij) u_ij / ((rho_i + rho_j)(r_ij^2 + eta^2))

with ``u_ij = u_i - u_j``, ``eta = 0.1 h``. Walls take part with their own (rigid) velocity,
which gives a no-slip condition.

Eddy viscosity (``fluid.turbulence = "sps"``): the sub-particle-scale model of Gotoh, Shibahara &
Sakai (2001) and Lo & Shao (2002) in its eddy-viscosity form, ``nu_t,i = (C_s dx)^2 |S_i|`` with
``|S| = sqrt(2 S:S)`` from the SPH velocity gradient; a pair uses
``nu + (nu_t,i + nu_t,j)/2`` in the operator above (a wall has ``nu_t = 0``).
"""
import numba as nb
import numpy as np

from .kernels import dw


@nb.njit(cache=True)
def viscous_acceleration(x, v, m, rho, kind, nbr_ptr, nbr_idx, n_local, h, kernel, nu, nu_t):
    """Viscous acceleration (m/s^2) of the first ``n_local`` particles, zero for non-fluid.
    ``nu_t`` (owned + halo) is the eddy viscosity, zeros for a laminar run."""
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
            nu_ij = nu + 0.5 * (nu_t[i] + nu_t[j])
            f = 4.0 * m[j] * nu_ij * r_ij * dw(r_ij, h, kernel) / ((rho[i] + rho[j]) * (r2_ij + eta2))
            ax += f * (v[i, 0] - v[j, 0])
            ay += f * (v[i, 1] - v[j, 1])
        out[i, 0] = ax
        out[i, 1] = ay
    return out


def eddy_viscosity(grad_u, kind, length):
    """Smagorinsky eddy viscosity ``length^2 |S|`` (m^2/s) of fluid particles from their velocity
    gradients ``grad_u`` (n, 2, 2) (:func:`isph_mpi.physics.pressure_gradient.velocity_gradient`);
    zero for boundary particles."""
    s00 = grad_u[:, 0, 0]
    s11 = grad_u[:, 1, 1]
    s01 = 0.5 * (grad_u[:, 0, 1] + grad_u[:, 1, 0])
    nu_t = length * length * np.sqrt(2.0 * (s00 * s00 + s11 * s11 + 2.0 * s01 * s01))
    return np.where(kind[:len(grad_u)] == 0, nu_t, 0.0)


@nb.njit(cache=True)
def artificial_viscosity(x, v, m, rho, kind, nbr_ptr, nbr_idx, n_local, h, kernel, alpha, c0):
    """Monaghan (1992) artificial viscosity on approaching fluid pairs (m/s^2):

        a_i = -sum_j m_j Pi_ij grad_i W_ij,  Pi_ij = -alpha c0 mu_ij / rho_ij,
        mu_ij = h u_ij . x_ij / (r_ij^2 + 0.01 h^2)  for  u_ij . x_ij < 0 (else Pi_ij = 0)

    with a reference speed ``c0`` (PySPH's SISPH scheme, Muta et al. 2020, uses alpha = 0.05
    and c0 = 10 v_ref). It dissipates only where particles converge (impacts, plunging jets,
    folding sheets) and conserves momentum; walls take part with their own velocity.
    """
    out = np.zeros((n_local, 2))
    eps = 0.01 * h * h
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
            ux = v[i, 0] - v[j, 0]
            uy = v[i, 1] - v[j, 1]
            ux_ij = ux * x_ij + uy * y_ij
            if ux_ij >= 0.0:
                continue
            r2_ij = x_ij * x_ij + y_ij * y_ij
            r_ij = np.sqrt(r2_ij)
            if r_ij == 0.0:
                continue
            mu = h * ux_ij / (r2_ij + eps)
            pi_ij = -alpha * c0 * mu / (0.5 * (rho[i] + rho[j]))
            f = -m[j] * pi_ij * dw(r_ij, h, kernel) / r_ij
            ax += f * x_ij
            ay += f * y_ij
        out[i, 0] = ax
        out[i, 1] = ay
    return out
