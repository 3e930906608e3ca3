"""Kinematic no-penetration next to walls and slides (``solver.wall_no_penetration``).

After the corrector, a fluid particle closer than ``dx`` to a boundary particle loses the part of
its velocity, and of its step's displacement, that approaches that boundary along the boundary
particle's normal (relative to the boundary's own motion). This is the kinematic wall condition of
ISPH-DualSPHysics (Chow et al. 2018). The PPE's Neumann pairs impose ``u . n = u_wall . n`` only
in a kernel-weighted mean, so a particle that arrives fast (a dam-break surge hitting the far
wall) can end a step behind the wall line; this condition acts on that particle alone.
Every particle-step it changes is counted (``summary.json``: ``no_penetration_particle_steps``).

Off by default: measured against the defaults, no safety valve, 2 ranks (wall crossings,
fluid volume change at the end, fluid particle-steps faster than 2 sqrt(gH)):

* Koshizuka & Oka, a/20, to 1.5 s: 0 crossings (default: 305, and a particle through the far
  wall stopped the run at 0.95 s); it reaches 1.5 s; volume -7.2 % (-8.8 % at 0.95 s).
* 1 m x 2 m column, 2 cm, to 1 s: 0 crossings (70); fastest particle 13.2 m/s (15.2), 93
  particles above 8.9 m/s at 0.80 s (94); volume -1.9 % (-1.2 %).
* Buchner, H/30: 0 crossings (239); first-impact plateau unchanged (0.22 against 0.20); volume
  -10.2 % (-5.9 %) and five times the fast particle-steps after the plunging wave (14,269
  against 2,310).
* Lobovsky, H/30: 0 crossings (673), but the jet up the wall leaves the domain at 1.38 s
  (t sqrt(g/H) = 7.9), volume -24 % (-10.4 %).
* Heinrich, 2 cm, 3 s: 345 crossings (1,721), crests within 0.2 mm, volume +0.14 % (-0.07 %),
  largest run-up 9.3 cm (12.0); the still tank: 5,983 particle-steps changed (1.2 %), where it
  should change none.
* Tried and withdrawn: the velocity alone (not the displacement): Lobovsky volume -6.3 % but
  1,001 crossings, Buchner -10.6 % and 1,476; the displacement only within dx/2 (the wall line):
  Lobovsky 292 crossings, volume -8.3 %.

Stopping the first layer dead makes the next layer arrive at full speed against it: the
deceleration of an impact is concentrated in one particle layer instead of being spread by the
pressure over the impact zone, and the late, plunging flow gets more violent. It is kept as an
option for the cases where crossings matter more (a jet that would leave through a wall).
"""
import numba as nb

from .neighbours import nearest_boundary


@nb.njit(cache=True)
def remove_wall_approach(x_old, x_new, v_new, xb, vb, kind, normal, nbr_ptr, nbr_idx, n_local, dx, dt):
    """Change ``x_new`` and ``v_new`` of the owned fluid particles in place; return how many.

    ``xb``, ``vb`` (owned + halo) are the positions and velocities at the new time of the
    boundary particles (walls fixed, slides moved), ``normal`` their unit normals into the fluid;
    the neighbour lists are those of the predicted positions. The nearest boundary particle
    within ``dx`` of the particle's new position decides the normal.
    """
    changed = 0
    for i in range(n_local):
        if kind[i] != 0:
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
