"""Cell-list neighbour search (Numba).

The particles of one rank are ``x[0:n_all]`` (owned first, then halo). Neighbour lists are
built for the first ``n_query`` of them (the owned ones) against all ``n_all``, in CSR form:
the neighbours of particle ``i`` are ``nbr_idx[nbr_ptr[i]:nbr_ptr[i+1]]``; the list includes
``i`` itself (SPH sums run over ``j`` including ``i``). Cells are squares of side ``radius``,
so that every neighbour lies in the 3 x 3 block of cells around a particle.
"""
import numba as nb
import numpy as np


@nb.njit(cache=True)
def _bin(x, n_all, radius):
    xmin = x[0, 0]
    ymin = x[0, 1]
    xmax = xmin
    ymax = ymin
    for i in range(n_all):
        xmin = min(xmin, x[i, 0])
        xmax = max(xmax, x[i, 0])
        ymin = min(ymin, x[i, 1])
        ymax = max(ymax, x[i, 1])
    nx = int((xmax - xmin) / radius) + 1
    ny = int((ymax - ymin) / radius) + 1
    cell = np.empty(n_all, dtype=np.int64)
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n_all):
        cx = int((x[i, 0] - xmin) / radius)
        cy = int((x[i, 1] - ymin) / radius)
        c = cx * ny + cy
        cell[i] = c
        count[c + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    order = np.empty(n_all, dtype=np.int64)
    fill = count[:-1].copy()
    for i in range(n_all):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return cell, count, order, nx, ny


@nb.njit(cache=True)
def build_neighbour_lists(x, n_query, n_all, radius):
    """CSR neighbour lists of the first ``n_query`` points among the first ``n_all``.

    Parameters
    ----------
    x : (n, 2) float64 array, positions in m.
    n_query, n_all : int, number of query points and of candidate points.
    radius : float, search radius in m (2h for the kernels here).

    Returns
    -------
    nbr_ptr : (n_query + 1,) int64
    nbr_idx : (nbr_ptr[-1],) int32, sorted by cell then index within each row.
    """
    return query_neighbour_lists(x[:n_query], x, n_all, radius)


@nb.njit(cache=True)
def query_neighbour_lists(points, x, n_all, radius):
    """CSR lists of the particles among the first ``n_all`` of ``x`` within ``radius`` of each of
    ``points`` (sample points for gauges, the fluid-area raster, slide faces). Only the particles
    are binned; points outside their bounding box see the cells they overlap."""
    n_q = len(points)
    ptr = np.zeros(n_q + 1, dtype=np.int64)
    if n_all == 0 or n_q == 0:
        return ptr, np.empty(0, dtype=np.int32)
    cell, start, order, nx, ny = _bin(x, n_all, radius)
    xmin = x[0, 0]
    ymin = x[0, 1]
    for i in range(n_all):
        xmin = min(xmin, x[i, 0])
        ymin = min(ymin, x[i, 1])
    r2max = radius * radius
    for sweep in range(2):
        if sweep == 1:
            for q in range(n_q):
                ptr[q + 1] += ptr[q]
        idx = np.empty(ptr[n_q] if sweep == 1 else 0, dtype=np.int32)
        for q in range(n_q):
            cx = int(np.floor((points[q, 0] - xmin) / radius))
            cy = int(np.floor((points[q, 1] - ymin) / radius))
            k = ptr[q]
            n_i = 0
            for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
                for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    cc = ix * ny + iy
                    for s_ in range(start[cc], start[cc + 1]):
                        j = order[s_]
                        dx = points[q, 0] - x[j, 0]
                        dy = points[q, 1] - x[j, 1]
                        if dx * dx + dy * dy < r2max:
                            if sweep == 1:
                                idx[k + n_i] = j
                            n_i += 1
            if sweep == 0:
                ptr[q + 1] = n_i
        if sweep == 1:
            return ptr, idx
    return ptr, np.empty(0, dtype=np.int32)


def brute_force_neighbours(x, n_query, n_all, radius):
    """Reference implementation for tests: list of sorted neighbour index arrays."""
    out = []
    for i in range(n_query):
        d2 = np.sum((x[:n_all] - x[i]) ** 2, axis=1)
        out.append(np.flatnonzero(d2 < radius * radius))
    return out
