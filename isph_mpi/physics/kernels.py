"""SPH smoothing kernels in 2-D.

Both kernels have compact support ``2h`` and are written in terms of ``q = r/h``.

* Cubic spline (Monaghan & Lattanzio 1985), 2-D normalisation ``sigma = 10 / (7 pi h^2)``::

      W = sigma (1 - 1.5 q^2 + 0.75 q^3)   0 <= q < 1
      W = sigma (2 - q)^3 / 4              1 <= q < 2

* Wendland C2 (Wendland 1995; Dehnen & Aly 2012), support ``2h``, 2-D normalisation
  ``sigma = 7 / (4 pi h^2)``::

      W = sigma (1 - q/2)^4 (2 q + 1)      0 <= q < 2

Kernels are selected by an integer id so that Numba code can branch on it cheaply.
``dw`` returns dW/dr (units 1/m^3); the gradient is ``grad_i W_ij = dw * x_ij / r_ij``.
"""
import math

import numba as nb

CUBIC_SPLINE = 0
WENDLAND_C2 = 1
KERNEL_IDS = {"cubic_spline": CUBIC_SPLINE, "wendland_c2": WENDLAND_C2}


@nb.njit(cache=True, inline="always")
def w(r, h, kernel):
    """Kernel value W(r, h) in 1/m^2."""
    q = r / h
    if kernel == CUBIC_SPLINE:
        sigma = 10.0 / (7.0 * math.pi * h * h)
        if q < 1.0:
            return sigma * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        if q < 2.0:
            t = 2.0 - q
            return sigma * 0.25 * t * t * t
        return 0.0
    sigma = 7.0 / (4.0 * math.pi * h * h)
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return sigma * t * t * t * t * (2.0 * q + 1.0)
    return 0.0


@nb.njit(cache=True, inline="always")
def dw(r, h, kernel):
    """Radial derivative dW/dr in 1/m^3 (<= 0)."""
    q = r / h
    if kernel == CUBIC_SPLINE:
        sigma = 10.0 / (7.0 * math.pi * h * h * h)
        if q < 1.0:
            return sigma * (-3.0 * q + 2.25 * q * q)
        if q < 2.0:
            t = 2.0 - q
            return -sigma * 0.75 * t * t
        return 0.0
    sigma = 7.0 / (4.0 * math.pi * h * h * h)
    if q < 2.0:
        t = 1.0 - 0.5 * q
        return -5.0 * sigma * q * t * t * t
    return 0.0


def lattice_kernel_sum(dx, h, kernel):
    """Sum of W over a perfect square lattice of spacing ``dx`` around one of its points.

    Used to set particle masses so that an undisturbed lattice has exactly the reference
    density: ``m = rho0 / lattice_kernel_sum``.
    """
    n = int(math.ceil(2.0 * h / dx)) + 1
    total = 0.0
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            total += w(math.hypot(i * dx, j * dx), h, kernel)
    return total
