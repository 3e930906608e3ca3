"""Kernel-smoothed fluid indicator ``c(x) = sum_j V_j W(x - x_j)`` over fluid particles.

``c`` is about 1 inside the water and falls through 1/2 about dx/2 beyond the last row of
particles, at the kinematic free surface and at walls alike. Used for the fluid area (volume
per unit width, :func:`wet_points`), for gauges (the surface at a gauge is where ``c`` drops
through 1/2 going up a vertical line, docs/method.md §10) and for run-up.

The fluid area is the region where ``c >= 1/2`` together with the own square (side
``sqrt(V_j)``) of every fluid particle that lies outside that region, ``c(x_j) < 1/2``: a drop
of a few particles or a torn-off piece of a sheet one particle thick (a lone particle peaks at
``c = V W(0) = 0.27`` for the cubic spline at h = 1.3 dx, two side by side at 0.39). With the
indicator alone such water had no volume, and a splash read as a loss that hid the growth of the
rest (1 m x 2 m dam break at 2 cm, 1 s: -0.85 % with the indicator alone, +0.55 % with its 74
drops). Measurements: docs/notes/fluid_area.md.
"""
import numba as nb
import numpy as np

from .kernels import pair_offset, w
from .kinds import FLUID
from .neighbours import query_neighbour_lists


@nb.njit(cache=True)
def _fluid_sums(points, x, values, kind, ptr, idx, h, kernel):
    """``sum_j W(x_q - x_j)`` and ``sum_j W(x_q - x_j) values_j`` over the fluid ``j`` near each point."""
    sw = np.zeros(len(points))
    swv = np.zeros((len(points), values.shape[1]))
    for q in range(len(points)):
        for k in range(ptr[q], ptr[q + 1]):
            j = idx[k]
            if kind[j] != FLUID:
                continue
            _, _, r2 = pair_offset(points, q, x, j)
            wj = w(np.sqrt(r2), h, kernel)
            sw[q] += wj
            for c in range(values.shape[1]):
                swv[q, c] += wj * values[j, c]
    return sw, swv


@nb.njit(cache=True)
def _in_drop_square(points, x, side, drop, ptr, idx):
    """True for each point inside the square of side ``side[j]`` centred on a particle ``j``
    with ``drop[j]``."""
    out = np.zeros(len(points), dtype=np.bool_)
    for q in range(len(points)):
        for k in range(ptr[q], ptr[q + 1]):
            j = idx[k]
            if not drop[j]:
                continue
            half = 0.5 * side[j]
            if abs(points[q, 0] - x[j, 0]) < half and abs(points[q, 1] - x[j, 1]) < half:
                out[q] = True
                break
    return out


def wet_points(points, x, m, kind, n_all, h, kernel, rho0):
    """True at each of ``points`` (k, 2) inside the water (module docstring): ``c >= 1/2``, or
    inside the square of side ``sqrt(m_j / rho0)`` of a fluid particle ``j`` with
    ``c(x_j) < 1/2``. ``x[:n_all]`` must hold every particle within 2h of the points and of
    those particles. Returns ``(wet, drop)``, ``drop`` (n_all,) the fluid particles outside
    the region where ``c >= 1/2``."""
    x = np.ascontiguousarray(x[:n_all], dtype=np.float64)
    kind = np.asarray(kind[:n_all], dtype=np.int8)
    volume = (np.asarray(m[:n_all], dtype=np.float64) / rho0).reshape(-1, 1)
    ptr, idx = query_neighbour_lists(points, x, n_all, 2.0 * h)  # one list for both tests
    wet = _fluid_sums(points, x, volume, kind, ptr, idx, h, kernel)[1][:, 0] >= 0.5
    drop = np.zeros(n_all, dtype=np.bool_)
    fl = np.flatnonzero(kind == FLUID)
    drop[fl] = fluid_indicator(x[fl], x, m, kind, n_all, h, kernel, rho0) < 0.5
    if drop.any():
        wet |= _in_drop_square(points, x, np.sqrt(volume[:, 0]), drop, ptr, idx)
    return wet, drop


def fluid_indicator(points, x, m, kind, n_all, h, kernel, rho0):
    """``c`` at each of ``points`` (k, 2) from the fluid among the first ``n_all`` particles."""
    ptr, idx = query_neighbour_lists(points, x, n_all, 2.0 * h)
    volume = (np.asarray(m[:n_all], dtype=np.float64) / rho0).reshape(-1, 1)
    return _fluid_sums(points, x, volume, kind, ptr, idx, h, kernel)[1][:, 0]


def fluid_sums(points, x, values, kind, h, kernel):
    """``sum_j W(x_q - x_j)`` and ``sum_j W(x_q - x_j) values_j`` (``values`` (n, k)) over the
    fluid among ``x`` within 2h of each of ``points`` (p, 2): the sums behind
    :func:`shepard_average` and :func:`carried_pressure_sums`."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    points = np.ascontiguousarray(points, dtype=np.float64)
    ptr, idx = query_neighbour_lists(points, x, len(x), 2.0 * h)
    return _fluid_sums(points, x, np.ascontiguousarray(values, dtype=np.float64), np.asarray(kind, dtype=np.int8),
                       ptr, idx, h, kernel)


def shepard_average(points, x, values, kind, h, kernel):
    """Kernel-weighted (Shepard) average of per-particle ``values`` (n, k) over the fluid
    particles around each of ``points`` (p, 2); NaN where no fluid particle is within 2h. For
    probes in post-processing (the PIV comparison of the Zhou & Teng case)."""
    sw, swv = fluid_sums(points, x, values, kind, h, kernel)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sw[:, None] > 0.0, swv / sw[:, None], np.nan)


def carried_pressure_sums(points, x, p, grad_p, kind, h, kernel):
    """This rank's part of the pressure carried to ``points`` (k, 2) along each fluid particle's
    gradient: per point ``[sum W, sum W (p_j - grad p_j . x_j), sum W grad_x p_j, sum W grad_y p_j]``
    over the fluid among ``x`` within 2h. Summed over the ranks, :func:`carried_pressure` turns
    them into ``max(sum W (p_j + grad p_j . (x_p - x_j)) / sum W, 0)`` (0 where no fluid is near)."""
    values = np.column_stack([p - np.einsum("ij,ij->i", grad_p, x), grad_p])
    sw, swv = fluid_sums(points, x, values, kind, h, kernel)
    return np.column_stack([sw, swv])


def carried_pressure(points, sums):
    """The carried pressure at ``points`` from the summed :func:`carried_pressure_sums`."""
    sw = sums[:, 0]
    num = sums[:, 1] + sums[:, 2] * points[:, 0] + sums[:, 3] * points[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(sw > 0.0, np.maximum(num / sw, 0.0), 0.0)


def column_top(c, ys, step):
    """The top of the water column standing on the bed, from the indicator ``c`` sampled up a
    vertical line at the heights ``ys``, ``step`` apart: the first drop through 1/2 above the
    lowest wet point (spray and drops above it do not count), the crossing interpolated
    linearly; NaN where no point is wet. The gauges' reading (:mod:`isph_mpi.simulation.monitors`)."""
    wet = np.flatnonzero(c >= 0.5)
    if len(wet) == 0:
        return np.nan
    dry_above = np.flatnonzero(c[wet[0]:] < 0.5)
    top = wet[0] + (dry_above[0] - 1 if len(dry_above) else len(c) - 1 - wet[0])
    if top + 1 < len(ys):
        return float(ys[top] + step * (c[top] - 0.5) / (c[top] - c[top + 1]))
    return float(ys[top])
