"""Fickian particle shifting, Lind, Xu, Stansby & Rogers (2012), J. Comput. Phys. 231, eqs. (17)-(23).

    grad C_i = sum_j V_j (1 + R (W_ij / W(dx))^n) grad_i W_ij,   R = 0.2, n = 4
    dr_i     = -D grad C_i,   D = A h |u_i| dt,   A = 2

At and next to the free surface (free-surface particles and fluid particles with a free-surface
neighbour) the component along the outward normal is removed (Lind et al. 2012, eq. 23), so the
surface is not smeared. The shift is capped at ``max_shift`` (a fraction of dx) for robustness.
Fields are then corrected by a first-order Taylor step, ``u_i += (grad u)_i . dr_i``.
"""
import numba as nb
import numpy as np


@nb.njit(cache=True)
def shifting_displacement(grad_c, v, kind, near_surface, normal, n_local, h, dx, dt, coefficient, max_shift):
    """Shift vectors (m) of owned fluid particles; zero for walls and slides. ``grad_c`` is the
    concentration gradient of :func:`isph_mpi.physics.density.density_geometry` (its pass over
    the pairs), ``near_surface`` (owned, bool) :func:`isph_mpi.physics.density.near_free_surface`."""
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != 0:
            continue
        speed = np.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2)
        d = coefficient * h * speed * dt
        sx = -d * grad_c[i, 0]
        sy = -d * grad_c[i, 1]
        if near_surface[i]:
            nx = normal[i, 0]
            ny = normal[i, 1]
            dot = sx * nx + sy * ny
            sx -= dot * nx
            sy -= dot * ny
        s = np.sqrt(sx * sx + sy * sy)
        cap = max_shift * dx
        if s > cap:
            sx *= cap / s
            sy *= cap / s
        out[i, 0] = sx
        out[i, 1] = sy
    return out

