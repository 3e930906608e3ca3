"""Pressure gradient for the corrector step (docs/method.md §6).

* ``corrected_difference``: ``grad p_i = L_i sum_j V_j (p_j - p_i) grad_i W_ij``,
  ``V_j = m_j / rho_j`` (Bonet & Lok 1999 correction): exact for linear pressure, so the
  free-surface and wall-adjacent particles feel the right hydrostatic force.
* ``symmetric``: ``grad p_i = rho_i sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij``
  (Monaghan 1992): conserves momentum, but is inconsistent where the kernel is truncated.
* ``contact`` (default): the corrected difference plus, on particles at or next to the free
  surface, a short-range contact term

      sum_{j: r_ij < dx} phi(r_ij) V_j max(p_i + p_j, 0) grad_i W_ij,   phi = min(1, (dx - r_ij) / (dx/4))

  that is the symmetric form's pair force for pairs closer than the lattice spacing, zero for
  a lattice at rest, and never attractive (a wall point's extended pressure, or suction where
  negative pressure is allowed, would otherwise pull close pairs together).

Why the contact term. The difference form has no force between two particles at the same
pressure, and free-surface particles all carry the same Dirichlet pressure, so in a splash folding
sheets and falling drops pass into each other; in the Heinrich (1992) case this turned the splash
above the wedge into a cloud of fast particles (dx = 4 cm: mean u^2 above the wedge at 3 s
3.0 m^2/s^2 with the corrected difference, 0.04 with the contact term). The symmetric form removes
the cloud too, but makes a square lattice at rest unstable (a still tank's top rows reached
0.2-1 m/s in 2 s); the contact term acts only below the lattice spacing, where no pair of a
lattice at rest is. Measurements: docs/notes/pressure_gradient.md.

After a wall impact a few particles at the root of the jet leave up the wall faster than the
surge arrived (1 m x 2 m column at 2 cm: 14.8 m/s at 0.70 s for a surge of 7.1 m/s): none of the
variants of the gradient, the PPE or its source measured removes it, and it grows with refinement
as the singular impact velocity of incompressible flow does (Cooker & Peregrine 1995). Measurements:
docs/notes/impact_jet.md; the README's Limitations.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset
from .kinds import FLUID
from .ppe import neumann_dp

GRADIENT_IDS = {"corrected_difference": 0, "symmetric": 1, "contact": 2}


@nb.njit(cache=True)
def pressure_gradient(particles, p, pairs, resp, L, form, contact_rows, dx):
    """Pressure gradient (n_local, 2) in Pa/m at the first ``n_local`` particles (0 for boundary
    particles), from the :class:`~isph_mpi.physics.bundles.Particles` ``particles`` (positions,
    masses, densities, kinds, velocities and normals of owned + halo particles), pressures ``p``
    (n_all,), the :class:`~isph_mpi.physics.bundles.Pairs` ``pairs`` (``f`` = ``(dW/dr)/r``),
    the boundary's :class:`~isph_mpi.physics.bundles.WallResponse` ``resp``, ``L`` (n_local, 2,
    2) the kernel corrections; ``form`` one of :data:`GRADIENT_IDS`.

    ``contact_rows`` (owned, bool) says where the ``contact`` form adds its contact term; ``dx``
    is its range.

    A boundary neighbour ``j`` of fluid particle ``i`` carries the pressure of the Neumann pair
    of :func:`isph_mpi.physics.ppe.neumann_dp`.
    """
    x, m, rho, kind = particles.x, particles.m, particles.rho, particles.kind
    nbr_ptr, nbr_idx, n_local, pf = pairs.ptr, pairs.idx, pairs.n_local, pairs.f
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != FLUID:
            continue  # zero for boundary particles (their rows list fluid neighbours only)
        gx = 0.0
        gy = 0.0
        cx = 0.0
        cy = 0.0
        contact = form == 2 and contact_rows[i]
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            x_ij, y_ij, r2_ij = pair_offset(x, i, x, j)
            if r2_ij == 0.0:  # j = i, or a particle on top of i
                continue
            f = pf[k]
            p_j = p[j]
            if kind[j] != FLUID:
                p_j = p[i] - neumann_dp(i, j, x_ij, y_ij, particles, resp)
            if contact and r2_ij < dx * dx and p[i] + p_j > 0.0:
                cc = min(1.0, 4.0 * (dx - np.sqrt(r2_ij)) / dx) * m[j] / rho[j] * (p[i] + p_j) * f
                cx += cc * x_ij
                cy += cc * y_ij
            if form != 1:
                c = m[j] / rho[j] * (p_j - p[i]) * f
            else:
                c = rho[i] * m[j] * (p[i] / (rho[i] * rho[i]) + p_j / (rho[j] * rho[j])) * f
            gx += c * x_ij
            gy += c * y_ij
        if form != 1:
            out[i, 0] = L[i, 0, 0] * gx + L[i, 0, 1] * gy + cx
            out[i, 1] = L[i, 1, 0] * gx + L[i, 1, 1] * gy + cy
        else:
            out[i, 0] = gx
            out[i, 1] = gy
    return out


@nb.njit(cache=True)
def velocity_gradient(particles, L, pairs):
    """Corrected velocity gradient ``G[i, a, b] = d u_a / d x_b`` (n_local, 2, 2) in 1/s at owned
    particles, ``G_i = (sum_j V_j (u_j - u_i) (x) grad_i W_ij) L_i^T`` with ``V_j = m_j / rho_j``,
    from ``particles`` (:class:`~isph_mpi.physics.bundles.Particles`), the corrections ``L``
    (n_local, 2, 2) and ``pairs`` (:class:`~isph_mpi.physics.bundles.Pairs`)."""
    x, v, m, rho = particles.x, particles.v, particles.m, particles.rho
    nbr_ptr, nbr_idx, n_local, pf = pairs.ptr, pairs.idx, pairs.n_local, pairs.f
    out = np.zeros((n_local, 2, 2))
    for i in range(n_local):
        g00 = 0.0
        g01 = 0.0
        g10 = 0.0
        g11 = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]  # j = i adds nothing: F_ii = 0
            x_ij, y_ij, _ = pair_offset(x, i, x, j)
            f = m[j] / rho[j] * pf[k]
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
