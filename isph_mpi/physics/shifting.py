"""Fickian particle shifting, Lind, Xu, Stansby & Rogers (2012), J. Comput. Phys. 231, eqs. (17)-(23).

    grad C_i = sum_j V_j (1 + R (W_ij / W(dx))^n) grad_i W_ij,   R = 0.2, n = 4
    dr_i     = -D grad C_i,   D = A h |u_i| dt,   A = 2

At and next to the free surface (free-surface particles and fluid particles with a free-surface
neighbour) the component along the outward normal is removed (Lind et al. 2012, eq. 23), so the
surface is not smeared (``solver.shifting_surface = "tangential"``, the default); ``"none"`` leaves
those particles unshifted instead (as DualSPHysics does below its free-surface threshold), which
met two more quick-validation targets but dropped the Buchner plateau from 0.344 to 0.166
(measured 0.687) and let the BP04 run-up overshoot without converging. The shift is capped at
``max_shift`` (a fraction of dx) for robustness.

Never towards a wall: a fluid particle closer than ``dx`` to a boundary particle (nearer the
wall than the lattice's rest distance) loses the part of its shift along that boundary
particle's normal into the wall or slide. Without this rule the tangential shift of a surface
particle in a film on a wall (its colour normal tilted by a few degrees) moved it into the wall,
where nothing pushes it back: 96 % of the 8,285 wall-crossing particle-steps of the Koshizuka &
Oka dam break (a/20, 1.5 s). It needs the collision model (:mod:`isph_mpi.physics.collision`)
to stay stable. Measurements: docs/notes/shifting.md.

Fields are then corrected by a first-order Taylor step, ``u_i += (grad u)_i . dr_i``.
"""
from typing import NamedTuple

import numba as nb
import numpy as np

from .neighbours import nearest_boundary
from .kinds import FLUID


class Shifting(NamedTuple):
    """The shifting's settings (case section ``[solver]``)."""

    coefficient: float  # A of D = A h |u| dt (solver.shifting_coefficient)
    max_shift: float  # the cap on |dr|, in units of dx (solver.shifting_max_fraction)
    shift_surface: bool  # shift near-surface particles tangentially (solver.shifting_surface)


@nb.njit(cache=True)
def shifting_displacement(particles, pairs, grad_c, v, near_surface, normal, h, dx, dt, settings):
    """Shift vectors ``dr`` (n_local, 2) in m of owned fluid particles; zero for walls and slides.

    ``grad_c`` (n_local, 2, 1/m) is the concentration gradient of
    :func:`isph_mpi.physics.density.density_geometry` (its pass over the pairs), ``v`` (n_local,
    2) the owned velocities (m/s), ``near_surface`` (owned, bool)
    :func:`isph_mpi.physics.density.near_free_surface`, ``normal`` (n_local, 2) the outward
    surface normals; ``particles`` (owned + halo at r*: positions, kinds, the boundary
    particles' normals into the fluid) and ``pairs`` as in every pair loop here; ``settings`` a
    :class:`Shifting`: the coefficient ``A``, the cap ``max_shift`` in units of ``dx`` and
    ``shift_surface`` (False leaves the near-surface particles where they are, module
    docstring)."""
    x, kind, wall_normal = particles.x, particles.kind, particles.normal
    nbr_ptr, nbr_idx, n_local = pairs.ptr, pairs.idx, pairs.n_local
    coefficient, max_shift, shift_surface = settings.coefficient, settings.max_shift, settings.shift_surface
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        speed = np.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2)
        d = coefficient * h * speed * dt
        sx = -d * grad_c[i, 0]
        sy = -d * grad_c[i, 1]
        if near_surface[i]:
            if not shift_surface:
                continue
            nx = normal[i, 0]
            ny = normal[i, 1]
            dot = sx * nx + sy * ny
            sx -= dot * nx
            sy -= dot * ny
        # never towards a wall or slide closer than dx (the lattice's rest distance to its first
        # boundary layer): the part of the shift along the nearest boundary particle's normal
        # into the boundary is removed
        jb = nearest_boundary(x[i, 0], x[i, 1], x, kind, nbr_ptr, nbr_idx, i, dx)
        if jb >= 0:
            dot = sx * wall_normal[jb, 0] + sy * wall_normal[jb, 1]
            if dot < 0.0:
                sx -= dot * wall_normal[jb, 0]
                sy -= dot * wall_normal[jb, 1]
        s = np.sqrt(sx * sx + sy * sy)
        cap = max_shift * dx
        if s > cap:
            sx *= cap / s
            sy *= cap / s
        out[i, 0] = sx
        out[i, 1] = sy
    return out

