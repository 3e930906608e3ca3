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
  - ``"grimshaw"``: Grimshaw's (1971) third-order solitary wave, surface and velocity both
    (below): with ``eps = H/d`` it is wider than the sech^2 above by the factor
    ``1 - 5/8 eps + 71/128 eps^2`` (0.86 at eps = 0.3), with the matching mass;

* **pressure**: hydrostatic under the surface, ``p = rho g (eta - y)`` (the first pressure
  solve replaces it: it is the warm start of the PPE).

Grimshaw's wave, with ``X = alpha (x - x_c)/d``, ``alpha = sqrt(3 eps/4) (1 - 5/8 eps + 71/128
eps^2)``, ``s = sech X``, ``q = tanh X`` and ``z`` the height above the bed over ``d``::

    eta/d = eps s^2 - 3/4 eps^2 s^2 q^2 + eps^3 (5/8 s^2 q^2 - 101/80 s^4 q^2)
    u/sqrt(g d) = eps s^2 - eps^2 (s^4 - s^2/4 + z^2 (3/2 s^2 - 9/4 s^4))
                  - eps^3 (19/40 s^2 + 1/5 s^4 - 6/5 s^6 + z^2 (-3/2 s^2 - 15/4 s^4 + 15/2 s^6)
                           + z^4 (-3/8 s^2 + 45/16 s^4 - 45/16 s^6))
    c/sqrt(g d) = sqrt(1 + eps - eps^2/20 - 3 eps^3/70)

(as Fenton 1972 and Grimshaw 1971 give it, and as OpenFOAM's and REEF3D's wave generators use
it), and ``w`` from continuity, ``w = -d int_0^z du/dx dz'``, so that the field is divergence-free.

``d`` is ``depth_m``, the still depth under the crest; over a beach the velocity keeps the flat
bottom's ``d`` (the wave's tail there is a few percent of H). The wave is built in the case's
axes; a case in the benchmark's axes (x = 0 at the still shoreline, x positive offshore) has
``direction = "negative_x"``.

The BP04 case keeps ``boussinesq``, the benchmark's own sech^2: on the slope both theories run
ahead of the laboratory's wave (at d/20 the t/T = 20 profile RMS 18.0 % of H with it, 16.0 % with
``grimshaw``), so the initial profile is not what the profiles miss. An initial condition rather
than a piston wavemaker starts the wave at the benchmark's t = 0 exactly and needs no moving wall.
Measurements: docs/notes/initial_wave.md.
"""
from __future__ import annotations

import math

import numpy as np


def gamma(wave):
    """The solitary wave's shape factor: ``sqrt(3H/(4d))``, with Grimshaw's third-order
    correction for ``theory = "grimshaw"``."""
    g0 = math.sqrt(3.0 * wave.height_m / (4.0 * wave.depth_m))
    if wave.theory != "grimshaw":
        return g0
    eps = wave.height_m / wave.depth_m
    return g0 * (1.0 - 5.0 / 8.0 * eps + 71.0 / 128.0 * eps * eps)


def celerity(wave, g):
    """``c = sqrt(g (d + H))`` (m/s); Grimshaw's third-order speed for ``theory = "grimshaw"``."""
    d, eps = wave.depth_m, wave.height_m / wave.depth_m
    if wave.theory == "grimshaw":
        return math.sqrt(g * d * (1.0 + eps - eps * eps / 20.0 - 3.0 * eps ** 3 / 70.0))
    return math.sqrt(g * (d + wave.height_m))


def sign(wave):
    return -1.0 if wave.direction == "negative_x" else 1.0


def elevation(wave, x, t=0.0, g=9.81):
    """``eta`` (m above the still level) at ``x`` and time ``t``: the wave moved at its celerity."""
    x = np.asarray(x, dtype=float)
    xc = wave.crest_x_m + sign(wave) * celerity(wave, g) * t
    if wave.theory != "grimshaw":
        return wave.height_m / np.cosh(gamma(wave) * (x - xc) / wave.depth_m) ** 2
    s2 = 1.0 / np.cosh(gamma(wave) * (x - xc) / wave.depth_m) ** 2
    eps = wave.height_m / wave.depth_m
    q2 = 1.0 - s2
    return wave.depth_m * (eps * s2 - 0.75 * eps ** 2 * s2 * q2 + eps ** 3 * (5.0 / 8.0 - 101.0 / 80.0 * s2) * s2 * q2)


def _grimshaw_velocity(wave, x, y, g):
    """Grimshaw's ``u`` and ``w`` from continuity (module docstring) for a wave towards +x."""
    d = wave.depth_m
    eps = wave.height_m / d
    alpha = gamma(wave)
    X = alpha * (x - wave.crest_x_m) / d
    s2 = 1.0 / np.cosh(X) ** 2
    q = np.tanh(X)
    z = (y + d) / d  # height above the bed, over d
    # u / sqrt(g d) = U0 + U1 z^2 + U2 z^4, each a polynomial in s2: coefficients of s2, s2^2, s2^3
    polys = [(eps + eps ** 2 / 4 - 19 / 40 * eps ** 3, -eps ** 2 - eps ** 3 / 5, 6 / 5 * eps ** 3),
             (-1.5 * eps ** 2 + 1.5 * eps ** 3, 9 / 4 * eps ** 2 + 15 / 4 * eps ** 3, -7.5 * eps ** 3),
             (3 / 8 * eps ** 3, -45 / 16 * eps ** 3, 45 / 16 * eps ** 3)]
    # d(s2^n)/dx = -2 n s2^n q alpha / d
    u = np.zeros_like(x)
    w = np.zeros_like(x)
    for m, (c1, c2, c3) in enumerate(polys):
        val = c1 * s2 + c2 * s2 ** 2 + c3 * s2 ** 3
        dval = -2.0 * q * alpha / d * (c1 * s2 + 2 * c2 * s2 ** 2 + 3 * c3 * s2 ** 3)
        u += val * z ** (2 * m)
        w -= d * dval * z ** (2 * m + 1) / (2 * m + 1)
    scale = math.sqrt(g * d)
    return scale * u, scale * w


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
    if wave.theory == "grimshaw":
        u, w = _grimshaw_velocity(wave, x, y, g)
        v[:, 0] = s * u
        v[:, 1] = s * w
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
