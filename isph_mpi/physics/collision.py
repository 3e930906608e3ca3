"""Inelastic collisions of approaching close pairs (``solver.collision_distance``,
``solver.collision_restitution``; docs/method.md §6b).

A pair of particles closer than ``r_c = solver.collision_distance * dx`` whose distance is
shrinking exchanges the part of its relative normal velocity that a collision with the
coefficient of restitution ``e`` removes (Lee et al. 2011, J. Comput. Phys. 230: the collision
model of MPS codes for violent flow; PolyMPS and Voxar-MPS use ``r_c = 0.85 dx``, ``e = 0.2``, the
defaults here). With ``e_ij`` the unit vector from ``i`` to ``j`` and ``w_n = (u_j - u_i) . e_ij < 0``:

* fluid ``j`` (equal masses): ``u_i += (1 + e) m_j / (m_i + m_j) w_n e_ij`` and ``j`` the opposite,
  which conserves momentum and leaves the pair separating at ``-e w_n``;
* a wall or slide: only the nearest boundary particle ``b`` within ``r_c`` acts, along its normal
  ``n_b`` (the wall is a surface, not a row of spheres): with ``w_n = (u_i - u_b) . n_b < 0``,
  ``u_i -= (1 + e) w_n n_b``. Along the pair direction instead, a film sliding down a beach
  was braked by every boundary particle it passed (Heinrich at 2 cm: run-up 11.1 -> 9.1 cm).

Every pair acts at once, from the velocities before any collision (a Jacobi sweep), so the result
does not depend on the order of the particles nor on the rank count. It removes kinetic energy
of approaching pairs only and never adds any: a dissipative counterpart of the conservative
contact force of the pressure gradient, which can return into a jet the energy of a splash.
Together with the shifting's wall rule (:mod:`isph_mpi.physics.shifting`) it takes the Koshizuka
& Oka dam break (a/20) from 8,285 wall-crossing particle-steps and a stop at 1.35 s to none and
1.5 s. Measurements: docs/notes/collisions.md.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset
from .neighbours import nearest_boundary
from .kinds import FLUID


@nb.njit(cache=True)
def collision_velocity_change(particles, pairs, r_c, restitution):
    """Return ``(dv (n_local, 2), n_changed)``: the velocity change (m/s) of the owned fluid
    particles and how many changed, from ``particles`` (owned + halo: positions, velocities,
    masses, kinds and the boundary particles' unit normals into the fluid) and their ``pairs``;
    ``r_c`` the collision distance (m), ``restitution`` ``e``."""
    x, v, m, kind, normal = particles.x, particles.v, particles.m, particles.kind, particles.normal
    nbr_ptr, nbr_idx, n_local = pairs.ptr, pairs.idx, pairs.n_local
    dv = np.zeros((n_local, 2))
    changed = 0
    rc2 = r_c * r_c
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        hit = False
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if j == i or kind[j] != FLUID:
                continue
            ex, ey, r2 = pair_offset(x, j, x, i)
            if r2 >= rc2 or r2 == 0.0:
                continue
            r = np.sqrt(r2)
            ex /= r
            ey /= r
            wn = (v[j, 0] - v[i, 0]) * ex + (v[j, 1] - v[i, 1]) * ey
            if wn >= 0.0:
                continue
            c = (1.0 + restitution) * m[j] / (m[i] + m[j]) * wn
            dv[i, 0] += c * ex
            dv[i, 1] += c * ey
            hit = True
        jb = nearest_boundary(x[i, 0], x[i, 1], x, kind, nbr_ptr, nbr_idx, i, r_c)
        if jb >= 0:
            nx = normal[jb, 0]
            ny = normal[jb, 1]
            wn = (v[i, 0] - v[jb, 0]) * nx + (v[i, 1] - v[jb, 1]) * ny
            if wn < 0.0:
                dv[i, 0] -= (1.0 + restitution) * wn * nx
                dv[i, 1] -= (1.0 + restitution) * wn * ny
                hit = True
        if hit:
            changed += 1
    return dv, changed
