"""The ISPH time loop: the only place where physics, MPI, PETSc and files meet.

One step (docs/method.md §3), as :meth:`Simulation.step` reads:

1. migrate particles to the slab that owns them (recut slabs when unbalanced)
2. halo exchange at r^n, neighbour lists at r^n
3. predictor  u* = u^n + dt (g + nu lap u^n),  r* = r^n + dt u*      (fluid; nu + nu_t with
   fluid.turbulence = "sps", nu_t from u^n and exchanged with the halo); then inelastic
   collisions of approaching close pairs change u* (physics/collision.py)
4. halo refresh of r*, u*; neighbour lists at r*
5. density rho*, free surface, kernel correction at r*
6. PPE rows (owned, global column ids) -> one PETSc KSP solve for p^{n+1}
7. halo refresh of p; corrector u^{n+1} = u* - dt grad p / rho*,  r^{n+1} = r^n + dt (u^{n+1} + u^n)/2
8. Fickian shifting of r^{n+1} with a Taylor correction of u^{n+1}
   (optional, off by default: the kinematic wall condition, ``solver.wall_no_penetration``)
9. detectors (fluid behind walls or inside slides, fast fluid) and the optional safety valves
10. commit the new state; the next dt from CFL, viscous and force limits (:meth:`next_dt`)
"""
from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from mpi4py import MPI

from ..model import geometry
from ..parallel.decomposition import Halo, balanced_cuts, imbalance, migrate
from ..physics.collision import collision_velocity_change
from ..physics.density import density_geometry, density_split, near_free_surface
from ..physics.kernels import KERNEL_IDS, lattice_kernel_sum, w
from ..physics.neighbours import build_pairs
from ..physics.no_penetration import remove_wall_approach
from ..physics.ppe import SOURCE_IDS, assemble_ppe, boundary_pressure, ppe_rhs_source, surface_pressure
from ..physics.pressure_gradient import GRADIENT_IDS, pressure_gradient, velocity_gradient
from ..physics.shifting import shifting_displacement
from ..physics.viscosity import eddy_viscosity, viscous_acceleration
from .slide import body_pressure_force

FLUID, WALL, SLIDE = 0, 1, 2
#: per-particle state carried by migration and checkpoints
STATE = ("x", "v", "acc", "m", "p", "rho", "kind", "gid", "fs", "nw", "body")


#: size of a realisation's displacement, in particle spacings (``--realisation``)
REALISATION_SCALE = 1e-6


def realisation_offset(gid, seed, scale):
    """Displacement (n, 2) of the particles with global ids ``gid`` in realisation ``seed``:
    each component ``scale * (2 u - 1)`` with ``u`` in [0, 1) from the SplitMix64 hash of
    ``(gid, component, seed)``. It depends on the particle alone, so a realisation is the same
    on any rank count, and ``seed = 0`` gives zero.

    Why: the impact and splash figures are chaotic (two builds that differ in round-off part by
    millimetres at the Heinrich gauges after 1.5 s, and the Lobovsky p1 peak moves by a factor
    of two between such runs). A displacement of 1e-6 dx, far below any physical scale, starts
    another sample of the same flow, so that such a figure can be given as the mean and spread
    of a few samples (``validate``) instead of one draw."""
    if seed == 0:
        return np.zeros((len(gid), 2))
    with np.errstate(over="ignore"):
        z = (np.asarray(gid, dtype=np.uint64)[:, None] * np.uint64(2) + np.arange(2, dtype=np.uint64)
             + np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15))
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(11)).astype(np.float64) / float(1 << 53)
    return scale * (2.0 * u - 1.0)


class RunFailure(RuntimeError):
    """The run went unstable; ``cause`` is a short key (nan, left_domain, ppe, dt_floor)."""

    def __init__(self, cause, message):
        super().__init__(message)
        self.cause = cause


@dataclass
class Owned:
    """Owned particles of this rank (arrays of length n_local)."""

    x: np.ndarray
    v: np.ndarray
    acc: np.ndarray
    m: np.ndarray
    p: np.ndarray
    rho: np.ndarray
    kind: np.ndarray
    gid: np.ndarray
    fs: np.ndarray
    nw: np.ndarray  # unit normal of boundary particles, into the fluid (zero for fluid)
    body: np.ndarray  # slide index of slide particles, -1 otherwise

    @property
    def n_local(self):
        return len(self.m)

    def arrays(self):
        return [getattr(self, k) for k in STATE]

    def replace(self, arrays):
        for k, a in zip(STATE, arrays):
            setattr(self, k, a)


class _StepData(SimpleNamespace):
    """The arrays one step passes from stage to stage (owned first, then halo, in ``*_all``)."""


class Timers:
    def __init__(self):
        self.seconds = defaultdict(float)

    def __call__(self, phase):
        timers = self

        class _T:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                timers.seconds[phase] += time.perf_counter() - self.t0

        return _T()


def generate_particles(case, window=(-np.inf, np.inf)):
    """The particles of the case with ``window[0] <= x < window[1]`` (all by default).

    Returns positions, kinds, boundary normals and the slide index of each particle (-1 if not
    part of a slide). Order: fluid, walls, slides. The fluid lattice is made for the window's
    columns only, so that a rank's start-up costs O(N/P); walls and slides (O(sqrt N) and the
    slides' area) are made whole, for their normals and the fluid's distance to them, and cut.
    """
    dx = case.spacing_m
    n_layers = case.boundary_layers
    walls = geometry.all_wall_particles(case.walls, dx, n_layers)
    slide_pts, outlines = [], []
    for sl in case.slides:
        pts, outline = geometry.slide_particles(sl, dx, n_layers)
        slide_pts.append(pts)
        outlines.append(outline)

    def in_slide(p):
        out = np.zeros(len(p), dtype=bool)
        for sl, outline in zip(case.slides, outlines):
            out |= geometry.inside_polygon(p, sl.polygon_m)
            out |= geometry.wall_normals(p, [outline])[1] < 0.5 * dx - 1e-6 * dx  # near the outline
        return out

    fluid = geometry.water_particles(case.water, case.walls, dx, exclude=in_slide if case.slides else None,
                                     window=window)
    wave = case.initial_wave
    if wave is not None:  # the crest above the still level, on the lattice of the water box under it
        from ..model.wave import crest_particles

        fluid = np.concatenate([fluid, crest_particles(wave, case.walls, dx, window)])
    fluid = geometry.remove_close(fluid, walls, 0.5 * dx)
    parts = [fluid, walls] + slide_pts
    x = np.concatenate(parts)
    kind = np.concatenate([np.full(len(fluid), FLUID, np.int8), np.full(len(walls), WALL, np.int8)]
                          + [np.full(len(p), SLIDE, np.int8) for p in slide_pts])
    body = np.concatenate([np.full(len(fluid) + len(walls), -1, np.int64)]
                          + [np.full(len(p), k, np.int64) for k, p in enumerate(slide_pts)])
    normal = np.zeros_like(x)
    a = len(fluid)
    normal[a:a + len(walls)] = geometry.wall_normals(walls, case.walls)[0]
    a += len(walls)
    for pts, outline in zip(slide_pts, outlines):
        normal[a:a + len(pts)] = geometry.wall_normals(pts, [outline])[0]
        a += len(pts)
    keep = (x[:, 0] >= window[0]) & (x[:, 0] < window[1])
    return x[keep], kind[keep], normal[keep], body[keep]


def global_ids(comm, x, kind):
    """Particle ids that do not depend on the rank count: the particles numbered by kind, then
    x, then y. The ranks hold disjoint x windows in rank order, so a particle's number is the
    count of its kind on lower ranks plus its place among this rank's. Returns the order that
    sorts the local particles so, and their ids in that order."""
    order = np.lexsort((x[:, 1], x[:, 0], kind))
    kind = kind[order]
    kinds = (FLUID, WALL, SLIDE)
    counts = np.array([int(np.sum(kind == k)) for k in kinds], dtype=np.int64)
    totals = comm.allreduce(counts)
    below = comm.exscan(counts)
    below = np.zeros(len(kinds), np.int64) if below is None else below
    gid = np.empty(len(kind), dtype=np.int64)
    for k, first in zip(kinds, np.concatenate([[0], np.cumsum(totals)[:-1]])):
        sel = kind == k
        gid[sel] = first + below[k] + np.arange(int(sel.sum()), dtype=np.int64)
    return order, gid


class Simulation:
    """State and time stepping of one run on one communicator."""

    def __init__(self, case, comm=MPI.COMM_WORLD, solver=None):
        from ..parallel.ppe_solver import PPESolver

        self.case = case
        self.comm = comm
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.dx = case.spacing_m
        self.h = case.h_m
        self.kernel = KERNEL_IDS[case.kernel]
        self.rho0 = case.density_kg_m3
        self.nu = case.kinematic_viscosity_m2_s
        self.nu_t_max = 0.0  # largest eddy viscosity of the last step (fluid.turbulence = "sps")
        self.g = np.array(case.gravity_m_s2)
        self.w_dx = w(self.dx, self.h, self.kernel)  # W at one spacing (the shifting's anti-clustering term)
        # Particles migrate only when one has strayed more than `stray_margin` out of its slab
        # (or every `migrate_every` steps): between migrations the owned set and its order are
        # fixed, so the PPE preconditioner can be reused (see PPESolver). The halo reaches the
        # kernel support at r* of particles that strayed and moved up to 0.3 h in the predictor.
        self.stray_margin = 0.5 * self.h
        self.migrate_every = 50
        self.halo_width = 2.0 * self.h + 0.6 * self.h + self.stray_margin
        self.steps_since_migration = 0
        self.speed_limited = 0  # particle-steps slowed by the max_speed_m_s valve
        self.pushed_out = 0  # particles put back by the push_out valve
        self.wall_crossings = 0  # particle-steps found behind a wall line or inside a slide
        self.fast_steps = 0  # fluid particle-steps faster than self.fast_speed
        self.fast_speed = case.fast_speed  # m/s, once: it depends on the case's water boxes only
        self.clamped = 0  # fluid particle-steps whose negative pressure was clamped to 0
        self.no_penetration = 0  # fluid particle-steps changed by the kinematic wall condition
        self.collisions = 0  # fluid particle-steps changed by the collision model
        self.timers = Timers()
        self.solver = solver or PPESolver(comm, case.petsc_options)
        self.t = case.start_s
        self.step_count = 0
        self.dt = case.dt_initial_s or min(case.dt_max_s, case.force_factor * math.sqrt(self.h / max(np.linalg.norm(self.g), 1e-12)))
        self.ppe_iterations = []
        self.x_range = (case.domain_box_m[0], case.domain_box_m[1])
        self.cuts = None
        self.owned = None
        from .slide import SlideMotion

        self.slides = [SlideMotion(sl, self.g) for sl in case.slides]
        self.slide_force = [(0.0, 0.0) for _ in case.slides]
        # the owned particles' positions r^{n+1} (before shifting), p^{n+1} and the corrector's
        # grad p of the last step, for the pressure probes (monitors.py); None before a step
        self.last_pressure_field = None
        self.n_fluid = self.n_boundary = 0
        self._pairs_hint = 0  # the last neighbour list's size (+5 %), to size the next one

    # ---------------------------------------------------------------------------------------
    def initialise(self):
        """Generate the particles: each rank makes those of one x window (O(N/P) memory), then
        the slabs are cut by work and the particles migrate to them."""
        with self.timers("startup"):
            comm = self.comm
            x, kind, normal, body = generate_particles(self.case, window=self._start_window())
            order, gid = global_ids(comm, x, kind)
            x, kind, normal, body = x[order], kind[order], normal[order], body[order]
            if self.case.realisation:
                fl = kind == FLUID
                x[fl] += realisation_offset(gid[fl], self.case.realisation, REALISATION_SCALE * self.dx)
            self.n_fluid = comm.allreduce(int(np.sum(kind == FLUID)))
            self.n_boundary = comm.allreduce(len(x)) - self.n_fluid
            mass = self.rho0 / lattice_kernel_sum(self.dx, self.h, self.kernel)
            self.particle_mass = mass
            n = len(x)

            # hydrostatic start: the still-water pressure under the top of each water box (the
            # warm start of the first PPE and the lagged pressure of the wall pairs' air test)
            p0 = np.zeros(n)
            gmag = float(np.linalg.norm(self.g))
            for wat in self.case.water:
                xa, xb, ya, yb = wat.box_m
                inbox = (kind == FLUID) & (x[:, 0] >= xa) & (x[:, 0] <= xb) & (x[:, 1] >= ya) & (x[:, 1] <= yb)
                p0[inbox] = np.maximum(p0[inbox], self.rho0 * gmag * (yb - x[inbox, 1]))
            v0 = np.zeros_like(x)
            wave = self.case.initial_wave
            if wave is not None:  # the solitary wave's velocity, hydrostatic under its surface
                from ..model.wave import elevation, velocity

                fl = kind == FLUID
                top = wave.still_level_m + elevation(wave, x[fl, 0])
                p0[fl] = np.maximum(p0[fl], self.rho0 * gmag * (top - x[fl, 1]))
                v0[fl] = velocity(wave, x[fl], gmag)
            self.owned = self._owned_from(dict(x=x, v=v0, acc=np.zeros((n, 2)), m=np.full(n, mass), p=p0,
                                               rho=np.full(n, self.rho0), kind=kind, gid=gid,
                                               fs=np.zeros(n, np.int8), nw=normal, body=body))

    def _start_window(self):
        """This rank's share of the x axis at start-up: windows holding equal counts of the water
        boxes' lattice (column by column, from the boxes alone: O(sqrt N)); the slabs are then
        cut by work (:meth:`_owned_from`). The outer ranks reach to infinity."""
        cols, rows = [], []
        for box in [w.box_m for w in self.case.water] + (
                [self.case.initial_wave.water_box_m] if self.case.initial_wave is not None else []):
            x0, x1, y0, y1 = box
            cols.append(geometry.lattice_columns(x0, x1, self.dx))
            rows.append(np.full(len(cols[-1]), max(y1 - y0, self.dx)))
        edges = np.full(self.size + 1, np.inf)
        edges[0] = -np.inf
        cols = np.concatenate(cols) if cols else np.zeros(0)
        if len(cols) and self.size > 1:
            order = np.argsort(cols, kind="stable")
            cum = np.cumsum(np.concatenate(rows)[order])
            for r in range(1, self.size):
                edges[r] = cols[order][min(int(np.searchsorted(cum, cum[-1] * r / self.size)), len(cols) - 1)]
        return edges[self.rank], edges[self.rank + 1]

    def _owned_from(self, arrays):
        """The particles held in ``arrays`` (a dict of STATE arrays, any of them on any rank)
        sent to the slabs that share the work equally."""
        fields = [np.asarray(arrays[k]) for k in STATE]
        self.cuts = balanced_cuts(self.comm, fields[0][:, 0], self.x_range, weights=self.work(fields[6]))
        return Owned(**dict(zip(STATE, migrate(self.comm, self.cuts, fields[0], fields))))

    # ---------------------------------------------------------------------------------------
    def checkpoint_data(self):
        """What a checkpoint holds: (global scalars, this rank's arrays, this rank's scalars,
        this rank's preconditioner rows or None). The global scalars are the same on every rank."""
        solver_scalars, csr = self.solver.reuse_state()
        glob = {
            "t": self.t, "step_count": self.step_count, "dt": self.dt,
            "steps_since_migration": self.steps_since_migration,
            "speed_limited": self.comm.allreduce(self.speed_limited),
            "pushed_out": self.comm.allreduce(self.pushed_out),
            "wall_crossings": self.comm.allreduce(self.wall_crossings),
            "fast_steps": self.comm.allreduce(self.fast_steps),
            "clamped": self.comm.allreduce(self.clamped),
            "no_penetration": self.comm.allreduce(self.no_penetration),
            "collisions": self.comm.allreduce(self.collisions),
            "nu_t_max": self.comm.allreduce(self.nu_t_max, op=MPI.MAX),  # the next dt's viscous limit
            "cuts": [float(c) for c in self.cuts],
            "ppe_iterations": [int(i) for i in self.ppe_iterations],
            "n_fluid": self.n_fluid, "n_boundary": self.n_boundary, "particle_mass": self.particle_mass,
            "slides": [{"state": m.state.as_array().tolist(), "peak_speed": getattr(m, "peak_speed", 0.0),
                        "stop_time": getattr(m, "stop_time", None), "force": list(f)}
                       for m, f in zip(self.slides, self.slide_force)],
        }
        arrays = {k: getattr(self.owned, k) for k in STATE}
        return glob, arrays, {"solver": solver_scalars}, csr

    def restore(self, folder):
        """Continue from checkpoint ``folder`` (instead of :meth:`initialise`), on the same or a
        different number of ranks."""
        from ..io.checkpoint import read_marker, read_rank
        from .slide import SlideState

        with self.timers("startup"):
            info = read_marker(folder)
            g = info["simulation"]
            self.t, self.step_count, self.dt = g["t"], g["step_count"], g["dt"]
            self.steps_since_migration = g["steps_since_migration"]
            self.speed_limited = g["speed_limited"] if self.rank == 0 else 0
            self.pushed_out = g.get("pushed_out", 0) if self.rank == 0 else 0
            self.wall_crossings = g.get("wall_crossings", 0) if self.rank == 0 else 0
            self.fast_steps = g.get("fast_steps", 0) if self.rank == 0 else 0
            self.clamped = g.get("clamped", 0) if self.rank == 0 else 0
            self.no_penetration = g.get("no_penetration", 0) if self.rank == 0 else 0
            self.collisions = g.get("collisions", 0) if self.rank == 0 else 0
            self.nu_t_max = g.get("nu_t_max", 0.0)
            self.ppe_iterations = list(g["ppe_iterations"])
            self.n_fluid, self.n_boundary, self.particle_mass = g["n_fluid"], g["n_boundary"], g["particle_mass"]
            for m, sl in zip(self.slides, g["slides"]):
                m.state = SlideState.from_array(sl["state"])
                m.peak_speed = sl["peak_speed"]
                if sl["stop_time"] is not None:
                    m.stop_time = sl["stop_time"]
            self.slide_force = [tuple(sl["force"]) for sl in g["slides"]]
            if info["n_ranks"] == self.size:
                arrays, attrs, csr = read_rank(folder, self.rank)
                self.cuts = np.array(g["cuts"])
                self.owned = Owned(**{k: arrays[k] for k in STATE})
                self.solver.restore(attrs["solver"], csr)
            else:
                # each rank reads the files of the old slabs that reach its window (with a margin
                # for particles that strayed from their slab since the last migration) and keeps
                # the window's particles: O(N/P) reading and memory; the slabs are then cut by work
                window = self._start_window()
                old_cuts = np.array(g["cuts"])
                reach = 4.0 * self.h
                parts = []
                for r in range(info["n_ranks"]):
                    if old_cuts[r] - reach >= window[1] or old_cuts[r + 1] + reach <= window[0]:
                        continue
                    arrays = read_rank(folder, r, solver_state=False)[0]
                    keep = (arrays["x"][:, 0] >= window[0]) & (arrays["x"][:, 0] < window[1])
                    parts.append({k: arrays[k][keep] for k in STATE})
                    del arrays
                self.owned = self._owned_from({k: np.concatenate([p[k] for p in parts]) for k in STATE})
                self.steps_since_migration = 0
                found = self.comm.allreduce(self.owned.n_local)
                if found != self.n_fluid + self.n_boundary:
                    raise RuntimeError(f"checkpoint {folder}: {found} particles read of "
                                     f"{self.n_fluid + self.n_boundary}; a particle lay further than "
                                     f"{reach:.3g} m outside its slab")
                self.solver.restore({"setups": 0, "fallbacks": 0, "since_setup": None})
        return info

    def global_counts(self):
        o = self.owned
        return (self.comm.allreduce(int(np.sum(o.kind == FLUID))), self.comm.allreduce(o.n_local))

    # ---------------------------------------------------------------------------------------
    @staticmethod
    def work(kind):
        """Relative cost of a particle for load balance: boundary particles skip the viscous
        term, have no PPE row and no shifting (measured: about a quarter of a fluid particle)."""
        return np.where(kind == FLUID, 1.0, 0.25)

    def _rebalance_and_migrate(self):
        """Migrate (and recut if unbalanced) when needed; returns True if the owned set changed."""
        o = self.owned
        lo, hi = self.cuts[self.rank], self.cuts[self.rank + 1]
        stray = float(np.max(np.maximum(lo - o.x[:, 0], o.x[:, 0] - hi), initial=-np.inf))
        stray = self.comm.allreduce(stray, op=MPI.MAX)
        first = self.step_count == 0
        if not first and stray <= self.stray_margin and self.steps_since_migration < self.migrate_every:
            self.steps_since_migration += 1
            return False
        work = self.work(o.kind)
        if self.size > 1 and imbalance(self.comm, float(work.sum())) > self.case.rebalance_threshold:
            self.cuts = balanced_cuts(self.comm, o.x[:, 0], self.x_range, weights=work)
        o.replace(migrate(self.comm, self.cuts, o.x, o.arrays()))
        self.steps_since_migration = 0
        return True

    def step(self, dt):
        """Advance the owned particles by one step of ``dt`` seconds: the stages of the method
        (module docstring), each one method below."""
        reordered = self._migrate()
        s = _StepData(dt=dt, fluid=self.owned.kind == FLUID)
        s.t_wall, s.t_slide = self._response_times(s.fluid)
        self._move_slides(s)
        self._neighbours_at_rn(s)
        self._predict(s)
        self._geometry_at_r_star(s)
        self._solve_pressure(s, reordered)
        self._correct(s)
        self._shift(s)
        self._keep_out_of_walls(s)
        self._detect_and_guard(s)
        self._commit(s)
        self._check_health()

    def _response_times(self, fluid):
        """The times over which the fixed walls and the slides' faces answer a fluid particle's
        approach (:func:`isph_mpi.physics.ppe.extension_dp`): ``C h / max(u_max, sqrt(g h))``
        with C = ``solver.wall_response_cfl`` and ``solver.slide_response_cfl`` (``u_max`` the
        fastest fluid particle, all ranks); 0 (one step) where C is 0. Without the ``sqrt(g h)``
        a tank at rest had a response time of seconds and drifted (still tank: 10.9 Pa RMS,
        0.045 m/s after 2 s). A slide at rest answers within the step (:meth:`_solve_pressure`):
        a wedge held in still water with C = 0.2 on its faces set the water at its acute
        corners moving, 0.23 m/s after 0.3 s (0.05 m/s with the one-step response).

        Measured and not kept: the stopped wedge answering over the slides' CFL-0.2 time too.
        Heinrich at 2 cm, means of three starts (``--realisation`` 0-2), CFL 0.2 against 0.1,
        gauge RMS over 3 s at x = 3 / 4 / 5 m: 3.7 / 1.0 / 0.6 mm against a spread of the starts
        of about 3.2 / 1.2 / 0.9 mm (as is: 4.7 / 1.1 / 0.6 against 2.7 / 1.1 / 0.9); with the
        fixed walls at C = 0.2 as well, 3.5 / 1.1 / 0.7 against 2.6 / 1.1 / 0.8. Three starts
        cannot tell these from the spread."""
        c_wall = self.case.wall_response_cfl
        c_slide = self.case.slide_response_cfl if self.slides else 0.0
        if c_wall <= 0 and c_slide <= 0:
            return 0.0, 0.0
        v = self.owned.v[fluid]
        u_max = self.comm.allreduce(float(np.sqrt(np.max(np.sum(v * v, axis=1)))) if len(v) else 0.0, op=MPI.MAX)
        t = self.h / max(u_max, math.sqrt(float(np.linalg.norm(self.g)) * self.h))
        return c_wall * t, c_slide * t

    # the stages of one step ------------------------------------------------------------------
    def _migrate(self):
        """1. Particles to the slab that owns them; True if the owned set changed."""
        with self.timers("communication"):
            return self._rebalance_and_migrate()

    def _move_slides(self, s):
        """Slide kinematics at t + dt (prescribed, or free from the last fluid force)."""
        o = self.owned
        s.slide_moves = []
        for k, motion in enumerate(self.slides):
            s_old = motion.state.s
            st = motion.advance(self.t, s.dt, self.slide_force[k])
            sel = o.body == k
            o.acc[sel] = st.a * motion.t_hat
            s.slide_moves.append((sel, (st.s - s_old) * motion.t_hat, st.v * motion.t_hat))

    def _neighbours_at_rn(self, s):
        """2. Halo exchange and neighbour lists at r^n; the density's wall part at r^n."""
        o, T = self.owned, self.timers
        n = o.n_local
        with T("communication"):
            s.halo = Halo(self.comm, self.cuts, o.x, self.halo_width)
            hx, hv, hm, hrho, hkind, hacc, hnw = s.halo.exchange([o.x, o.v, o.m, o.rho, o.kind, o.acc, o.nw])
        s.x_all = np.concatenate([o.x, hx])
        s.v_all = np.concatenate([o.v, hv])
        s.m_all = np.concatenate([o.m, hm])
        s.rho_all = np.concatenate([o.rho, hrho])
        s.kind_all = np.concatenate([o.kind, hkind])
        # g - a of every boundary particle (the Neumann pairs); unused for fluid entries
        s.g_minus_a = self.g - np.concatenate([o.acc, hacc])
        s.nw_all = np.concatenate([o.nw, hnw])
        s.n_all = len(s.x_all)
        with T("neighbours"):
            ptr, idx, s.pw, s.pf = build_pairs(s.x_all, n, s.n_all, self.h, self.kernel, self._pairs_hint, s.kind_all)
        with T("density"):
            # wall part of the density at r^n: the predictor's own displacement of particle i
            # towards a wall is answered by the wall rows of the PPE, not by the density source
            rho_fluid_n, s.rho_wall_n = density_split(s.m_all, s.kind_all, ptr, idx, n, s.pw)
            s.rho_n = rho_fluid_n + s.rho_wall_n
        # The fluid is incompressible: 1/rho in the PPE, the corrector and the particle volumes
        # is 1/rho0. The kernel sum rho* (low under the free surface, where the kernel is
        # truncated) only measures compression, in the density source.
        s.rho_c = np.full(s.n_all, self.rho0)
        s.ptr, s.idx = ptr, idx

    def _predict(self, s):
        """3. u* = u^n + dt (g + nu lap u^n) and the collisions of close pairs, r* = r^n + dt u*
        (slides: their own motion)."""
        o, c, T = self.owned, self.case, self.timers
        n, dt = o.n_local, s.dt
        nu_t_all = np.zeros(s.n_all)
        if c.turbulence == "sps":
            with T("predictor"):
                # uncorrected gradient at r^n (the correction matrices exist at r* only)
                no_correction = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
                grad_u_n = velocity_gradient(s.x_all, s.v_all, s.m_all, s.rho_c, no_correction, s.ptr, s.idx, n, s.pf)
                nu_t = eddy_viscosity(grad_u_n, o.kind, c.smagorinsky_coefficient * self.dx)
            with T("communication"):
                (hnu,) = s.halo.exchange([nu_t])
            nu_t_all = np.concatenate([nu_t, hnu])
            self.nu_t_max = float(nu_t.max()) if n else 0.0
        with T("predictor"):
            if self.nu > 0 or c.turbulence == "sps" or c.artificial_viscosity > 0:
                visc = viscous_acceleration(s.x_all, s.v_all, s.m_all, s.rho_all, s.kind_all, s.ptr, s.idx, n,
                                            s.pf, self.h, self.nu, nu_t_all, c.artificial_viscosity,
                                            10.0 * 0.5 * self.fast_speed, self.rho0)
            else:
                visc = np.zeros((n, 2))
            s.v_star = o.v.copy()
            s.v_star[s.fluid] += dt * (self.g + visc[s.fluid])
            if c.collision_distance > 0:
                # inelastic collisions of approaching close pairs at r^n (physics/collision.py);
                # gravity cancels in the relative velocities, so u^n serves for u*
                dv, changed = collision_velocity_change(s.x_all, s.v_all, s.m_all, s.kind_all, s.nw_all, s.ptr,
                                                        s.idx, n, c.collision_distance * self.dx,
                                                        c.collision_restitution)
                s.v_star += dv  # zero for walls and slides
                self.collisions += changed
            for sel, _, vel in s.slide_moves:
                s.v_star[sel] = vel
            s.x_star = o.x + dt * s.v_star
            for sel, disp, _ in s.slide_moves:
                s.x_star[sel] = o.x[sel] + disp  # rigid: exactly the slide's displacement
        s.x_all = s.v_all = s.rho_all = None  # the r^n fields with their halo are done with

    def _geometry_at_r_star(self, s):
        """4-5. Halo refresh of r*, u*; neighbours, density rho*, free surface and kernel
        correction at r*; the PETSc numbering of the fluid rows."""
        o, c, T = self.owned, self.case, self.timers
        n, rho0 = o.n_local, self.rho0
        with T("communication"):
            hxs, hvs = s.halo.exchange([s.x_star, s.v_star])
        s.xs_all = np.concatenate([s.x_star, hxs])
        s.vs_all = np.concatenate([s.v_star, hvs])
        with T("neighbours"):
            s.ptr = s.idx = s.pw = s.pf = None  # the lists at r^n are done with
            s.ptr, s.idx, s.pw, s.pf = build_pairs(s.xs_all, n, s.n_all, self.h, self.kernel, self._pairs_hint, s.kind_all)
            self._pairs_hint = int(1.05 * len(s.idx)) + 64
        with T("density"):
            # one pass over the pairs at r*: also the divergence and gradient of u* and the
            # shifting's concentration gradient
            (rho_fluid_star, s.div_r, s.fs, s.L, s.normal, s.weight, s.div_u, s.grad_u_star,
             s.grad_c) = density_geometry(s.xs_all, s.vs_all, s.m_all, s.kind_all, s.ptr, s.idx, n, s.pw, s.pf, rho0,
                                          c.free_surface_threshold, c.surface_transition, self.w_dx)
            s.rho = rho_fluid_star + s.rho_wall_n
            s.rho[~s.fluid] = rho0
            depth = 0.5 * self.dx if c.surface_pressure == "depth" else 0.0
            p_surf = surface_pressure(s.normal, self.g, s.fs, s.weight, o.kind, n, rho0, depth)
            s.n_rows = int(s.fluid.sum())
            s.row_start = self.comm.exscan(s.n_rows) or 0
            col = np.full(n, -1, dtype=np.int64)
            col[s.fluid] = s.row_start + np.arange(s.n_rows, dtype=np.int64)
        with T("communication"):
            hfs, hcol, hps = s.halo.exchange([s.fs, col, p_surf])
        s.fs_all = np.concatenate([s.fs, hfs])
        s.col_all = np.concatenate([col, hcol])
        s.p_surf_all = np.concatenate([p_surf, hps])
        s.near_surface = near_free_surface(s.kind_all, s.fs_all, s.ptr, s.idx, n)

    def density_relaxation_alpha(self, dt):
        """Fraction of a density error the blend source removes in a step of ``dt``.

        ``per_step`` (default): ``blend_alpha`` every step. Its velocity, about eps h alpha / dt
        for a density error eps, grows as the step shrinks. ``time_scale``: ``min(dt / tau,
        blend_alpha)`` with the fixed time ``tau = solver.density_relaxation_time_factor *
        sqrt(h / |g|)``, whose velocity eps h / tau does not. ``none``: 0.

        Measured on Heinrich at 2 cm to 3 s with no safety valve (gauge RMS differences at
        x = 3 / 4 / 5 m): ``time_scale`` against ``per_step`` at CFL 0.2 differ by 0.8 / 0.4 /
        0.1 mm to 1.5 s and 5.5 / 2.1 / 1.5 mm to 3 s. Halving the step (CFL 0.1, dt_max 2.5 ms)
        moves the gauges by 3.3 / 1.8 / 0.8 mm to 1.5 s with ``time_scale`` and 2.3 / 1.5 / 0.8 mm
        with ``per_step``, and both halved-step runs go unstable at t = 2.2 s (spray, the step
        collapsing below 1e-8 s). The density term is not what makes the splash depend on the
        step, so the default stays ``per_step``. (Those runs predate the collision model; with it,
        CFL 0.1 at 2 cm runs to 3 s, and its gauges differ from CFL 0.2 by 2.0 / 1.4 / 0.8 mm
        RMS to 1.5 s and 8.2 / 2.3 / 1.7 mm to 3 s.)

        The density term is not what makes the gauges depend on the step, nor the clamp or the
        collisions; the slide faces' one-step response is (``solver.slide_response_cfl``,
        :func:`isph_mpi.physics.ppe.extension_dp`). Heinrich at 2 cm to 1.5 s,
        CFL 0.2 against 0.1, with the slide's velocity Verlet step and the one-step response
        (gauge RMS differences at x = 3 / 4 / 5 m): 1.97 / 1.29 / 0.67 mm; without the negative-pressure clamp
        1.71 / 0.95 / 0.49; without density relaxation (``none``) 3.40 / 1.71 / 0.70; without
        the collision model 4.74 / 1.36 / 1.31 (and the CFL 0.1 run goes unstable at 1.39 s).
        In each, the leading crest at x = 3 m is 0.15-0.29 cm lower at CFL 0.1.
        """
        c = self.case
        if c.density_relaxation == "none":
            return 0.0
        if c.density_relaxation == "per_step":
            return c.blend_alpha
        tau = c.density_relaxation_time_factor * math.sqrt(self.h / float(np.linalg.norm(self.g)))
        return min(dt / tau, c.blend_alpha)

    def _solve_pressure(self, s, reordered):
        """6. PPE rows of the owned fluid particles -> one PETSc solve for p^{n+1}."""
        o, c, T = self.owned, self.case, self.timers
        n, dt, rho0 = o.n_local, s.dt, self.rho0
        with T("ppe_assembly"):
            # each boundary particle's response time (0: one step): the fixed walls', and the
            # slides' faces while their slide moves (a slide at rest answers within the step)
            moving = (s.kind_all == SLIDE) & np.any(s.vs_all != 0.0, axis=1)
            s.t_resp = np.where(moving, s.t_slide, np.where(s.kind_all == WALL, s.t_wall, 0.0))
            # the faces of a moving slide take the fluid's own tangential gradient if the case asks
            s.own_tangent = (moving & (c.slide_tangential_gradient == "fluid")).astype(np.int8)
            div_u = s.div_u if c.ppe_source != "density_invariant" else np.zeros(n)
            neg_src = ppe_rhs_source(s.rho, s.rho_n, div_u, s.div_r, s.kind_all, s.near_surface, n, rho0, dt,
                                     SOURCE_IDS[c.ppe_source], self.density_relaxation_alpha(dt))
            rows, rhs = assemble_ppe(
                s.xs_all, s.m_all, s.rho_c, s.kind_all, s.fs_all, s.col_all, s.p_surf_all, neg_src, s.g_minus_a,
                s.vs_all, s.nw_all, dt, rho0 * (self.g - o.acc), s.weight, s.ptr, s.idx, n, s.pf, self.h, rho0,
                s.t_resp, s.own_tangent, s.row_start)
        with T("ppe_solve"):
            p_fluid, its, reason = self.solver.solve(s.n_rows, rows, rhs, o.p[s.fluid], same_ordering=not reordered)
            s.p = np.zeros(n)
            # no tension: gauge pressure below 0 would pull particles together (tensile
            # instability); an impact that rebounds made -14 kPa pockets and blew up without this
            # before the collision model. With it, every quick validation case runs through
            # with the clamp off as well (volume: Koshizuka & Oka -0.5 % against +0.9 %, Buchner
            # -0.4 / -0.5 %, Lobovsky +0.2 / -0.0 %, 1 m x 2 m -0.9 / -0.9 %; Heinrich 2 cm
            # gauges within 0.3 mm to 1.5 s), but the probes get noisier (Lobovsky p1 peak 16
            # against 4.9, Buchner plateau 0.16 against 0.20), so the default stays on
            if c.clamp_negative_pressure:
                self.clamped += int(np.sum(p_fluid < 0.0))
                p_fluid = np.maximum(p_fluid, 0.0)
            s.p[s.fluid] = p_fluid
        self.ppe_iterations.append(its)
        if reason < 0:
            raise RunFailure("ppe", f"PPE did not converge (PETSc reason {reason}, {its} iterations) "
                             f"at step {self.step_count + 1}, t = {self.t + dt:.6g} s")

    def _correct(self, s):
        """7. u^{n+1} = u* - dt grad p / rho0, r^{n+1} = r^n + dt (u^{n+1} + u^n)/2; boundary
        pressures and the fluid force on each slide."""
        o, c, T = self.owned, self.case, self.timers
        n, dt, rho0 = o.n_local, s.dt, self.rho0
        with T("communication"):
            (hp,) = s.halo.exchange([s.p])
        s.p_all = np.concatenate([s.p, hp])
        with T("corrector"):
            gp = pressure_gradient(s.xs_all, s.m_all, s.rho_c, s.p_all, s.kind_all, s.g_minus_a, s.vs_all, s.nw_all,
                                   dt, s.L, s.ptr, s.idx, n, s.pf, rho0,
                                   GRADIENT_IDS[c.pressure_gradient], s.near_surface, self.dx, s.t_resp,
                                   s.own_tangent)
            s.v_new = s.v_star.copy()
            s.v_new[s.fluid] -= dt * gp[s.fluid] / rho0
            s.x_new = o.x.copy()
            s.x_new[s.fluid] += 0.5 * dt * (s.v_new[s.fluid] + o.v[s.fluid])
            self.last_pressure_field = (s.x_new.copy(), s.p, gp)
            s.p = boundary_pressure(s.xs_all, s.p_all, s.kind_all, s.g_minus_a, s.vs_all, s.nw_all, dt, s.ptr, s.idx,
                                    n, s.pw, rho0, s.t_resp, s.own_tangent)
            for sel, _, _ in s.slide_moves:
                s.x_new[sel] = s.x_star[sel]
                s.v_new[sel] = s.v_star[sel]
        if self.slides:
            with T("slide"):
                lo, hi = self.cuts[self.rank], self.cuts[self.rank + 1]
                for k, motion in enumerate(self.slides):
                    t_resp = s.t_slide if motion.state.v != 0.0 else 0.0
                    own = c.slide_tangential_gradient == "fluid" and motion.state.v != 0.0
                    f = body_pressure_force(motion, s.xs_all, s.p_all, s.vs_all, s.kind_all, self, dt, lo, hi, t_resp,
                                            s.g_minus_a, own)
                    self.slide_force[k] = tuple(self.comm.allreduce(np.asarray(f), op=MPI.SUM))

    def _shift(self, s):
        """8. Fickian shifting of r^{n+1}, with a Taylor correction of u^{n+1}."""
        c = self.case
        if c.shifting_coefficient <= 0:
            return
        n = self.owned.n_local
        with self.timers("shifting"):
            dr = shifting_displacement(s.grad_c, s.v_new, s.kind_all, s.near_surface, s.normal, n, self.h, self.dx,
                                       s.dt, c.shifting_coefficient, c.shifting_max_fraction, s.xs_all, s.nw_all, s.ptr,
                                       s.idx, c.shifting_surface == "tangential")
            s.x_new += dr
            s.v_new += np.einsum("iab,ib->ia", s.grad_u_star, dr)

    def _keep_out_of_walls(self, s):
        """8b. The kinematic wall condition (``solver.wall_no_penetration``, see
        :mod:`isph_mpi.physics.no_penetration`): fluid closer than dx to a boundary particle
        loses its approaching normal velocity and displacement; counted."""
        if not self.case.wall_no_penetration:
            return
        with self.timers("corrector"):
            self.no_penetration += remove_wall_approach(self.owned.x, s.x_new, s.v_new, s.xs_all, s.vs_all,
                                                        s.kind_all, s.nw_all, s.ptr, s.idx, self.owned.n_local,
                                                        self.dx, s.dt)

    def _detect_and_guard(self, s):
        """9. Detectors, always on: fluid behind a wall line or inside a slide (``wall_crossings``)
        and fluid faster than ``case.fast_speed`` (``fast_particle_steps``). The safety valves
        (``solver.push_out``, ``solver.max_speed_m_s``), off unless a case asks, act on what the
        detectors find; every action is counted in summary.json."""
        c = self.case
        with self.timers("detectors"):
            near_wall = s.fluid & (s.rho_wall_n > 0)  # a boundary particle within 2h at r^n
            if near_wall.any():
                d = geometry.signed_wall_distance(s.x_new[near_wall], c.walls)
                self.wall_crossings += int(np.sum(d < 0.0))
                if c.push_out:
                    # no water more than dx/4 behind a wall line (see geometry.push_out_of_walls)
                    xn, vn, moved = geometry.push_out_of_walls(s.x_new[near_wall], s.v_new[near_wall], c.walls,
                                                               0.25 * self.dx, 0.25 * self.dx, distance=d)
                    s.x_new[near_wall], s.v_new[near_wall] = xn, vn
                    self.pushed_out += int(moved.sum())
            for motion in self.slides:
                st = motion.state
                poly = motion.polygon + st.s * motion.t_hat
                lo, hi = poly.min(axis=0), poly.max(axis=0)
                near = s.fluid & np.all((s.x_new >= lo) & (s.x_new <= hi), axis=1)
                if not near.any():
                    continue
                self.wall_crossings += int(np.sum(geometry.inside_polygon(s.x_new[near], poly)))
                if c.push_out:
                    # no water inside a slide (see geometry.push_out_of_polygon)
                    xn, vn, moved = geometry.push_out_of_polygon(s.x_new[near], s.v_new[near], poly,
                                                                 st.v * motion.t_hat, 0.5 * self.dx)
                    s.x_new[near], s.v_new[near] = xn, vn
                    self.pushed_out += int(moved.sum())
            speed = np.hypot(s.v_new[:, 0], s.v_new[:, 1])
            self.fast_steps += int(np.sum(s.fluid & (speed > self.fast_speed)))
            if c.max_speed_m_s > 0:
                # safety valve for spray: a fluid particle faster than solver.max_speed_m_s is
                # slowed to it (counted in summary.json as speed_limited_particle_steps)
                fast = s.fluid & (speed > c.max_speed_m_s)
                if fast.any():
                    s.v_new[fast] *= (c.max_speed_m_s / speed[fast])[:, None]
                    self.speed_limited += int(fast.sum())

    def _commit(self, s):
        """10. The new state becomes the owned state; the clock moves on."""
        o = self.owned
        acc = np.where(s.fluid[:, None], (s.v_new - o.v) / s.dt, o.acc)
        o.replace([s.x_new, s.v_new, acc, o.m, s.p, s.rho, o.kind, o.gid, s.fs, o.nw, o.body])
        self.t += s.dt
        self.step_count += 1

    # ---------------------------------------------------------------------------------------
    def _check_health(self):
        o = self.owned
        x0, x1, y0, y1 = self.case.domain_box_m
        bad = 0
        where_x = None
        if not (np.all(np.isfinite(o.x)) and np.all(np.isfinite(o.v)) and np.all(np.isfinite(o.p))):
            bad = 1
        else:
            out = (o.x[:, 0] < x0) | (o.x[:, 0] > x1) | (o.x[:, 1] < y0) | (o.x[:, 1] > y1)
            if out.any():
                bad = 2
                k = int(np.flatnonzero(out)[0])
                where_x = (int(o.gid[k]), float(o.x[k, 0]), float(o.x[k, 1]), float(o.v[k, 0]), float(o.v[k, 1]))
        bad = self.comm.allreduce(bad, op=MPI.MAX)
        culprits = [w for w in self.comm.allgather(where_x) if w] if bad == 2 else []
        where = f"at step {self.step_count}, t = {self.t:.6g} s"
        if bad == 1:
            raise RunFailure("nan", f"non-finite position, velocity or pressure {where}; lower time.cfl or time.dt_max_s")
        if bad == 2:
            g, px, py, vx, vy = culprits[0]
            raise RunFailure("left_domain", f"particle {g} left domain.box_m at ({px:.4g}, {py:.4g}) m with velocity "
                             f"({vx:.3g}, {vy:.3g}) m/s {where}; the run went unstable or the box is too small")

    def next_dt(self):
        """Adaptive step: min(CFL h/u_max, C_v h^2/(nu + nu_t,max), C_F sqrt(h/a_max), C_p h/sqrt(p_max/rho0), dt_max).

        The pressure limit belongs to the symmetric pressure gradient: its pair force grows with
        the pressure itself, not with its difference, so a particle displaced by e from its
        neighbours is pushed back at a frequency of about sqrt(p/rho0)/h; a step longer than
        that overshoots (the still tank at dx = 2 cm, p = 9.8 kPa, blew up in 8 steps at
        dt = 0.01 s and was still at dt = 0.005 s, C_p = 0.6). ``time.pressure_factor`` C_p = 0.5.
        """
        c = self.case
        o = self.owned
        fl = o.kind == FLUID
        u_max = float(np.sqrt(np.max(np.sum(o.v[fl] ** 2, axis=1)))) if fl.any() else 0.0
        a_max = float(np.sqrt(np.max(np.sum(o.acc[fl] ** 2, axis=1)))) if fl.any() else 0.0
        p_max = float(np.max(o.p[fl])) if fl.any() else 0.0
        peaks = np.array([u_max, a_max, p_max, self.nu_t_max])
        self.comm.Allreduce(MPI.IN_PLACE, peaks, op=MPI.MAX)
        u_max, a_max, p_max, nu_t_max = peaks
        a_max = max(a_max, float(np.linalg.norm(self.g)))
        dt = c.dt_max_s
        if c.pressure_gradient == "symmetric" and p_max > 0:
            dt = min(dt, c.pressure_factor * self.h / math.sqrt(p_max / self.rho0))
        if u_max > 0:
            dt = min(dt, c.cfl * self.h / u_max)
        if self.nu + nu_t_max > 0:
            dt = min(dt, c.viscous_factor * self.h ** 2 / (self.nu + nu_t_max))
        if a_max > 0:
            dt = min(dt, c.force_factor * math.sqrt(self.h / a_max))
        dt = min(dt, 1.25 * self.dt)  # gentle growth
        if dt < c.dt_min_s:
            raise RunFailure("dt_floor", f"time step {dt:.3g} s fell below time.dt_min_s = {c.dt_min_s:.3g} s "
                             f"at step {self.step_count}, t = {self.t:.6g} s; the flow went unstable")
        self.dt = dt
        return dt

    # ---------------------------------------------------------------------------------------
    def with_halo(self, extra=(), width=None):
        """Positions, masses and kinds (and the owned arrays ``extra``) of the owned particles
        and a halo ``width`` wide (2h by default; for diagnostics)."""
        o = self.owned
        halo = Halo(self.comm, self.cuts, o.x, 2.0 * self.h if width is None else width)
        fields = [o.x, o.m, o.kind, *extra]
        return [np.concatenate([f, hf]) for f, hf in zip(fields, halo.exchange(fields))]

    def fluid_volume(self):
        """Fluid volume (m^2 per unit width), the first of :meth:`fluid_measure`."""
        return self.fluid_measure()[0]

    def fluid_measure(self):
        """``(volume, drops)``, all ranks: the area of the water on a raster of spacing dx/4
        (:func:`isph_mpi.physics.indicator.wet_points`: where the fluid indicator is at least
        1/2, and the own square of each drop outside that region), and the number of those
        drops (fluid particles whose own indicator is below 1/2). Each rank rasters its own
        slab, with a halo wide enough for the drops' squares and their own indicator."""
        from ..physics.indicator import wet_points

        x_all, m_all, k_all = self.with_halo(width=2.0 * self.h + self.dx)
        fl = k_all == FLUID
        area, drops = 0.0, 0
        if fl.any():
            step = 0.25 * self.dx
            x0 = self.case.domain_box_m[0]
            lo = max(self.cuts[self.rank], x_all[fl, 0].min() - 2 * self.h)
            hi = min(self.cuts[self.rank + 1], x_all[fl, 0].max() + 2 * self.h)
            i0 = int(np.ceil((lo - x0) / step - 0.5))
            i1 = int(np.ceil((hi - x0) / step - 0.5))
            gx = x0 + (np.arange(i0, max(i1, i0)) + 0.5) * step
            y_lo = x_all[fl, 1].min() - 2 * self.h
            gy = y_lo + (np.arange(int((x_all[fl, 1].max() + 2 * self.h - y_lo) / step) + 1) + 0.5) * step
            if len(gx):
                pts = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
                wet, drop = wet_points(pts, x_all, m_all, k_all, len(x_all), self.h, self.kernel, self.rho0)
                area = float(np.sum(wet)) * step * step
                drops = int(np.sum(drop[:self.owned.n_local]))  # the owned particles come first
        return self.comm.allreduce(area), self.comm.allreduce(drops)

    def total_mass(self):
        o = self.owned
        return self.comm.allreduce(float(np.sum(o.m[o.kind == FLUID])))
