"""Laminar viscous acceleration, Morris, Fox & Zhu (1997), J. Comput. Phys. 136, eq. (30).

    (nu lap u)_i = sum_j 4 m_j nu (x_ij . grad_i W_ij) u_ij / ((rho_i + rho_j)(r_ij^2 + eta^2))

with ``u_ij = u_i - u_j``, ``eta = 0.1 h``. Walls take part with their own (rigid) velocity,
which gives a no-slip condition.

Eddy viscosity (``fluid.turbulence = "sps"``): the sub-particle-scale model of Gotoh, Shibahara &
Sakai (2001) and Lo & Shao (2002) in its eddy-viscosity form, ``nu_t,i = (C_s dx)^2 |S_i|`` with
``|S| = sqrt(2 S:S)`` from the SPH velocity gradient; a pair uses
``nu + (nu_t,i + nu_t,j)/2`` in the operator above (a wall has ``nu_t = 0``).

The eddy viscosity of a fluid particle next to a wall also acts on its wall pairs, and there it
is the film's friction: on the BP04 beach (d/20) it holds the run-up to R/d 0.434 (laboratory
0.546); with the laminar ``nu`` on wall pairs the largest run-up jumped to 0.91 d in one-sample
excursions of a thin film while the median stayed 0.35-0.38 d. Measurements:
docs/notes/viscosity.md.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset
from .kinds import FLUID



@nb.njit(cache=True)
def viscous_acceleration(particles, pairs, h, nu, nu_t, alpha=0.0, c0=0.0, rho0=1000.0):
    """Viscous acceleration (n_local, 2) in m/s^2 of the first ``n_local`` particles, zero for
    non-fluid, from the positions, velocities, masses and densities of ``particles`` (owned +
    halo, :class:`~isph_mpi.physics.bundles.Particles`) and the pairs' ``f = (dW/dr)/r``
    (:class:`~isph_mpi.physics.bundles.Pairs`); ``nu`` (m^2/s) the
    laminar viscosity, ``nu_t`` (n,) the eddy viscosity, zeros for a laminar run.

    With ``alpha > 0`` the same pair loop adds the artificial viscosity of Monaghan (1992) on
    approaching pairs (``solver.artificial_viscosity``, off by default):

        a_i += -sum_j m_j Pi_ij grad_i W_ij,  Pi_ij = -alpha c0 mu_ij / rho0,
        mu_ij = h u_ij . x_ij / (r_ij^2 + 0.01 h^2)  for  u_ij . x_ij < 0 (else Pi_ij = 0)

    with a reference speed ``c0`` (PySPH's SISPH scheme, Muta et al. 2020, uses alpha = 0.05
    and c0 = 10 v_ref). It dissipates only where particles converge (impacts, plunging jets,
    folding sheets) and conserves momentum; walls take part with their own velocity.
    """
    x, v, m, rho, kind = particles.x, particles.v, particles.m, particles.rho, particles.kind
    nbr_ptr, nbr_idx, n_local, pf = pairs.ptr, pairs.idx, pairs.n_local, pairs.f
    out = np.zeros((n_local, 2))
    eta2 = (0.1 * h) ** 2
    eps_av = 0.01 * h * h
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        ax = 0.0
        ay = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]  # j = i adds nothing: r = 0 and u_ij = 0
            x_ij, y_ij, r2_ij = pair_offset(x, i, x, j)
            f_ij = pf[k]  # (dW/dr) / r
            ux_ij = v[i, 0] - v[j, 0]
            uy_ij = v[i, 1] - v[j, 1]
            # x_ij . grad_i W_ij = r dW/dr
            nu_ij = nu + 0.5 * (nu_t[i] + nu_t[j])
            f = 4.0 * m[j] * nu_ij * r2_ij * f_ij / ((rho[i] + rho[j]) * (r2_ij + eta2))
            ax += f * ux_ij
            ay += f * uy_ij
            u_dot_x = ux_ij * x_ij + uy_ij * y_ij
            if alpha > 0.0 and u_dot_x < 0.0:
                pi_ij = -alpha * c0 * h * u_dot_x / ((r2_ij + eps_av) * rho0)
                fa = -m[j] * pi_ij * f_ij
                ax += fa * x_ij
                ay += fa * y_ij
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
    return np.where(kind[:len(grad_u)] == FLUID, nu_t, 0.0)

