"""Fickian particle shifting, Lind, Xu, Stansby & Rogers (2012), J. Comput. Phys. 231, eqs. (17)-(23).

    grad C_i = sum_j V_j (1 + R (W_ij / W(dx))^n) grad_i W_ij,   R = 0.2, n = 4
    dr_i     = -D grad C_i,   D = A h |u_i| dt,   A = 2

At and next to the free surface (free-surface particles and fluid particles with a free-surface
neighbour) the component along the outward normal is removed (Lind et al. 2012, eq. 23), so the
surface is not smeared. The shift is capped at ``max_shift`` (a fraction of dx) for robustness.

``solver.shifting_surface = "none"`` leaves those particles unshifted instead (as
DualSPHysics does below its free-surface threshold). Measured against the default
``"tangential"`` (``validate --quick``, 2 ranks; the Heinrich and Zhou & Teng rows with the
slides' response time): 33 of 50 targets against 31. It brings the dam-break fronts forward and
the probes' first rise onto the measurement (Buchner impact at T = 2.572 against 2.704,
measured 2.59; Lobovsky p1 first rise 2.451 against 2.493, measured 2.43; the 1 m x 2 m front at
0.25 s 1.624 m against 1.616), the 1 m x 2 m volume to -0.40 % (-0.85 %), the Heinrich
crossings to 560 (1,332) and the BP04 d/10 run-up to 0.317 d (0.230). But the Koshizuka & Oka
and Buchner volumes grow, +0.77 % and +0.67 % (+0.34 %, -0.47 %; the surface opens up), the
Buchner plateau falls to 0.166 (0.344; measured 0.687), the Lobovsky p1 peak rises to 9.3 (5.4;
measured 2.84) and the BP04 run-up overshoots without converging: R/d 0.518 at d/20 and 0.615
at d/30 (0.434 and 0.488; the laboratory 0.547), with the t/T = 20 profile at 16.6 / 15.2 % of
H (18.0 / 13.5 %). So the default stays ``"tangential"``. Tried and not kept: no shift for the
second layer only (the fluid particles with a surface neighbour), the surface particles still
shifted along the surface. On the dam breaks it traded one target for another: the Lobovsky p1
first rise at 2.479 (met) but its volume -0.84 % (-0.01 %); the Buchner impact at 2.753, its
plateau 0.355 and its second peak 0.868 at T = 5.95 (measured 0.88 at 5.83).

Never towards a wall: a fluid particle closer than ``dx`` to a boundary particle (nearer the
wall than the lattice's rest distance) loses the part of its shift along that boundary
particle's normal into the wall or slide. Without this rule the tangential shift of a
free-surface particle in a film on a wall, whose colour normal is tilted by a few degrees, moved
it into the wall by about 0.01 dx a step with no normal velocity at all; nothing in the
projection pushes back a particle that is already behind the wall line, so such particles ran
along inside the wall layers. On the Koshizuka & Oka dam break (a/20, 1.5 s) 96 % of the 8,285
wall-crossing particle-steps were such films, and a particle that rose inside the far wall
stopped the run at 1.35 s. With the rule alone there are no crossings, but the jet that falls
back from the wall then lands on the corner and the run goes unstable at 0.74 s; with the
collision model (:mod:`isph_mpi.physics.collision`) as well it runs to 1.5 s.
Fields are then corrected by a first-order Taylor step, ``u_i += (grad u)_i . dr_i``.
"""
import numba as nb
import numpy as np

from .neighbours import nearest_boundary


@nb.njit(cache=True)
def shifting_displacement(grad_c, v, kind, near_surface, normal, n_local, h, dx, dt, coefficient, max_shift,
                          x, wall_normal, nbr_ptr, nbr_idx, shift_surface):
    """Shift vectors (m) of owned fluid particles; zero for walls and slides. ``grad_c`` is the
    concentration gradient of :func:`isph_mpi.physics.density.density_geometry` (its pass over
    the pairs), ``near_surface`` (owned, bool) :func:`isph_mpi.physics.density.near_free_surface`;
    ``shift_surface`` False leaves the near-surface particles where they are (module docstring)."""
    out = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != 0:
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

