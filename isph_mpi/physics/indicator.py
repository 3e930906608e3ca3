"""Kernel-smoothed fluid indicator ``c(x) = sum_j V_j W(x - x_j)`` over fluid particles.

``c`` is about 1 inside the water and falls through 1/2 about dx/2 beyond the last row of
particles, at the kinematic free surface and at walls alike. Used for the fluid area (volume
per unit width), for gauges (the surface at a gauge is where ``c`` drops through 1/2 going up a
vertical line, DESIGN.md section 3) and for run-up.
"""
import numba as nb
import numpy as np

from .kernels import w


@nb.njit(cache=True)
def fluid_indicator(points, x, m, kind, n_all, h, kernel, rho0):
    """``c`` at each of ``points`` (k, 2) from the fluid among the first ``n_all`` particles."""
    out = np.zeros(len(points))
    if n_all == 0 or len(points) == 0:
        return out
    radius = 2.0 * h
    xmin = x[0, 0]
    ymin = x[0, 1]
    for i in range(n_all):
        xmin = min(xmin, x[i, 0])
        ymin = min(ymin, x[i, 1])
    xmin -= radius
    ymin -= radius
    xmax = xmin
    ymax = ymin
    for i in range(n_all):
        xmax = max(xmax, x[i, 0])
        ymax = max(ymax, x[i, 1])
    nx = int((xmax - xmin) / radius) + 2
    ny = int((ymax - ymin) / radius) + 2
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    cell = np.full(n_all, -1, dtype=np.int64)
    for i in range(n_all):
        if kind[i] != 0:
            continue
        c = int((x[i, 0] - xmin) / radius) * ny + int((x[i, 1] - ymin) / radius)
        cell[i] = c
        count[c + 1] += 1
    for c in range(nx * ny):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(count[-1], dtype=np.int64)
    for i in range(n_all):
        if cell[i] >= 0:
            order[fill[cell[i]]] = i
            fill[cell[i]] += 1
    for q in range(len(points)):
        cx = int(np.floor((points[q, 0] - xmin) / radius))
        cy = int(np.floor((points[q, 1] - ymin) / radius))
        s = 0.0
        for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
            for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                cc = ix * ny + iy
                for k in range(count[cc], count[cc + 1]):
                    j = order[k]
                    dx = points[q, 0] - x[j, 0]
                    dy = points[q, 1] - x[j, 1]
                    s += m[j] / rho0 * w(np.sqrt(dx * dx + dy * dy), h, kernel)
        out[q] = s
    return out
