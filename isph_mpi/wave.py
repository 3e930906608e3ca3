"""A solitary wave as the initial condition (case section ``[initial_wave]``).

The wave ``eta(x) = H sech^2(gamma (x - X1)/d)``, ``gamma = sqrt(3H/(4d))``, stands on the still
water at t = 0 (the NTHMP BP01/BP04 set-up, Synolakis 1987) and travels in ``direction``:

* **particles**: the still water is the case's ``[[water]]`` lattice up to the still level; above
  it, the same lattice (columns at the water box's x positions, rows continuing the box's rows
  upwards at ``dx``) is filled in every column up to ``eta(x)``: a particle whose row centre lies
  below the surface, so each column holds ``round(eta/dx)`` particles above the still level and
  the volume above it is the wave's to a fraction of ``dx``;
* **velocity** (``theory``):

  - ``"boussinesq"`` (default): the depth-averaged velocity of a wave of permanent form,
    ``U = c eta/(d + eta)`` (its mass flux ``U (d + eta) = c eta`` is exact for any wave that
    keeps its shape), with ``c = sqrt(g (d + H))`` (the solitary wave's speed to the first
    order of Boussinesq theory), the same at every depth, and the vertical velocity from
    continuity, ``w = -(y + d) dU/dx``, linear from 0 at the bed to the kinematic condition
    ``w = eta_t + U eta_x`` at the surface (met exactly by this pair);
  - ``"long_wave"``: the linear long-wave velocity of BP01's initial condition,
    ``u = sqrt(g/d) eta``, ``w = 0``;

* **pressure**: hydrostatic under the surface, ``p = rho g (eta - y)`` (the first pressure
  solve replaces it: it is the warm start of the PPE).

``d`` is ``depth_m``, the still depth under the crest; over a beach the velocity keeps the flat
bottom's ``d`` (the wave's tail there is a few percent of H). The wave is built in the case's
axes; a case in the benchmark's axes (x = 0 at the still shoreline, x positive offshore) has
``direction = "negative_x"``.

A piston wavemaker (Goring's trajectory) was the alternative; the initial condition starts the
wave at the benchmark's t = 0 exactly and needs no moving wall.
"""
from __future__ import annotations

import math

import numpy as np


def gamma(wave):
    """The solitary wave's shape factor ``sqrt(3H/(4d))``."""
    return math.sqrt(3.0 * wave.height_m / (4.0 * wave.depth_m))


def celerity(wave, g):
    """``c = sqrt(g (d + H))`` (m/s)."""
    return math.sqrt(g * (wave.depth_m + wave.height_m))


def sign(wave):
    return -1.0 if wave.direction == "negative_x" else 1.0


def elevation(wave, x, t=0.0, g=9.81):
    """``eta`` (m above the still level) at ``x`` and time ``t``: the wave moved at its celerity."""
    x = np.asarray(x, dtype=float)
    xc = wave.crest_x_m + sign(wave) * celerity(wave, g) * t
    return wave.height_m / np.cosh(gamma(wave) * (x - xc) / wave.depth_m) ** 2


def velocity(wave, points, g):
    """Velocity (m/s, shape (n, 2)) of the fluid at ``points`` at t = 0 (module docstring)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    x, y = points[:, 0], points[:, 1] - wave.still_level_m
    d = wave.depth_m
    eta = elevation(wave, x)
    v = np.zeros_like(points)
    s = sign(wave)
    if wave.theory == "long_wave":
        v[:, 0] = s * math.sqrt(g / d) * eta
        return v
    c = celerity(wave, g)
    gam = gamma(wave)
    eta_x = -2.0 * eta * np.tanh(gam * (x - wave.crest_x_m) / d) * gam / d
    u = c * eta / (d + eta)
    du_dx = c * d * eta_x / (d + eta) ** 2
    v[:, 0] = s * u
    v[:, 1] = -s * (y + d) * du_dx
    return v


def crest_particles(wave, walls, dx, window=(-np.inf, np.inf)):
    """Lattice points above the still level under ``eta(x)`` (module docstring), on the fluid
    side of the walls (at least dx/2 from them, as the still water's lattice), over the x range
    of the water box under the crest and on its columns (those in ``window``)."""
    from . import geometry

    x0, x1 = wave.water_box_m[:2]
    still_level = wave.still_level_m
    xs = geometry.lattice_columns(x0, x1, dx, window)
    eta = elevation(wave, xs)
    rows = np.floor(eta / dx + 0.5).astype(int)  # row centres (k + 1/2) dx below eta
    if rows.max(initial=0) == 0:
        return np.zeros((0, 2))
    px = np.repeat(xs, rows)
    py = np.concatenate([still_level + (np.arange(n) + 0.5) * dx for n in rows])
    p = np.stack([px, py], axis=1)
    return p[geometry.signed_wall_distance(p, walls) >= 0.5 * dx - 1e-6 * dx]


def estimate_crest_particles(wave, dx):
    """About how many particles :func:`crest_particles` makes (the memory check's estimate)."""
    x0, x1 = wave.water_box_m[:2]
    nx = int(math.floor((x1 - x0) / dx + 1e-9))
    if nx > 100_000:  # a spacing far finer than any run: the area over dx^2
        xs = np.linspace(x0, x1, 100_001)
        return int(np.trapezoid(elevation(wave, xs), xs) / dx**2)
    xs = x0 + (np.arange(nx) + 0.5) * dx
    return int(np.floor(elevation(wave, xs) / dx + 0.5).sum())
