"""Pressure gradient for the corrector step.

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
pressure, and free-surface particles all carry the same Dirichlet pressure: in a splash, sheets
that fold and drops that fall back pass into each other, the density source then pushes the
overlap apart within a step or two, and the corrected gradient of the sparse neighbourhood
amplifies it. In the Heinrich (1992) case this turned the splash above the wedge into a cloud
of particles at 1-3 m/s that grew until the end of the run (dx = 2 cm: 36,000 speed-limited
particle-steps, fluid volume -8 % at 3 s; the 20 m flume failed at 4.6 s). The symmetric form
repels such pairs, with a force proportional to p_i + p_j, and removed the cloud (0 speed
limits, volume +0.0 %), but it makes a square lattice at rest unstable (a still tank's top rows
reached 0.2-1 m/s in 2 s). The contact term keeps that repulsion only below the lattice spacing,
where no pair of a lattice at rest is: the still tank is exact again and the splash stays water.
Measured at dx = 4 cm (mean u^2 above the wedge at t = 3 s, m2/s2): corrected difference 3.0,
symmetric 0.04, contact 0.04; tried and withdrawn: the plain difference (no L) 9.9, symmetric
rows only at the free surface or at div r < 1.2, or symmetric pairs of two free-surface
particles (2-10), and the corrected difference without the Taylor velocity correction of the
shifting step (0.4 at 4 cm, spray again at 2 cm).

The jet after a wall impact. On the Koshizuka & Oka dam break (a = 0.146 m, dx = a/40) the
surge reaches the far wall at 2.7 m/s and a free-surface particle about 2 dx from the wall,
at the root of the jet, is driven up the wall to 6-8 m/s within 5 ms: it carries the
Dirichlet surface pressure while its neighbours towards the corner carry 5-6 kPa. The jet then
rises 1.5 m, above the case's 1 m walls. Fastest particle at t = 0.275 s (5 ms after the
impact), with the defaults: 5.5 m/s; with the fixed-time density relaxation
(``density_relaxation = "time_scale"``): 6.7. Tried and withdrawn, each against the latter: only
the normal part of a free-surface particle's fluid gradient (5.3 m/s, but 4,400 particle-steps
behind the wall line by 0.5 s against 0), the symmetric form (6.6), the surface transition ramp
(8.5), no density relaxation (6.2), an artificial viscosity alpha = 0.05 (4.6; the contact
form) or with the corrected difference (4.5); against the defaults: the contact term between
fluid pairs only, without the wall points' extended pressure (5.2), ``surface_pressure =
"zero"`` (5.9), no negative-pressure clamp (5.7). It does not fall with refinement: 6.1 m/s at
a/80 (6.9 13 ms later), 5.7 at a/40 with CFL 0.1. See the README's Limitations.

On the 1 m x 2 m column at dx = 2 cm (the surge arrives at 7.1 m/s; fastest particle 14.8 m/s at
0.70 s, 93-99 particles faster than 2 sqrt(gH) = 8.9 m/s at 0.80 s), also tried and withdrawn:
no first-moment correction of the Laplacian (13.9 m/s), no density relaxation (15.4), an
artificial viscosity alpha = 0.05 (12.7 m/s; still 46-76 particles above 8.9 m/s), no shifting
(worse: noisy before the impact), the Neumann velocity of each wall point averaged over its
fluid neighbours instead of each fluid particle's own (the still tank's bottom row then grows an
odd-even mode to 0.03 m/s in 2 s; capped at the particle's own value, 14.1 m/s), the whole
relative velocity in the Neumann pairs of a tank's corner particles instead of its part along
the bisector (15.1), and a weak compressibility term ``(p - p^n)/(rho0 c^2 dt^2)`` on the
diagonal with c = 44 m/s (Kondo & Koshizuka 2011 style; the pressure then rings, 15.3 m/s).
What the measurements point to instead is the impact itself. A 10 cm slab of water thrown at
2 m/s against a wall without gravity (an exact steady answer: a jet up the wall at the same
2 m/s) gives a steady jet at 1.06 U, but the first particles up the wall reach 2.2 U: the
velocity at the corner where a free surface meets the wall at impact is singular in
incompressible flow (Cooker & Peregrine 1995: logarithmic for a flat face), and from 2 to 1 cm
the fastest particle of the 1 m x 2 m case at 0.70 s rises from 14.8 to 18.5 m/s, by about
(2 U / pi) ln 2 = 3.1-3.7 m/s for the surge's arrival speed U = 7.1-8.4 m/s at the two spacings. PySPH 1.0b2 on the same case at 2 cm gives the same spike: its standard weakly compressible
dam-break scheme (WCSPH, alpha = 0.1, fixed step 0.125 h/c0) 11.5 m/s at 0.70 s and up to 62
particles above 8.9 m/s at 0.80 s; its EDAC scheme 12.7 m/s and 99. Measured again with the
collision model (2 cm, 1 s): the symmetric form 87 particles above 8.9 m/s at 0.80 s (contact:
96), but fluid volume -1.4 % (contact: -0.85 %), and on Buchner (H/30) -3.4 % (-0.4 %) with the
probe's plateau at 0.15 (0.34). Traced step by step with the contact form, the tip particle
arrives at 7.3 m/s and leaves up the wall at 11 m/s three steps (2 ms) later under a corner
pressure of 52 kPa, twice rho0 U^2/2, while the fluid's total energy keeps falling.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset
from .ppe import neumann_dp

GRADIENT_IDS = {"corrected_difference": 0, "symmetric": 1, "contact": 2}


@nb.njit(cache=True)
def pressure_gradient(x, m, rho, p, kind, g_minus_a, u_star, normal, dt, L, nbr_ptr, nbr_idx, n_local, pf,
                      rho0, form, contact_rows, dx, t_resp, own_tangent):
    """Pressure gradient (Pa/m) at the first ``n_local`` particles (0 for boundary particles).

    ``contact_rows`` (owned, bool) says where the ``contact`` form adds its contact term; ``dx``
    is its range; ``t_resp`` (n,) the boundary particles' response times (0: one step) and
    ``own_tangent`` (n,) where they take the fluid's own tangential gradient.

    A boundary neighbour ``j`` of fluid particle ``i`` carries the pressure of the Neumann pair
    of :func:`isph_mpi.physics.ppe.neumann_dp`.
    """
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != 0:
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
            if kind[j] != 0:
                p_j = p[i] - neumann_dp(i, j, x_ij, y_ij, u_star, g_minus_a, normal, rho0, dt, t_resp, own_tangent)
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
def velocity_gradient(x, v, m, rho, L, nbr_ptr, nbr_idx, n_local, pf):
    """Corrected velocity gradient ``G[i, a, b] = d u_a / d x_b`` at owned particles."""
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
