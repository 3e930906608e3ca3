"""Pressure Poisson equation: sources and assembly of the owned matrix rows (docs/method.md §5).

The PPE of the projection step (Cummins & Rudman 1999; Shao & Lo 2003), ``div(grad p / rho) = S_i``,
is discretised with the Laplacian of Cummins & Rudman (1999, eq. 42) / Shao & Lo (2003, eq. 19):

    div(grad p / rho)_i ~= sum_j m_j 8/(rho_i+rho_j)^2 (p_i - p_j) (x_ij . grad_i W_ij)/(r_ij^2 + eta^2)

with ``eta = 0.1 h``. We assemble ``-div(grad p/rho)``: with ``b_ij = -m_j 8 (x_ij . grad_i W_ij)
/ ((rho_i+rho_j)^2 (r_ij^2+eta^2)) >= 0`` row i reads ``sum_j b_ij (p_i - p_j) = -S_i``. Only fluid
particles are unknowns (boundary pressures: :func:`boundary_pressure`), so with equal masses the
matrix is symmetric; free-surface rows are Dirichlet (identity) with their columns moved to the
right-hand side, which keeps it symmetric positive definite (CG + GAMG).

Walls and slides (Neumann pairs). A fluid particle ``i`` and a boundary particle ``j`` (unit normal
``n_j`` into the fluid) use ``p_j = p_i - G_ij . x_ij``, a first-order extension of the fluid
pressure into the wall (after Marrone et al. 2011 and Adami et al. 2012); ``b_ij G_ij . x_ij`` is
known and goes to the right-hand side. With ``g0 = g - a_j`` (m/s^2) of the boundary particle:

    G_ij = rho0 [ g0 . n_j + r / max(dt, t_resp_j) ] n_j + rho0 lambda_i g0_tangential,
    r = (u*_i - u_j) . n_j - dt g0 . n_j,    lambda_i = clip((g - a_i) . g0 / |g0|^2, 0, 1)

For ``t_resp_j <= dt`` the normal part is the projection's Neumann condition
``dp/dn = rho0 (u*_i - u_j) . n_j / dt`` (so that ``u^{n+1} . n = u_wall . n``). The tangential
part is hydrostatic, scaled by ``lambda_i`` (1 at rest, 0 in free fall: a jet is not held up).
``t_resp = C h / max(u_max, sqrt(g h))`` (``C``: ``solver.slide_response_cfl = 0.2`` on the faces
of a moving slide, 0 at rest; ``solver.wall_response_cfl = 0`` on fixed walls) answers the
approach over the time of a CFL-C step rather than within one step, whose pressure grows as 1/dt:
with the one-step response everywhere the Heinrich leading crest at x = 3 m fell at every
halving of the step (6.91 / 6.67 / 6.43 / 6.17 cm at CFL 0.4 to 0.05), with ``C = 0.2`` it reads
6.73 / 6.69 cm at CFL 0.2 / 0.1. On fixed walls ``C = 0.2`` raised
the Buchner second peak from 1.08 to 1.83 (measured 0.88), so walls answer within the step.
``solver.slide_tangential_gradient = "fluid"`` takes the tangential part from the fluid particle's
own lagged ``g - a_i`` instead (:func:`own_tangent_gradient`; ``lambda = 1``): Zhou & Teng at 4 mm
g1 R^2 0.41 against -0.03; Heinrich keeps ``"slide"``, as ``"fluid"`` carries the step into its
wedge (halving it: peak speed 1.083 -> 1.046 m/s). Measurements: docs/notes/boundary.md.

First-moment correction. Where the kernel is truncated (free surface, walls) the Laplacian is not
zero for a linear pressure (a hydrostatic column would get a kink of tens of Pa at dx = 2 cm).
Rows subtract the first moment, ``sum_j b_ij (p_i - p_j - x_ij . grad p_i)`` with the lagged
``grad p_i = rho_i (g - a_i)``: ``(sum_j b_ij x_ij) . grad p_i`` goes to the right-hand side,
vanishes for a full kernel and keeps the matrix symmetric.

Sources ``-S_i`` (``solver.ppe_source``):
* ``density_invariant``: ``(rho*_i - rho0) / (rho0 dt^2)``, rho* at the predicted positions.
* ``divergence_free``: ``-div u*_i / dt`` (fluid neighbours; walls act through the Neumann pairs).
* ``blend`` (default): divergence-free plus ``alpha (rho^n_i - rho0) / (rho0 dt^2)`` (after Khayyer
  & Gotoh 2011), which removes the slow volume drift of the divergence-free form. Under the free
  surface (``div r < 1.85`` or a free-surface neighbour) only compression is relaxed: a truncated
  kernel reads low without any expansion. Measurements: docs/notes/ppe_source.md.
"""
from typing import NamedTuple

import numba as nb
import numpy as np

from .kernels import pair_offset, w
from .kinds import FLUID


SOURCE_IDS = {"density_invariant": 0, "divergence_free": 1, "blend": 2}


@nb.njit(cache=True)
def ppe_rhs_source(rho_star, rho_n, div_u, div_r, kind, near_surface, n_local, rho0, dt, source, alpha):
    """Negative PPE source ``-S_i`` for owned fluid particles (zero elsewhere).

    In the blend, the density relaxation acts both ways on particles with a full kernel
    (``div r > 1.85`` and no free-surface neighbour) and only on compression near the free
    surface, where a truncated kernel reads low without any expansion.
    """
    out = np.zeros(n_local)
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        df = -div_u[i] / dt
        if source == 0:
            out[i] = (rho_star[i] - rho0) / (rho0 * dt * dt)
        elif source == 1:
            out[i] = df
        else:
            err = rho_n[i] - rho0
            if err < 0.0 and (div_r[i] < 1.85 or near_surface[i]):
                err = 0.0
            out[i] = df + alpha * err / (rho0 * dt * dt)
    return out


@nb.njit(cache=True, inline="always")
def extension_dp(x_ij, y_ij, du_x, du_y, nx, ny, gx0, gy0, lam, rho0, dt, dt_wall=0.0):
    """``p_i - p_j`` for fluid at ``x_i`` and a wall point ``x_j`` (normal ``n`` into the fluid),
    with ``du = u*_i - u_wall``, ``g0 = g - a_wall`` and the tangential scale ``lam``.

    The normal gradient is ``(g0 . n) + r / max(dt, dt_wall)`` with ``r = du . n - dt g0 . n``
    the fluid's normal velocity relative to the wall before this step's gravity: with
    ``dt_wall <= dt`` it is ``du . n / dt`` (the pressure that stops the approach in this
    step); ``dt_wall`` longer than the step answers the approach over that time instead, so
    that it does not grow as the step shrinks (module docstring)."""
    gn = gx0 * nx + gy0 * ny
    un = (du_x * nx + du_y * ny) / dt if dt_wall <= dt else gn + (du_x * nx + du_y * ny - dt * gn) / dt_wall
    gx = un * nx + lam * (gx0 - gn * nx)
    gy = un * ny + lam * (gy0 - gn * ny)
    return rho0 * (gx * x_ij + gy * y_ij)


@nb.njit(cache=True, inline="always")
def own_tangent_gradient(gx0, gy0, fx, fy, nx, ny):
    """``g0`` (the boundary's ``g - a``) with its tangential part replaced by that of the fluid
    particle's lagged ``f = g - a_i`` (the last step's pressure gradient over rho0 as its motion
    shows it, viscous and collision changes included): the extension's
    gradient for ``solver.slide_tangential_gradient = "fluid"`` (module docstring)."""
    gn = gx0 * nx + gy0 * ny
    fn = fx * nx + fy * ny
    return gn * nx + fx - fn * nx, gn * ny + fy - fn * ny


@nb.njit(cache=True, inline="always")
def neumann_dp(i, j, x_ij, y_ij, particles, resp, approach=True):
    """``p_i - p_j`` of a fluid particle ``i`` and a boundary particle ``j`` (Neumann pair);
    with ``approach=False`` without the approach term ``r / max(dt, t_resp)`` (the continuous
    problem's ``dp/dn = rho0 (g - a_j) . n`` at a wall: :func:`boundary_pressure`).

    ``particles.v`` holds u*_i and the boundary's velocity u_j, ``particles.normal[j]`` its
    normal. In ``resp``: ``g_minus_a[j]`` is gravity minus the boundary's acceleration,
    ``g_minus_a[i]`` the fluid particle's lagged ``g - a_i`` (for ``lambda_i``, see the module
    docstring); ``t_resp[j]`` the boundary particle's response time (0: one step);
    ``own_tangent[j]`` nonzero takes the tangential gradient from the fluid particle instead
    (:func:`own_tangent_gradient`).
    """
    u_star, normal = particles.v, particles.normal
    g_minus_a, t_resp, own_tangent = resp.g_minus_a, resp.t_resp, resp.own_tangent
    gx0 = g_minus_a[j, 0]
    gy0 = g_minus_a[j, 1]
    if own_tangent[j] != 0:
        gx0, gy0 = own_tangent_gradient(gx0, gy0, g_minus_a[i, 0], g_minus_a[i, 1], normal[j, 0], normal[j, 1])
        lam = 1.0
    else:
        g2 = gx0 * gx0 + gy0 * gy0
        lam = 0.0
        if g2 > 0.0:
            lam = min(max((g_minus_a[i, 0] * gx0 + g_minus_a[i, 1] * gy0) / g2, 0.0), 1.0)
    return extension_dp(x_ij, y_ij, u_star[i, 0] - u_star[j, 0], u_star[i, 1] - u_star[j, 1],
                        normal[j, 0], normal[j, 1], gx0, gy0, lam, resp.rho0, resp.dt,
                        t_resp[j] if approach else np.inf)


@nb.njit(cache=True)
def assemble_ppe(particles, pairs, resp, rows, h):
    """Owned rows of the PPE matrix, split as PETSc's MPIAIJ format holds them: the "diagonal"
    block (the columns of this rank's own rows, ``row_start`` on, numbered from 0) and the
    "off-diagonal" block (the other ranks' columns, global ids), each in CSR form with 32-bit
    indices and sorted rows, so that PETSc takes the arrays as its storage without a copy
    (``MatCreateMPIAIJWithSplitArrays``; :mod:`isph_mpi.parallel.ppe_solver`).

    One row per owned fluid particle, in owned order; ``col`` numbers fluid particles only.

    Parameters
    ----------
    particles : :class:`~isph_mpi.physics.bundles.Particles` at r* (owned + halo): positions,
        u* of the fluid and the boundary's velocity at the new time, masses, rho0, kinds, normals.
    pairs : :class:`~isph_mpi.physics.bundles.Pairs` at r* (``f`` = ``(dW/dr)/r``).
    resp : :class:`~isph_mpi.physics.bundles.WallResponse`: the boundary's ``g - a``, response
        times (:func:`extension_dp`) and own-tangent flags (:func:`neumann_dp`), rho0, dt.
    rows : :class:`~isph_mpi.physics.bundles.PPEInputs`: free-surface flags, PETSc rows and
        Dirichlet pressures (owned + halo), the source ``-S_i``, the lagged pressure gradient
        (Pa/m, the first-moment correction of the module docstring), the surface transition
        weight and this rank's first row. A row with ``weight w < 1`` gets the penalty
        ``k = D (1/w - 1)`` (D its diagonal) on its diagonal and ``k p_surface_i`` on its
        right-hand side, which pulls its pressure towards the surface pressure: the Skillen et al.
        (2013) transition, applied as a diagonal term rather than by scaling the row, so that the
        matrix stays symmetric positive definite.
    h : smoothing length (m).

    Returns
    -------
    ``(di, dj, da, oi, oj, oa)`` and ``rhs (n_rows,)``, with n_rows the owned fluid count:
    ``di, oi (n_rows+1,)`` int32 row offsets, ``dj`` int32 local and ``oj`` int32 global column
    ids, ``da, oa`` float64 values.
    """
    x, m, rho, kind = particles.x, particles.m, particles.rho, particles.kind
    nbr_ptr, nbr_idx, n_local, pf = pairs.ptr, pairs.idx, pairs.n_local, pairs.f
    fs, col, p_surface, neg_source = rows.fs, rows.col, rows.p_surface, rows.neg_source
    grad_p_lag, weight, row_start = rows.grad_p_lag, rows.weight, rows.row_start
    eta2 = (0.1 * h) ** 2
    n_rows = 0
    for i in range(n_local):
        if kind[i] == FLUID:
            n_rows += 1
    # sizes: every fluid pair of an owned fluid row, its other end owned or not (an upper bound)
    n_diag = n_rows
    n_off = 0
    longest = 0
    for i in range(n_local):
        if kind[i] != FLUID:
            continue
        longest = max(longest, nbr_ptr[i + 1] - nbr_ptr[i])
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]
            if kind[j] == FLUID and j != i:
                if j < n_local:
                    n_diag += 1
                else:
                    n_off += 1
    di = np.zeros(n_rows + 1, dtype=np.int32)  # PETSc's default 32-bit ids
    dj = np.empty(n_diag, dtype=np.int32)
    da = np.empty(n_diag)
    oi = np.zeros(n_rows + 1, dtype=np.int32)
    oj = np.empty(n_off, dtype=np.int32)
    oa = np.empty(n_off)
    cols = np.empty(longest + 1, dtype=np.int64)  # one row, before it is sorted and split
    vals = np.empty(longest + 1)
    rhs = np.zeros(n_rows)
    row_end = row_start + n_rows
    nd = 0
    no = 0
    row = -1
    for i in range(n_local):
        if kind[i] != FLUID:
            continue  # boundary particles are not unknowns
        row += 1
        nnz = 0
        if fs[i] == 1:
            dj[nd] = col[i] - row_start
            da[nd] = 1.0
            nd += 1
            rhs[row] = p_surface[i]
            di[row + 1] = nd
            oi[row + 1] = no
            continue
        cols[nnz] = col[i]
        vals[nnz] = 0.0
        diag = nnz
        nnz += 1
        r = neg_source[i]
        mx = 0.0
        my = 0.0
        for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
            j = nbr_idx[k]  # j = i gives b = 0 (r = 0): skipped below
            x_ij, y_ij, r2_ij = pair_offset(x, i, x, j)
            rr = rho[i] + rho[j]
            b = -m[j] * 8.0 * r2_ij * pf[k] / (rr * rr * (r2_ij + eta2))
            if b == 0.0:
                continue
            mx += b * x_ij
            my += b * y_ij
            if kind[j] != FLUID:
                # Neumann pair: b (p_i - p_j) is known
                r -= b * neumann_dp(i, j, x_ij, y_ij, particles, resp)
                continue
            vals[diag] += b
            if fs[j] == 1:
                r += b * p_surface[j]
            else:
                cols[nnz] = col[j]
                vals[nnz] = -b
                nnz += 1
        rhs[row] = r + mx * grad_p_lag[i, 0] + my * grad_p_lag[i, 1]
        if weight[i] < 1.0:
            k_pen = vals[diag] * (1.0 / max(weight[i], 1e-3) - 1.0)
            vals[diag] += k_pen
            rhs[row] += k_pen * p_surface[i]
        # A fluid pocket cut off from the free surface (water trapped under a slide) has no
        # Dirichlet row and a singular block; a relative diagonal shift of 1e-6 (an artificial
        # compressibility far below anything the flow feels) keeps the matrix definite.
        vals[diag] *= 1.0 + 1e-6
        # insertion sort of the row by column id (PETSc wants sorted rows), then split
        for a in range(1, nnz):
            c = cols[a]
            v = vals[a]
            b2 = a - 1
            while b2 >= 0 and cols[b2] > c:
                cols[b2 + 1] = cols[b2]
                vals[b2 + 1] = vals[b2]
                b2 -= 1
            cols[b2 + 1] = c
            vals[b2 + 1] = v
        for a in range(nnz):
            if row_start <= cols[a] < row_end:
                dj[nd] = cols[a] - row_start
                da[nd] = vals[a]
                nd += 1
            else:
                oj[no] = cols[a]
                oa[no] = vals[a]
                no += 1
        di[row + 1] = nd
        oi[row + 1] = no
    return (di, dj[:nd], da[:nd], oi, oj[:no], oa[:no]), rhs


@nb.njit(cache=True)
def boundary_pressure(particles, p, pairs, resp):
    """Pressure (n_local,) of owned boundary particles, the wall load that the VTK files, the
    wall sensors and the boundary's pressure field report: the Shepard average over fluid
    neighbours of the solved fluid pressure extended to the boundary particle with the
    continuous problem's Neumann condition, ``p_j = p_i + rho0 [(g0 . n) n + lambda_i g0_t] .
    (x_j - x_i)`` (:func:`neumann_dp` without its approach term; Adami et al. 2012's wall
    pressure), clamped at 0 (no suction). Fluid entries of ``p`` (n_all,) are returned unchanged.
    ``particles``, ``pairs`` and ``resp`` at r*, as in :func:`assemble_ppe` (``pairs.w`` the
    kernel values).

    The approach term ``rho0 r / dt`` of the PPE's pairs is the discrete stop of a particle's
    residual approach, which the approximate projection leaves at every step: counted as
    wall pressure it grew as the step shrank (Lobovsky p1 at H/60, box-filtered peak 24.9 / 46.5
    at CFL 0.2 / 0.1), without it the reading holds (3.4 / 4.3, impulse 1.05 / 0.98; measured
    2.84 and 1.07). Measurements: docs/notes/wall_pressure_measurement.md."""
    x, kind = particles.x, particles.kind
    nbr_ptr, nbr_idx, n_local, pw = pairs.ptr, pairs.idx, pairs.n_local, pairs.w
    out = p[:n_local].copy()
    for j in range(n_local):
        if kind[j] == FLUID:
            continue
        s = 0.0
        ws = 0.0
        for k in range(nbr_ptr[j], nbr_ptr[j + 1]):
            i = nbr_idx[k]
            if kind[i] != FLUID:
                continue
            x_ij, y_ij, _ = pair_offset(x, i, x, j)
            wij = pw[k]  # W is symmetric: the pair (j, i) of j's list
            dp = neumann_dp(i, j, x_ij, y_ij, particles, resp, False)
            s += wij * max(p[i] - dp, 0.0)
            ws += wij
        out[j] = max(s / ws, 0.0) if ws > 0.0 else 0.0
    return out


class BodyFace(NamedTuple):
    """A rigid body's faces as the fluid's pressure extension sees them (:func:`face_pressure`)."""

    g_minus_a: np.ndarray  # (2,) g minus the body's acceleration, m/s^2
    velocity: np.ndarray  # (2,) the body's velocity, m/s
    t_resp: float  # the faces' response time, s (0: within the step)
    own_tangent: bool  # take the fluid particle's own tangential gradient


@nb.njit(cache=True)
def face_pressure(points, normals, particles, p, ptr, idx, h, kernel, face, resp):
    """Pressure at points on a body's faces: the Shepard average over fluid particles within 2h
    (``ptr, idx`` from :func:`isph_mpi.physics.neighbours.query_neighbour_lists`) of the Neumann
    extension of their pressure to the point (as :func:`isph_mpi.physics.ppe.neumann_dp`),
    clamped at 0; points with no fluid near them (dry) get 0.

    ``normals`` point out of the body; ``particles`` and ``p`` (owned + halo) the fluid around it;
    ``face`` a :class:`BodyFace`: g minus the body's acceleration, its velocity, its response
    time and ``own_tangent``, with which the extension's tangential gradient is each fluid
    particle's own lagged ``g - a_i`` (``resp.g_minus_a[i]``), as the PPE's pairs take it
    (``solver.slide_tangential_gradient = "fluid"``); ``resp`` gives rho0 and dt.

    Returns (len(points),) in Pa. The extension reads what would stop the water in one step; the
    pressure probes' reading (carried along each particle's corrector gradient) made the Heinrich
    wedge's peak speed move with resolution (1.139 / 1.066 m/s at 4 / 2 cm, against 1.056 / 1.048
    with this one). Measurements: docs/notes/slides.md."""
    x, kind, u_star, fluid_g_minus_a = particles.x, particles.kind, particles.v, resp.g_minus_a
    g_minus_a, u_body, t_resp, own_tangent = face.g_minus_a, face.velocity, face.t_resp, face.own_tangent
    rho0, dt = resp.rho0, resp.dt
    out = np.zeros(len(points))
    for q in range(len(points)):
        s = 0.0
        ws = 0.0
        for k in range(ptr[q], ptr[q + 1]):
            i = idx[k]
            if kind[i] != FLUID:
                continue
            x_iq, y_iq, r2 = pair_offset(x, i, points, q)
            wiq = w(np.sqrt(r2), h, kernel)
            gx0, gy0 = g_minus_a[0], g_minus_a[1]
            if own_tangent:
                gx0, gy0 = own_tangent_gradient(gx0, gy0, fluid_g_minus_a[i, 0], fluid_g_minus_a[i, 1],
                                                normals[q, 0], normals[q, 1])
            dp = extension_dp(x_iq, y_iq, u_star[i, 0] - u_body[0], u_star[i, 1] - u_body[1],
                              normals[q, 0], normals[q, 1], gx0, gy0, 1.0, rho0, dt, t_resp)
            s += wiq * max(p[i] - dp, 0.0)
            ws += wiq
        if ws > 0.0:
            out[q] = s / ws
    return out


@nb.njit(cache=True)
def surface_pressure(normal, gravity, fs, weight, kind, n_local, rho0, depth):
    """Dirichlet pressure (Pa, (n_local,)) of the owned free-surface and transition rows.

    ``normal`` (n, 2) the outward surface normals, ``gravity`` (2,) in m/s^2, ``fs`` and ``weight``
    as in :func:`assemble_ppe`; 0 for the other particles. A free-surface particle sits about
    ``depth = dx/2`` below the kinematic surface, so under an upper surface it carries
    ``rho0 |g| depth``, the hydrostatic pressure of that layer; under a vertical face or a lower
    surface (an overturning jet) it carries 0. In between the weight ``clip(-2 n.g/|g|, 0, 1)``
    ramps continuously (so that round-off in the normal cannot flip it), full from 30 deg of tilt
    on, because the normal's tilt is unreliable where the surface meets a wall. With ``depth = 0``
    this is the classic ``p = 0``. Rows in the surface transition (``weight < 1``) get the same
    value, the pressure their penalty pulls towards.

    Gravity alone, not the particle's lagged ``rho0 (g - a_i)``: with the latter's normal part the
    Buchner probe's plateau fell from 0.34 to 0.28 rho g H. Measurements:
    docs/notes/free_surface.md.
    """
    out = np.zeros(n_local)
    g = np.sqrt(gravity[0] ** 2 + gravity[1] ** 2)
    for i in range(n_local):
        if kind[i] == FLUID and (fs[i] == 1 or weight[i] < 1.0):
            up = -(normal[i, 0] * gravity[0] + normal[i, 1] * gravity[1]) / g
            out[i] = rho0 * g * depth * min(max(2.0 * up, 0.0), 1.0)
    return out
