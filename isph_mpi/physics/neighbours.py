"""Cell-list neighbour search (Numba; docs/method.md §1).

The particles of one rank are ``x[0:n_all]`` (owned first, then halo). Neighbour lists are
built for the first ``n_query`` of them (the owned ones) against all ``n_all``, in CSR form:
the neighbours of particle ``i`` are ``nbr_idx[nbr_ptr[i]:nbr_ptr[i+1]]``; the list includes
``i`` itself (SPH sums run over ``j`` including ``i``). The step's lists have cells of side
``radius / CELLS_PER_RADIUS``, so that every neighbour lies in the block of
``(2 CELLS_PER_RADIUS + 1)^2`` cells around a particle; the cells of one column are contiguous
in the sorted order, so a block is one range per column. Three cells per radius test 0.60 of
the candidates that one cell per radius does: the search of a 12k-particle lattice took 2.0 ms
against 2.6 ms. Timings: docs/notes/neighbours.md.
"""
import numba as nb
import numpy as np

from .kernels import dw, w
from .kinds import FLUID

#: cells per search radius of the step's lists (build_pairs); other queries use 1 (below)
CELLS_PER_RADIUS = 3
#: the most cells per particle of a query's grid (see query_neighbour_lists)
MAX_CELLS_PER_PARTICLE = 16


@nb.njit(cache=True)
def _bin(x, n_all, cell_size, xmin, ymin, nx, ny, kind, fluid_only):
    """Counting sort of the particles into ``nx * ny`` cells: ``start`` (cell offsets into
    ``order``) and ``order`` (particle indices, cell by cell, column by column, in index order
    within a cell). With ``fluid_only``, the particles whose ``kind`` is 0 only."""
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    cell = np.full(n_all, -1, dtype=np.int64)
    for i in range(n_all):
        if fluid_only and kind[i] != FLUID:
            continue
        c = min(int((x[i, 0] - xmin) / cell_size), nx - 1) * ny + min(int((x[i, 1] - ymin) / cell_size), ny - 1)
        cell[i] = c
        count[c + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    order = np.empty(count[nx * ny], dtype=np.int64)
    fill = count[:-1].copy()
    for i in range(n_all):
        c = cell[i]
        if c < 0:
            continue
        order[fill[c]] = i
        fill[c] += 1
    return count, order


@nb.njit(cache=True)
def build_neighbour_lists(x, n_query, n_all, radius, size_hint=0):
    """CSR neighbour lists of the first ``n_query`` points among the first ``n_all``.

    Parameters
    ----------
    x : (n, 2) float64 array, positions in m.
    n_query, n_all : int, number of query points and of candidate points.
    radius : float, search radius in m (2h for the kernels here).
    size_hint : int, the expected number of pairs (the last step's), to size the arrays once.

    Returns
    -------
    nbr_ptr : (n_query + 1,) int64
    nbr_idx : (nbr_ptr[-1],) int32, sorted by cell then index within each row.
    """
    return query_neighbour_lists(x[:n_query], x, n_all, radius, size_hint)


@nb.njit(cache=True)
def build_pairs(x, n_query, n_all, h, kernel, size_hint, kind):
    """The step's neighbour lists within ``2h`` (as :func:`build_neighbour_lists`) and the
    kernel value ``pw = W_ij`` (1/m^2) and ``pf = F_ij = (dW/dr)/r_ij`` (1/m^4) of every pair
    (``grad_i W_ij = F_ij x_ij``; ``F = 0`` for ``j = i``). Returns ``ptr, idx, pw, pf``
    (``ptr`` (n_query + 1,) int64, ``idx``, ``pw``, ``pf`` (n_pairs,)).

    The row of a fluid particle (``kind == FLUID``) holds every particle within 2h, itself
    included. The row of a wall or slide particle holds its fluid neighbours only: the one pass
    that reads such rows is the boundary particles' output pressure, a Shepard average over the
    fluid (:func:`isph_mpi.physics.ppe.boundary_pressure`); every other pass skips them. With 37 %
    of the particles walls this took the bench from 3.37 to 2.63 us per particle-step at 20k.

    Every pair loop of the step (density, PPE, gradients, shifting, viscosity) reads ``pw`` and
    ``pf`` instead of evaluating the kernel: no square root and no kernel in those loops (a
    velocity-divergence pass on a 12k lattice: 0.95 ms against 2.3 ms). Memory: 20 bytes per
    pair, about 300 bytes per particle at h = 1.3 dx. Timings: docs/notes/neighbours.md.
    """
    ptr, idx = _query(x[:n_query], x, n_all, 2.0 * h, size_hint, CELLS_PER_RADIUS, kind)
    pw = np.empty(len(idx))
    pf = np.empty(len(idx))
    for i in range(n_query):
        xi = x[i, 0]  # read once per row (the stores to pw and pf keep the compiler from it)
        yi = x[i, 1]
        for a in range(ptr[i], ptr[i + 1]):
            j = idx[a]
            x_ij = xi - x[j, 0]
            y_ij = yi - x[j, 1]
            r = np.sqrt(x_ij * x_ij + y_ij * y_ij)
            pw[a] = w(r, h, kernel)
            pf[a] = dw(r, h, kernel) / r if r > 0.0 else 0.0
    return ptr, idx, pw, pf


@nb.njit(cache=True, inline="always")
def nearest_boundary(px, py, x, kind, nbr_ptr, nbr_idx, i, r_max):
    """Index of the boundary (wall or slide) particle of ``i``'s list nearest to the point
    ``(px, py)`` and closer than ``r_max``, or -1."""
    best = r_max * r_max
    jb = -1
    for k in range(nbr_ptr[i], nbr_ptr[i + 1]):
        j = nbr_idx[k]
        if kind[j] == FLUID:
            continue
        ex = px - x[j, 0]
        ey = py - x[j, 1]
        r2 = ex * ex + ey * ey
        if r2 < best:
            best = r2
            jb = j
    return jb


@nb.njit(cache=True)
def query_neighbour_lists(points, x, n_all, radius, size_hint=0, cells_per_radius=1):
    """CSR lists of the particles among the first ``n_all`` of ``x`` within ``radius`` of each of
    ``points`` (sample points for gauges, the fluid-area raster, slide faces); see :func:`_query`."""
    return _query(points, x, n_all, radius, size_hint, cells_per_radius, np.zeros(0, dtype=np.int8))


@nb.njit(cache=True)
def _query(points, x, n_all, radius, size_hint, cells_per_radius, kind):
    """CSR lists of the particles among the first ``n_all`` of ``x`` within ``radius`` of each of
    ``points``. With ``kind`` of the points (``len(kind) >= len(points)``; empty: no filter), a
    point whose kind is not fluid (0) lists fluid particles only. Only the particles are binned;
    points outside their bounding box see the cells they overlap.

    One sweep: the index array is sized from ``size_hint`` (or 24 per point), grows by half
    when a point's candidates might not fit, and is trimmed at the end. The cell grid covers
    the particles' bounding box with ``cells_per_radius`` cells per radius: more than one only
    where the radius is a few spacings (a query with a radius of dx/2 and three cells per
    radius made 36 cells per particle at start-up, 120 MB at 20k particles)."""
    n_q = len(points)
    ptr = np.zeros(n_q + 1, dtype=np.int64)
    cap = max(size_hint, 24 * n_q + 64)
    idx = np.empty(cap, dtype=np.int32)
    if n_all == 0 or n_q == 0:
        return ptr, idx[:0]
    xmin = xmax = x[0, 0]
    ymin = ymax = x[0, 1]
    for i in range(n_all):
        xmin = min(xmin, x[i, 0])
        xmax = max(xmax, x[i, 0])
        ymin = min(ymin, x[i, 1])
        ymax = max(ymax, x[i, 1])
    # at most MAX_CELLS_PER_PARTICLE cells: a small radius over a wide, sparse set (walls
    # around a whole tank at start-up) would otherwise make a grid of area / radius^2 cells
    cell_size = max(radius / cells_per_radius,
                    np.sqrt((xmax - xmin) * (ymax - ymin) / (MAX_CELLS_PER_PARTICLE * n_all)))
    reach = int(np.ceil(radius / cell_size - 1e-12))
    nx = int((xmax - xmin) / cell_size) + 1
    ny = int((ymax - ymin) / cell_size) + 1
    start, order = _bin(x, n_all, cell_size, xmin, ymin, nx, ny, kind, False)
    # the fluid alone, for the points that list fluid only (the same order within a cell)
    start_f, order_f = start, order
    if len(kind) > 0:
        start_f, order_f = _bin(x, n_all, cell_size, xmin, ymin, nx, ny, kind, True)
    k = 0
    for q in range(n_q):
        cx = int(np.floor((points[q, 0] - xmin) / cell_size))
        cy = int(np.floor((points[q, 1] - ymin) / cell_size))
        x0, x1 = max(cx - reach, 0), min(cx + reach + 1, nx)
        y0, y1 = max(cy - reach, 0), min(cy + reach + 1, ny)
        if x1 <= x0 or y1 <= y0:
            # a point whose block misses the grid (far outside the particles' bounding box):
            # no neighbours (without this test, a point above the grid's top row in its last
            # column would read start[] beyond its end in _fill)
            ptr[q + 1] = k
            continue
        st, od = (start_f, order_f) if len(kind) > 0 and kind[q] != FLUID else (start, order)
        most = 0  # the candidates in the block: room enough for this point's pairs
        for ix in range(x0, x1):
            most += st[ix * ny + y1] - st[ix * ny + y0]
        if k + most > cap:
            cap = max(cap + cap // 2, k + most)
            idx = _grown(idx, cap)
        k = _fill(points[q, 0], points[q, 1], x, st, od, (x0, x1, y0, y1), ny, radius * radius, idx, k)
        ptr[q + 1] = k
    if k < 0.9 * cap:  # trim: a view would keep the whole buffer alive
        return ptr, idx[:k].copy()
    return ptr, idx[:k]


@nb.njit(cache=True)
def _fill(px, py, x, start, order, block, ny, r2max, idx, k):
    """Append the neighbours of the point ``(px, py)`` from the cells ``block = (x0, x1, y0, y1)``,
    ``[x0, x1) x [y0, y1)``, at ``k`` (the cells of one column are contiguous in ``order``;
    ``0 <= y0 < y1 <= ny``). The point comes as two numbers so that it is read once: the stores
    to ``idx`` keep the compiler from hoisting a read of it (13 % of the search)."""
    x0, x1, y0, y1 = block
    for ix in range(x0, x1):
        for s_ in range(start[ix * ny + y0], start[ix * ny + y1]):
            j = order[s_]
            dx = px - x[j, 0]
            dy = py - x[j, 1]
            if dx * dx + dy * dy < r2max:
                idx[k] = j
                k += 1
    return k


@nb.njit(cache=True)
def _grown(a, cap):
    out = np.empty(cap, dtype=a.dtype)
    out[:len(a)] = a
    return out


def brute_force_neighbours(x, n_query, n_all, radius):
    """Reference implementation for tests: list of sorted neighbour index arrays."""
    out = []
    for i in range(n_query):
        d2 = np.sum((x[:n_all] - x[i]) ** 2, axis=1)
        out.append(np.flatnonzero(d2 < radius * radius))
    return out
