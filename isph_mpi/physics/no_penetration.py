"""Kinematic no-penetration next to walls and slides (``solver.wall_no_penetration``).

After the corrector, a fluid particle closer than ``dx`` to a boundary particle loses the part of
its velocity, and of its step's displacement, that approaches that boundary along the boundary
particle's normal (relative to the boundary's own motion). This is the kinematic wall condition of
ISPH-DualSPHysics (Chow et al. 2018). The PPE's Neumann pairs impose ``u . n = u_wall . n`` only
in a kernel-weighted mean, so a particle that arrives fast (a dam-break surge hitting the far
wall) can end a step behind the wall line; this condition acts on that particle alone.
Every particle-step it changes is counted (``summary.json``: ``no_penetration_particle_steps``).

Off by default. Stopping the first layer dead makes the next layer arrive at full speed against
it: the deceleration of an impact is concentrated in one particle layer instead of being spread by
the pressure over the impact zone, and the late, plunging flow gets more violent (Lobovsky at H/30:
no crossings, but the jet up the wall leaves the domain at 1.38 s, volume -24 % against -10.4 %).
It is an option for the cases where crossings matter more (a jet that would leave through a
wall). Measurements: docs/notes/boundary.md.
"""
import numba as nb

from .neighbours import nearest_boundary
from .kinds import FLUID


@nb.njit(cache=True)
def remove_wall_approach(x_old, x_new, v_new, particles, pairs, dx, dt):
    """Change ``x_new`` and ``v_new`` of the owned fluid particles in place; return how many.

    ``particles`` (owned + halo) holds the positions and velocities at the new time of the
    boundary particles (walls fixed, slides moved) and their unit normals into the fluid;
    ``pairs`` are the lists of the predicted positions. The nearest boundary particle
    within ``dx`` of the particle's new position decides the normal.
    """
    xb, vb, kind, normal = particles.x, particles.v, particles.kind, particles.normal
    nbr_ptr, nbr_idx, n_local = pairs.ptr, pairs.idx, pairs.n_local
    changed = 0
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        jb = nearest_boundary(x_new[i, 0], x_new[i, 1], xb, kind, nbr_ptr, nbr_idx, i, dx)
        if jb < 0:
            continue
        nx = normal[jb, 0]
        ny = normal[jb, 1]
        un = (v_new[i, 0] - vb[jb, 0]) * nx + (v_new[i, 1] - vb[jb, 1]) * ny
        dn = (x_new[i, 0] - x_old[i, 0] - dt * vb[jb, 0]) * nx + (x_new[i, 1] - x_old[i, 1] - dt * vb[jb, 1]) * ny
        hit = False
        if un < 0.0:
            v_new[i, 0] -= un * nx
            v_new[i, 1] -= un * ny
            hit = True
        if dn < 0.0:
            x_new[i, 0] -= dn * nx
            x_new[i, 1] -= dn * ny
            hit = True
        if hit:
            changed += 1
    return changed
