"""Rigid slides: one degree of freedom along a straight incline (docs/method.md §2).

The slide is a set of boundary particles (kind 2) that translate rigidly by ``s(t)`` along the
unit vector ``t_hat`` pointing down the incline. Its state ``(s, s_dot, s_ddot)`` is global: every
rank holds the same copy and advances it identically from globally reduced forces.

Motions
-------
* ``lncosh``: ``s = s0 ln cosh(t/t0)``, ``t0 = u_t/a0``, ``s0 = u_t^2/a0``,
  ``a0 = g sin(theta) (gamma - 1)/(gamma + C_m)`` (Watts 1998; Grilli & Watts 2005), braking at
  ``stop_deceleration_m_s2`` so that it comes to rest at ``stop_distance_m`` or at
  ``stop_time_s`` (0: instant stop there).
* ``table``: displacement against time from a two-column file or an inline list, interpolated
  by a monotone cubic (PCHIP, the default: continuous velocity, bounded acceleration, no overshoot
  of noisy measured tables) or linearly (``table_interpolation``); velocity and acceleration are
  the interpolant's derivatives.
* ``quadratic``: ``s = a t^2/2`` for ``t <= t_s`` (``acceleration_m_s2``, ``accelerate_until_s``),
  the constant acceleration by which Zhou & Teng (2010) describe their driven slide and force
  their models.
* After a table's last time or after ``t_s`` the slide brakes to rest from its last velocity, at
  ``stop_deceleration_m_s2`` (0: it stops there at once) or at the deceleration that brings it to
  rest at ``stop_time_s``. A prescribed slide that reaches ``stop_distance_m``, if given, stops
  there at once.
* ``free``: ``m s'' = m g sin(theta) - F_friction + F_fluid . t_hat`` with Coulomb friction
  ``mu N``, ``N = m g cos(theta) - F_fluid . n_hat >= 0`` (``n_hat`` the incline's outward normal),
  static when the driving force is below ``mu N``, and a stop at ``stop_distance_m``: the slide
  brakes with ``stop_deceleration_m_s2`` (default 10 m/s2, about g) so that it comes to rest
  exactly there (an instant stop from 1.2 m/s threw water particles off at 10 m/s; 0 gives
  the instant stop). The fluid
  force is the pressure integrated over the slide's surface (buoyancy comes out of it) from the
  last solved pressure (the force at time t); the viscous shear force (nu = 1e-6 m2/s) is
  left out. The motion is integrated by velocity Verlet (:meth:`SlideMotion._advance`).

Why velocity Verlet: on Heinrich at 2 cm the wedge's peak speed is
1.068 / 1.071 m/s at CFL 0.2 / 0.1, against 1.046 / 1.070 with semi-implicit Euler. Measurements:
docs/notes/slides.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics.bundles import WallResponse
from ..physics.kernels import KERNEL_IDS
from ..physics.neighbours import query_neighbour_lists
from ..physics.ppe import BodyFace, face_pressure


@dataclass
class SlideState:
    s: float = 0.0
    v: float = 0.0
    a: float = 0.0
    stopped: bool = False
    force: tuple = (0.0, 0.0)  # fluid force on the slide (N per m of width), x and y
    dt: float = 0.0  # the step that led to this state (a free slide's velocity Verlet needs it)

    def as_array(self):
        return np.array([self.s, self.v, self.a, float(self.stopped), *self.force, self.dt])

    @classmethod
    def from_array(cls, a):
        return cls(float(a[0]), float(a[1]), float(a[2]), bool(a[3]), (float(a[4]), float(a[5])),
                   float(a[6]) if len(a) > 6 else 0.0)


class SlideMotion:
    """Kinematics of one slide; ``advance(t, dt, force)`` returns the state at ``t + dt``."""

    def __init__(self, spec, gravity):
        self.spec = spec
        d = np.asarray(spec.direction, dtype=float)
        self.t_hat = d / np.linalg.norm(d)
        g = np.asarray(gravity, dtype=float)
        self.g = g
        self.g_along = float(g @ self.t_hat)  # g sin(theta)
        # outward normal of the incline (away from it, into the slide): the side opposite gravity
        n = np.array([-self.t_hat[1], self.t_hat[0]])
        if n @ g > 0:
            n = -n
        self.n_hat = n
        self.g_normal = float(-(g @ n))  # g cos(theta) > 0
        self.mass = spec.density_kg_m3 * spec.area_m2  # kg per m of width
        self.polygon = np.asarray(spec.polygon_m, dtype=float)  # at rest; at s: + s t_hat
        self.state = SlideState()
        self.faces = None  # face sample points at rest, built on first use (body_pressure_force)
        if spec.motion == "table":
            self._t, self._s = np.asarray(spec.table[0], float), np.asarray(spec.table[1], float)
            if spec.table_interpolation == "pchip":
                from scipy.interpolate import PchipInterpolator

                self._pchip = PchipInterpolator(self._t, self._s)

    def _lncosh(self, t):
        sp = self.spec
        a0 = self.g_along * (sp.density_ratio - 1.0) / (sp.density_ratio + sp.added_mass_coefficient)
        ut = sp.terminal_velocity_m_s
        t0, s0 = ut / a0, ut * ut / a0
        return s0 * math.log(math.cosh(t / t0)), ut * math.tanh(t / t0), a0 / math.cosh(t / t0) ** 2

    def _braking_start(self):
        """Time at which the ln cosh slide must start braking (stop_deceleration_m_s2) to come to
        rest exactly at stop_distance_m; None for an instant stop."""
        sp = self.spec
        b = sp.stop_deceleration_m_s2
        if b <= 0:
            return None
        lo, hi = 0.0, 1.0
        while self._lncosh(hi)[0] + self._lncosh(hi)[1] ** 2 / (2 * b) < sp.stop_distance_m:
            hi *= 2.0
            if hi > 1e6:
                return None
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            s, v, _ = self._lncosh(mid)
            if s + v * v / (2 * b) < sp.stop_distance_m:
                lo = mid
            else:
                hi = mid
        return hi

    def _braking(self):
        """``(t_b, b)``: the time the prescribed slide starts braking and its deceleration (0: it
        stops at once at t_b), or None when only ``stop_distance_m`` ends the motion."""
        sp = self.spec
        b, t_stop = sp.stop_deceleration_m_s2, sp.stop_time_s
        if sp.motion == "lncosh":
            if t_stop is None:
                tb = self._braking_start()
                return None if tb is None else (tb, b)
            if b <= 0:
                return t_stop, 0.0
            lo, hi = 0.0, t_stop  # t_b + v(t_b)/b = t_stop: the left side grows with t_b
            for _ in range(80):
                mid = 0.5 * (lo + hi)
                if mid + self._lncosh(mid)[1] / b < t_stop:
                    lo = mid
                else:
                    hi = mid
            return lo, b
        tb = float(self._t[-1]) if sp.motion == "table" else sp.accelerate_until_s
        if t_stop is not None:
            v = self._law(tb)[1]
            b = v / (t_stop - tb)
        return tb, b

    def _law(self, t):
        """(s, v, a) of the prescribed law before any braking."""
        sp = self.spec
        if sp.motion == "lncosh":
            return self._lncosh(t)
        if sp.motion == "quadratic":
            a = sp.acceleration_m_s2
            return (0.5 * a * t * t, a * t, a) if t >= 0 else (0.0, 0.0, 0.0)
        if t <= self._t[0]:
            return float(self._s[0]), 0.0, 0.0
        return self._table(t)

    def kinematics(self, t):
        """(s, v, a) of a prescribed motion (``lncosh``, ``table`` or ``quadratic``) at time ``t``."""
        sp = self.spec
        if not hasattr(self, "_brake"):
            self._brake = self._braking()
        if self._brake is None or t <= self._brake[0]:
            s, v, a = self._law(t)
        else:
            tb, b = self._brake
            s, v, _ = self._law(tb)
            tau = t - tb
            if b <= 0 or v <= 0 or tau >= v / b:
                s = s + (v * v / (2 * b) if b > 0 and v > 0 else 0.0)
                v = a = 0.0
            else:
                s, v, a = s + v * tau - 0.5 * b * tau * tau, v - b * tau, -b
        if s >= sp.stop_distance_m:
            return sp.stop_distance_m, 0.0, 0.0
        return s, v, a

    def _table(self, t):
        """Displacement, velocity and acceleration of the table's interpolant at ``t``."""
        if self.spec.table_interpolation == "pchip":
            f = self._pchip
            return float(f(t)), float(f(t, 1)), float(f(t, 2))
        tt, ss = self._t, self._s
        k = min(max(int(np.searchsorted(tt, t, side="right")) - 1, 0), len(tt) - 2)
        v = (ss[k + 1] - ss[k]) / (tt[k + 1] - tt[k])
        # acceleration: slope change between neighbouring intervals, spread over the interval
        a = 0.0
        if 0 < k < len(tt) - 2 and tt[k + 2] > tt[k - 1]:
            vp = (ss[k] - ss[k - 1]) / (tt[k] - tt[k - 1])
            vn = (ss[k + 2] - ss[k + 1]) / (tt[k + 2] - tt[k + 1])
            a = (vn - vp) / (tt[k + 2] - tt[k - 1]) * 2.0
        return float(ss[k] + v * (t - tt[k])), float(v), float(a)

    def advance(self, t, dt, force):
        """State at ``t + dt`` given the fluid force (N/m, vector) from the last solve."""
        st = self._advance(t, dt, force)
        self.peak_speed = max(getattr(self, "peak_speed", 0.0), abs(st.v))
        if st.stopped and getattr(self, "stop_time", None) is None:
            self.stop_time = t + dt
        return st

    def _advance(self, t, dt, force):
        st = self.state
        if self.spec.motion != "free":
            s, v, a = self.kinematics(t + dt)
            at_rest = self._brake is not None and t + dt >= self._brake[0] and v == 0.0
            self.state = SlideState(s, v, a, s >= self.spec.stop_distance_m or at_rest, tuple(force))
            return self.state
        if st.stopped:
            self.state = SlideState(st.s, 0.0, 0.0, True, tuple(force))
            return self.state
        f = np.asarray(force, dtype=float)
        m = self.mass
        drive = m * self.g_along + float(f @ self.t_hat)
        normal = max(m * self.g_normal - float(f @ self.n_hat), 0.0)
        friction = self.spec.friction_coefficient * normal
        if st.v <= 0.0 and drive <= friction:
            a = 0.0  # held by static friction
        else:
            a = (drive - friction * (1.0 if st.v >= 0 else -1.0)) / m
        # braking: a constant deceleration that brings the slide to rest exactly at the stop
        remaining = self.spec.stop_distance_m - st.s
        brake = self.spec.stop_deceleration_m_s2
        if st.v > 0.0 and brake > 0.0 and st.v * st.v >= 2.0 * brake * remaining:
            a = -st.v * st.v / (2.0 * max(remaining, 1e-12))
        # velocity Verlet: the last step's velocity is completed with the mean of its two
        # accelerations (the force of the last solve is the force at t), then
        # s(t + dt) = s + dt v + dt^2 a / 2, and the slide's particles carry v + dt a in this step
        v_now = st.v + 0.5 * st.dt * (a - st.a)
        s = st.s + dt * v_now + 0.5 * dt * dt * a
        v = v_now + dt * a
        stopped = False
        if s >= self.spec.stop_distance_m:
            s, v, stopped = self.spec.stop_distance_m, 0.0, True
        elif v < 0.0:
            v, s = 0.0, st.s  # no sliding back up the incline: at rest until driven again
        self.state = SlideState(s, v, a, stopped, tuple(force), dt)
        return self.state


def face_samples(spec, dx):
    """Points (at rest position), outward normals and lengths of the slide's faces at about dx."""
    poly = np.asarray(spec.polygon_m, dtype=float)
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    pts, nrm, dss = [], [], []
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        length = float(np.linalg.norm(b - a))
        k = max(1, int(round(length / dx)))
        t = (np.arange(k) + 0.5) / k
        d = (b - a) / length
        n_out = np.array([d[1], -d[0]]) if area > 0 else np.array([-d[1], d[0]])
        pts.append(a + t[:, None] * (b - a))
        nrm.append(np.tile(n_out, (k, 1)))
        dss.append(np.full(k, length / k))
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(dss)


def body_pressure_force(motion, case, particles, p_all, g_minus_a_all, dt, slab, t_resp, own_tangent):
    """Pressure force (N per m of width) of the fluid on a slide, integrated over its faces at
    about dx spacing: ``F = -sum p_face n ds``. Each rank integrates the face points inside its
    slab ``[lo, hi)`` (it holds the fluid within 2h of them); the caller sums over ranks.
    ``particles``: the owned + halo :class:`~isph_mpi.physics.bundles.Particles` at r*."""
    if motion.faces is None:
        motion.faces = face_samples(motion.spec, case.spacing_m)
    rest, nrm, dss = motion.faces
    pts = rest + motion.state.s * motion.t_hat
    lo, hi = slab
    mine = (pts[:, 0] >= lo) & (pts[:, 0] < hi)
    if not mine.any():
        return np.zeros(2)
    st = motion.state
    q = np.ascontiguousarray(pts[mine])
    x_all, h = particles.x, case.h_m
    ptr, idx = query_neighbour_lists(q, x_all, len(x_all), 2.0 * h)
    g = np.array(case.gravity_m_s2)
    face = BodyFace(g - st.a * motion.t_hat, st.v * motion.t_hat, t_resp, bool(own_tangent))
    pf = face_pressure(q, np.ascontiguousarray(nrm[mine]), particles, p_all, ptr, idx, h, KERNEL_IDS[case.kernel],
                       face, WallResponse(g_minus_a_all, np.zeros(0), np.zeros(0, np.int8), case.density_kg_m3, dt))
    return -(pf[:, None] * nrm[mine] * dss[mine, None]).sum(axis=0)
