"""The arrays that travel together into the pair kernels, as named tuples (Numba compiles them
as structs, so a kernel takes a few bundles instead of twenty arrays and reads ``pairs.idx`` at
the cost of a plain argument).

Every array indexed by particle holds the owned particles first (``0 <= i < n_local``), then the
halo (docs/method.md §7).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Pairs(NamedTuple):
    """The neighbour pairs of the owned particles within the kernel support 2h.

    Row ``i < n_local`` has neighbours ``j = idx[ptr[i]:ptr[i + 1]]`` (indices into the owned +
    halo arrays); pair ``k`` has the kernel value ``w[k] = W(r_ij)`` (1/m^2) and the gradient
    factor ``f[k] = W'(r_ij) / r_ij`` (1/m^4), so that ``grad_i W_ij = f[k] (x_i - x_j)``
    (docs/method.md §2)."""

    ptr: np.ndarray  # (n_local + 1,) int64
    idx: np.ndarray  # (n_pairs,) int64
    n_local: int
    w: np.ndarray  # (n_pairs,) float64
    f: np.ndarray  # (n_pairs,) float64


class Particles(NamedTuple):
    """Owned + halo particles at one configuration (r^n or r*), all (n_all, ...) arrays."""

    x: np.ndarray  # (n_all, 2) positions, m
    v: np.ndarray  # (n_all, 2) velocities, m/s (u^n or u*)
    m: np.ndarray  # (n_all,) masses, kg per m of width
    rho: np.ndarray  # (n_all,) density, kg/m^3
    kind: np.ndarray  # (n_all,) int8, physics/kinds.py
    normal: np.ndarray  # (n_all, 2) unit normal of boundary particles into the fluid (0 for fluid)


class WallResponse(NamedTuple):
    """How the boundary particles answer the fluid's approach in the Neumann extension
    (:func:`isph_mpi.physics.ppe.extension_dp`, docs/method.md §5)."""

    g_minus_a: np.ndarray  # (n_all, 2) g minus each particle's acceleration, m/s^2 (boundary rows)
    t_resp: np.ndarray  # (n_all,) response time of each boundary particle, s (0: within the step)
    own_tangent: np.ndarray  # (n_all,) int8, 1 where a moving face takes the fluid's tangential gradient
    rho0: float  # reference density, kg/m^3
    dt: float  # the step, s


class PPEInputs(NamedTuple):
    """What the PPE rows need besides the particles, pairs and wall response
    (:func:`isph_mpi.physics.ppe.assemble_ppe`)."""

    fs: np.ndarray  # (n_all,) int8 free-surface flag (Dirichlet row)
    col: np.ndarray  # (n_all,) int64 global PETSc row of each fluid particle, -1 for boundaries
    p_surface: np.ndarray  # (n_all,) Dirichlet pressure of surface and transition rows, Pa
    neg_source: np.ndarray  # (n_local,) -S_i of the fluid rows, 1/s^2
    grad_p_lag: np.ndarray  # (n_local, 2) lagged pressure gradient rho0 (g - a_i), Pa/m
    weight: np.ndarray  # (n_local,) surface transition weight in (0, 1]
    row_start: int  # global id of this rank's first row
