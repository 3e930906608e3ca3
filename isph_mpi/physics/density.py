"""Density summation, free-surface detection and kernel-gradient correction at one set of positions.

* Density (Monaghan 1992): ``rho_i = sum_j m_j W_ij`` over fluid, wall and slide particles, in
  two parts (fluid and boundary neighbours) because the solver takes them at different positions.
* Free surface (Lee et al. 2008, J. Comput. Phys. 227; Lind et al. 2012): the divergence of
  position ``div r_i = -sum_j V_j x_ij . grad_i W_ij`` is about 2 inside a 2-D fluid and drops
  near a free surface; fluid particles with ``div r_i < threshold`` (1.5) are free-surface particles,
  except next to a wall or slide, where a scan cone decides (see :func:`density_geometry`).
* Kernel-gradient correction (Bonet & Lok 1999): ``L_i = (sum_j V_j grad_i W_ij (x) x_ji)^-1`` makes
  ``L_i sum_j V_j (f_j - f_i) grad_i W_ij`` exact for linear ``f``.
* Colour gradient ``grad C_i = sum_j V_j grad_i W_ij`` points into the fluid; ``-grad C/|grad C|``
  is the outward free-surface normal.

Volumes use the reference density, ``V_j = m_j / rho0``, so that one pass gives all of it.
The method: docs/method.md §4; measurements behind the scan cone: docs/notes/free_surface.md.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset
from .kinds import FLUID


# div r below which a fluid particle is a free-surface particle whatever the scan cone says: a
# flat surface's top row reads 1.28 (h = 1.3 dx), a thin sheet or a drop less
DIV_R_SURE = 1.2


@nb.njit(cache=True)
def density_geometry(particles, pairs, rho0, fs_threshold, transition, w_dx):
    """Return ``rho_fluid, div_r, free_surface (int8), L (n,2,2), normal (n,2), weight (n,),
    div_u (n,), grad_u (n,2,2), grad_c (n,2)`` for the owned fluid particles (placeholders for
    boundary particles); ``rho_fluid`` is the part of the density sum over fluid neighbours (the
    wall part is taken at r^n by the caller, see :func:`density_split`).

    ``weight`` is the surface transition of Skillen et al. (2013, Comput. Methods Appl. Mech.
    Eng. 265): 1 inside the water; for a fluid particle that is not free surface, away from
    walls, with ``fs_threshold <= div r < fs_threshold + transition``, the ramp
    ``(1 - cos(pi (div r - fs_threshold) / transition)) / 2``, which the PPE uses to blend the
    row towards the surface pressure (:func:`isph_mpi.physics.ppe.assemble_ppe`), so that a
    particle's pressure does not jump when it crosses the threshold. ``transition = 0``: none.

    ``particles`` (:class:`~isph_mpi.physics.bundles.Particles`, owned + halo at r*) and ``pairs``
    (:class:`~isph_mpi.physics.bundles.Pairs`: the lists with their kernel values and gradient
    factors), as in every pair loop here.

    The same pass gives what the rest of the step needs of the velocity ``v`` (u* at r*) and of
    the arrangement, so that no other pass goes over the pairs again for them:

    * ``div_u``: ``(1/rho0) sum_j m_j (u_j - u_i) . grad_i W_ij`` over fluid ``j`` (Monaghan
      1992), the PPE's divergence source. Wall and slide neighbours are left out: their effect on
      the pressure is imposed by the wall rows of the PPE (a Neumann condition), and counting
      the velocity jump at the wall in the source as well would impose it twice.
    * ``grad_u[i, a, b] = d u_a / d x_b``, kernel-corrected (``L``) over all neighbours: the
      Taylor correction of shifting.
    * ``grad_c``: Lind et al.'s (2012) concentration gradient with its anti-clustering term,
      ``sum_j V_j (1 + 0.2 (W_ij / W(dx))^4) grad_i W_ij`` (``w_dx = W(dx)``), for
      :func:`isph_mpi.physics.shifting.shifting_displacement`.
    """
    x, v, m, kind = particles.x, particles.v, particles.m, particles.kind
    nbr_ptr, nbr_idx, n_local, pw, pf = pairs.ptr, pairs.idx, pairs.n_local, pairs.w, pairs.f
    weight = np.ones(n_local)
    rho = np.empty(n_local)
    div_r = np.empty(n_local)
    fs = np.zeros(n_local, dtype=np.int8)
    L = np.zeros((n_local, 2, 2))
    normal = np.zeros((n_local, 2))
    div_u = np.zeros(n_local)
    grad_u = np.zeros((n_local, 2, 2))
    grad_c = np.zeros((n_local, 2))
    for i in range(n_local):
        if kind[i] != FLUID:
            # a boundary particle: its row lists fluid neighbours only (build_pairs), and no
            # pass reads these values of it
            rho[i] = rho0
            div_r[i] = 2.0
            L[i, 0, 0] = 1.0
            L[i, 1, 1] = 1.0
            continue
        s = 0.0
        d = 0.0
        du_s = 0.0
        g00 = 0.0
        g01 = 0.0
        g10 = 0.0
        g11 = 0.0
        cx = 0.0
        cy = 0.0
        m00 = 0.0
        m01 = 0.0
        m10 = 0.0
        m11 = 0.0
        gx = 0.0
        gy = 0.0
        n_fluid = 0
        n_bound = 0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            x_ij, y_ij, _ = pair_offset(x, i, x, j)
            if kind[j] == FLUID:
                s += m[j] * pw[k]
                n_fluid += 1
            else:
                n_bound += 1
            if j == i:
                continue
            f = m[j] / rho0 * pf[k]  # grad_i W_ij = f/V_j * x_ij
            d -= f * (x_ij * x_ij + y_ij * y_ij)
            u_ji = v[j, 0] - v[i, 0]
            w_ji = v[j, 1] - v[i, 1]
            if kind[j] == FLUID:
                du_s += m[j] * pf[k] * (u_ji * x_ij + w_ji * y_ij)
            g00 += u_ji * f * x_ij
            g01 += u_ji * f * y_ij
            g10 += w_ji * f * x_ij
            g11 += w_ji * f * y_ij
            ratio = pw[k] / w_dx
            fc = m[j] / rho0 * (1.0 + 0.2 * ratio ** 4) * pf[k]
            cx += fc * x_ij
            cy += fc * y_ij
            gx += f * x_ij
            gy += f * y_ij
            # (grad W)_a (x_j - x_i)_b
            m00 -= f * x_ij * x_ij
            m01 -= f * x_ij * y_ij
            m10 -= f * y_ij * x_ij
            m11 -= f * y_ij * y_ij
        rho[i] = s
        div_r[i] = d
        div_u[i] = du_s / rho0
        grad_c[i, 0] = cx
        grad_c[i, 1] = cy
        # the identity where M is near singular (a partial correction from clipped eigenvalues
        # blew up the thin dam-break tongue; docs/notes/free_surface.md)
        det = m00 * m11 - m01 * m10
        if abs(det) > 0.25:
            L[i, 0, 0] = m11 / det
            L[i, 0, 1] = -m01 / det
            L[i, 1, 0] = -m10 / det
            L[i, 1, 1] = m00 / det
        else:
            L[i, 0, 0] = 1.0
            L[i, 1, 1] = 1.0
        # grad u = raw . L^T  (grad f = L raw)
        grad_u[i, 0, 0] = g00 * L[i, 0, 0] + g01 * L[i, 0, 1]
        grad_u[i, 0, 1] = g00 * L[i, 1, 0] + g01 * L[i, 1, 1]
        grad_u[i, 1, 0] = g10 * L[i, 0, 0] + g11 * L[i, 0, 1]
        grad_u[i, 1, 1] = g10 * L[i, 1, 0] + g11 * L[i, 1, 1]
        g = np.sqrt(gx * gx + gy * gy)
        if g > 0.0:
            normal[i, 0] = -gx / g
            normal[i, 1] = -gy / g
        wall_gap = n_bound > 0 and d >= DIV_R_SURE
        if kind[i] == FLUID and (n_fluid < 6 or (d < fs_threshold and not wall_gap)):
            # (spray: a particle with fewer than 5 fluid neighbours is free surface whatever
            # the walls around it say; its PPE row would otherwise have no diagonal)
            fs[i] = 1
        elif kind[i] == FLUID and d < 1.9 and g > 0.0:
            # scan cone (after Marrone et al. 2010, Comput. Methods Appl. Mech. Eng. 199): a
            # particle with no neighbour within 30 deg of its outward normal borders a void,
            # e.g. at the water line on a wall, where wall particles above the water raise div r.
            # Next to a wall or slide the cone decides below the threshold too (``wall_gap``):
            # a gap narrower than the kernel between the water and a wall (behind a moving slide,
            # whose lattice the water must refill) is not a free surface; flagged, it took the
            # atmospheric pressure 10 cm under water (Zhou & Teng g1 trough 42 % too deep, 22 %
            # with the cone; docs/notes/free_surface.md).
            empty = True
            for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
                j = nbr_idx[k]
                if j == i:
                    continue
                x_ji, y_ji, r2_ji = pair_offset(x, j, x, i)
                r = np.sqrt(r2_ji)
                if r > 0.0 and (x_ji * normal[i, 0] + y_ji * normal[i, 1]) > 0.866 * r:
                    empty = False
                    break
            if empty:
                fs[i] = 1
        if kind[i] == FLUID and fs[i] == 0 and n_bound == 0 and transition > 0.0 and d < fs_threshold + transition:
            weight[i] = 0.5 * (1.0 - np.cos(np.pi * max(d - fs_threshold, 0.0) / transition))
    return rho, div_r, fs, L, normal, weight, div_u, grad_u, grad_c


@nb.njit(cache=True)
def density_split(particles, pairs):
    """Fluid and boundary parts of the density sum, ``(sum over fluid j, sum over wall/slide j)``,
    of the fluid particles (0 for boundary particles)."""
    m, kind = particles.m, particles.kind
    nbr_ptr, nbr_idx, n_local, pw = pairs.ptr, pairs.idx, pairs.n_local, pairs.w
    rho_f = np.zeros(n_local)
    rho_b = np.zeros(n_local)
    for i in range(n_local):
        if kind[i] != FLUID:
            continue  # 0 for boundary particles (their rows list fluid neighbours only)
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            wij = m[j] * pw[k]
            if kind[j] == FLUID:
                rho_f[i] += wij
            else:
                rho_b[i] += wij
    return rho_f, rho_b


@nb.njit(cache=True)
def near_free_surface(kind, fs, pairs):
    """True for owned fluid particles that are free-surface particles or have one as a neighbour
    (the rows whose kernel reaches the surface: one-sided density relaxation in the PPE source,
    the pressure gradient's contact term, tangential-only shifting)."""
    nbr_ptr, nbr_idx, n_local = pairs.ptr, pairs.idx, pairs.n_local
    out = np.zeros(n_local, dtype=np.bool_)
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        near = fs[i] == 1
        k = nbr_ptr[i]
        while not near and k < nbr_ptr[i + 1]:
            j = nbr_idx[k]
            near = kind[j] == FLUID and fs[j] == 1
            k += 1
        out[i] = near
    return out
