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
from typing import ClassVar, NamedTuple

import numpy as np
from mpi4py import MPI

from ..io.checkpoint import read_marker, read_rank
from ..model import geometry
from ..model.wave import crest_particles, elevation, velocity
from ..parallel.decomposition import Halo, balanced_cuts, imbalance, migrate
from ..physics.collision import collision_velocity_change
from ..physics.density import density_geometry, density_split, near_free_surface
from ..physics.indicator import wet_points
from ..physics.bundles import Pairs, Particles, PPEInputs, WallResponse
from ..physics.kernels import KERNEL_IDS, lattice_kernel_sum, w
from ..physics.kinds import FLUID, SLIDE, WALL
from ..physics.neighbours import build_pairs
from ..physics.no_penetration import remove_wall_approach
from ..physics.ppe import SOURCE_IDS, assemble_ppe, boundary_pressure, ppe_rhs_source, surface_pressure
from ..physics.pressure_gradient import GRADIENT_IDS, pressure_gradient, velocity_gradient
from ..physics.shifting import Shifting, shifting_displacement
from ..physics.viscosity import eddy_viscosity, viscous_acceleration
from .slide import SlideMotion, SlideState, body_pressure_force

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
        """Number of owned particles."""
        return len(self.m)

    def arrays(self):
        """The per-particle arrays in the order of :data:`STATE`."""
        return [getattr(self, k) for k in STATE]

    def replace(self, arrays):
        """Set the per-particle arrays from ``arrays``, in the order of :data:`STATE`."""
        for k, a in zip(STATE, arrays):
            setattr(self, k, a)


def extend_with_halo(halo, fields):
    """Each owned array of ``fields`` followed by its halo values: one exchange for all."""
    return [np.concatenate([f, h]) for f, h in zip(fields, halo.exchange(fields))]


class Frame(NamedTuple):
    """The owned particles followed by their halo at one configuration (r^n or r*)."""

    halo: Halo
    particles: Particles  # owned + halo (physics/bundles.py)
    g_minus_a: np.ndarray  # (n_all, 2) g minus each particle's acceleration at r^n, m/s^2
    pairs: Pairs | None  # the owned particles' neighbour pairs at this configuration


class SlideMove(NamedTuple):
    """One slide's step: which owned particles are its own, their displacement and velocity."""

    sel: np.ndarray  # (n_local,) bool
    displacement: np.ndarray  # (2,) m
    velocity: np.ndarray  # (2,) m/s


class PPERows(NamedTuple):
    """The PETSc numbering of the PPE: a row per owned fluid particle."""

    n_rows: int  # rows on this rank
    row_start: int  # this rank's first global row
    col: np.ndarray  # (n_local,) int64, each owned particle's global row, -1 for boundary particles


class SurfaceGeometry(NamedTuple):
    """What one pass over the pairs at r* measures (physics/density.py), owned unless ``_all``."""

    rho: np.ndarray  # (n_local,) rho*: kernel sum at r* plus the wall part at r^n; rho0 off the fluid
    div_r: np.ndarray  # (n_local,) divergence of position (free-surface test)
    fs: np.ndarray  # (n_local,) int8 free-surface flag
    L: np.ndarray  # (n_local, 2, 2) kernel-gradient correction matrices
    normal: np.ndarray  # (n_local, 2) free-surface normal
    weight: np.ndarray  # (n_local,) surface transition weight
    div_u: np.ndarray  # (n_local,) div u*
    grad_u_star: np.ndarray  # (n_local, 2, 2) grad u*
    grad_c: np.ndarray  # (n_local, 2) concentration gradient (shifting)
    fs_all: np.ndarray  # (n_all,) the free-surface flags with the halo's
    col_all: np.ndarray  # (n_all,) the PPE row numbers with the halo's
    p_surf_all: np.ndarray  # (n_all,) the surface (Dirichlet) pressure with the halo's
    near_surface: np.ndarray  # (n_local,) int8, within the support of a surface particle


@dataclass
class Counters:
    """What the detectors found and the props and safety valves changed on this rank, in
    particle-steps (``pushed_out``: particles). The checkpoint, the restart and the summary
    iterate over :data:`SUMMARY_KEYS`."""

    speed_limited: int = 0  # slowed by the solver.max_speed_m_s valve
    pushed_out: int = 0  # put back by the solver.push_out valve
    wall_crossings: int = 0  # fluid found behind a wall line or inside a slide
    clamped: int = 0  # fluid whose negative pressure was clamped to 0
    no_penetration: int = 0  # fluid changed by the kinematic wall condition
    collisions: int = 0  # fluid changed by the collision model
    collision_energy: float = 0.0  # kinetic energy the collision model removed, J per m of width
    fast_steps: int = 0  # fluid faster than Simulation.fast_speed

    #: each counter's key in summary.json
    SUMMARY_KEYS: ClassVar[dict] = {
        "speed_limited": "speed_limited_particle_steps", "pushed_out": "pushed_out_of_walls_and_slides",
        "wall_crossings": "wall_crossings", "clamped": "negative_pressure_clamped_particle_steps",
        "no_penetration": "no_penetration_particle_steps", "collisions": "collision_particle_steps",
        "collision_energy": "collision_energy_removed_J_per_m", "fast_steps": "fast_particle_steps"}

    def totals(self, comm):
        """{counter: sum over the ranks of ``comm``} (collective)."""
        return {name: comm.allreduce(getattr(self, name)) for name in self.SUMMARY_KEYS}


class Timers:
    """Seconds spent per phase: ``with timers("ppe_solve"): ...`` adds the block's wall time."""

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
        from ..parallel.ppe_solver import PPESolver  # imports petsc4py, which the caller initialises first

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
        self.counters = Counters()
        self.fast_speed = case.fast_speed  # m/s, once: it depends on the case's water boxes only
        self.timers = Timers()
        self.solver = solver or PPESolver(comm, case.petsc_options)
        self.t = case.start_s
        self.step_count = 0
        self.dt = case.dt_initial_s or min(case.dt_max_s, case.force_factor * math.sqrt(self.h / max(np.linalg.norm(self.g), 1e-12)))
        self.ppe_iterations = []
        self.x_range = (case.domain_box_m[0], case.domain_box_m[1])
        self.cuts = None
        self.owned = None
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
        for box in [water.box_m for water in self.case.water] + (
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
            **self.counters.totals(self.comm),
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
        with self.timers("startup"):
            info = read_marker(folder)
            g = info["simulation"]
            self.t, self.step_count, self.dt = g["t"], g["step_count"], g["dt"]
            self.steps_since_migration = g["steps_since_migration"]
            # the run's totals continue on rank 0
            self.counters = Counters(**{k: g.get(k, 0) for k in Counters.SUMMARY_KEYS}) if self.rank == 0 else Counters()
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
        """``(fluid particles, all particles)`` over all ranks."""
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
        (module docstring), in order. Each stage takes what it reads and returns what it makes;
        the step alone keeps what outlives it (the owned state, the counters, the slides' force,
        the pressure field of the probes)."""
        reordered = self._migrate()
        fluid = self.owned.kind == FLUID
        t_wall, t_slide = self._response_times(fluid)
        moves = self._move_slides(dt)
        at_n = self._neighbours_at_rn()
        rho_n, rho_wall_n = self._density_at_rn(at_n)
        nu_t, self.nu_t_max = self._eddy_viscosity(at_n)
        v_star = self._predict(dt, at_n, nu_t, fluid)
        v_star += self._collisions(at_n, v_star, self.counters)
        x_star = self._move_to_r_star(dt, v_star, moves)
        star = self._halo_at_r_star(at_n, x_star, v_star)
        del at_n  # the r^n pairs (the step's largest arrays) are done with
        star = self._pairs_at_r_star(star)
        self._pairs_hint = int(1.05 * len(star.pairs.idx)) + 64
        rows = self._ppe_numbering(fluid)
        geo = self._geometry_at_r_star(star, rho_wall_n, fluid, rows)
        resp = self._wall_response(dt, star, t_wall, t_slide)
        p_fluid = self._solve_pressure(dt, star, geo, rows, resp, rho_n, reordered)
        p_fluid = self._clamp(p_fluid, self.counters)
        p_all = self._pressure_with_halo(star, fluid, p_fluid)
        x_new, v_new, self.last_pressure_field = self._correct(dt, star, geo, resp, p_all, v_star, fluid, moves)
        p_new = self._boundary_pressure(star, resp, p_all)
        self.slide_force = self._slide_forces(dt, star, p_all, t_slide)
        self._shift(dt, star, geo, x_new, v_new)
        self._keep_out_of_walls(dt, star, x_new, v_new, self.counters)
        self._detect_and_guard(fluid, rho_wall_n, x_new, v_new, self.counters)
        self._commit(dt, fluid, x_new, v_new, p_new, geo.rho, geo.fs)
        self.check_health()

    def _response_times(self, fluid):
        """The times over which the fixed walls and the slides' faces answer a fluid particle's
        approach (:func:`isph_mpi.physics.ppe.extension_dp`): ``C h / max(u_max, sqrt(g h))``
        with C = ``solver.wall_response_cfl`` and ``solver.slide_response_cfl`` (``u_max`` the
        fastest fluid particle, all ranks); 0 (one step) where C is 0. The ``sqrt(g h)`` floor
        keeps a tank at rest from answering over seconds and drifting. Measurements:
        docs/notes/wall_response.md."""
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

    def _move_slides(self, dt):
        """Slide kinematics at t + dt (prescribed, or free from the last fluid force); sets the
        slide particles' acceleration. Returns one :class:`SlideMove` per slide."""
        o = self.owned
        moves = []
        for k, motion in enumerate(self.slides):
            s_old = motion.state.s
            st = motion.advance(self.t, dt, self.slide_force[k])
            sel = o.body == k
            o.acc[sel] = st.a * motion.t_hat
            moves.append(SlideMove(sel, (st.s - s_old) * motion.t_hat, st.v * motion.t_hat))
        return moves

    def _neighbours_at_rn(self):
        """2. Halo exchange and neighbour pairs at r^n: a :class:`Frame` whose ``rho`` is the
        carried density and whose ``g_minus_a`` serves the boundary pairs of the whole step."""
        o, T = self.owned, self.timers
        with T("communication"):
            halo = Halo(self.comm, self.cuts, o.x, self.halo_width)
            x, v, m, rho, kind, acc, nw = extend_with_halo(halo, [o.x, o.v, o.m, o.rho, o.kind, o.acc, o.nw])
        with T("neighbours"):
            ptr, idx, pw, pf = build_pairs(x, o.n_local, len(x), self.h, self.kernel, self._pairs_hint, kind)
        return Frame(halo, Particles(x, v, m, rho, kind, nw), self.g - acc, Pairs(ptr, idx, o.n_local, pw, pf))

    def _density_at_rn(self, at_n):
        """The kernel-sum density at r^n and its wall part ``(rho_n, rho_wall_n)``, owned. The
        predictor's own displacement of particle i towards a wall is answered by the wall rows
        of the PPE, not by the density source, so rho* adds the wall part at r^n."""
        pr, pairs = at_n.particles, at_n.pairs
        with self.timers("density"):
            rho_fluid_n, rho_wall_n = density_split(pr, pairs)
        return rho_fluid_n + rho_wall_n, rho_wall_n

    def _eddy_viscosity(self, at_n):
        """Smagorinsky eddy viscosity nu_t (m^2/s) from u^n for ``fluid.turbulence = "sps"``,
        owned + halo, and its largest owned value (the next step's viscous limit); zeros and 0
        otherwise. The velocity gradient is uncorrected: the correction matrices exist at r*."""
        pr, pairs, n = at_n.particles, at_n.pairs, at_n.pairs.n_local
        if self.case.turbulence != "sps":
            return np.zeros(len(pr.x)), self.nu_t_max
        with self.timers("predictor"):
            no_correction = np.broadcast_to(np.eye(2), (n, 2, 2)).copy()
            grad_u_n = velocity_gradient(pr._replace(rho=np.full(len(pr.x), self.rho0)), no_correction, pairs)
            nu_t = eddy_viscosity(grad_u_n, self.owned.kind, self.case.smagorinsky_coefficient * self.dx)
        with self.timers("communication"):
            (nu_t_all,) = extend_with_halo(at_n.halo, [nu_t])
        return nu_t_all, float(nu_t.max()) if n else 0.0

    def _predict(self, dt, at_n, nu_t, fluid):
        """3. u* = u^n + dt (g + nu lap u^n) for the fluid (u^n elsewhere), owned."""
        c, pr, pairs = self.case, at_n.particles, at_n.pairs
        n = pairs.n_local
        with self.timers("predictor"):
            if self.nu > 0 or c.turbulence == "sps" or c.artificial_viscosity > 0:
                visc = viscous_acceleration(pr, pairs, self.h, self.nu, nu_t, c.artificial_viscosity,
                                            10.0 * 0.5 * self.fast_speed, self.rho0)
            else:
                visc = np.zeros((n, 2))
            v_star = self.owned.v.copy()
            v_star[fluid] += dt * (self.g + visc[fluid])
        return v_star

    def _collisions(self, at_n, v_star, counters):
        """3b. The velocity change (n_local, 2) of inelastic collisions of approaching close pairs
        at r^n (physics/collision.py; gravity cancels in the relative velocities, so u^n serves
        for u*), zero for walls and slides; counted in ``counters.collisions``, and the kinetic
        energy it takes from u* (J per m of width) in ``counters.collision_energy``: what the
        model still changes, as a figure of the flow's energy budget."""
        c, pr, pairs = self.case, at_n.particles, at_n.pairs
        if c.collision_distance <= 0:
            return 0.0
        with self.timers("predictor"):
            dv, changed = collision_velocity_change(pr, pairs, c.collision_distance * self.dx, c.collision_restitution)
            m = pr.m[:len(dv)]
            counters.collision_energy -= float(0.5 * np.sum(m * np.sum(dv * (2.0 * v_star + dv), axis=1)))
        counters.collisions += changed
        return dv

    def _move_to_r_star(self, dt, v_star, moves):
        """3c. r* = r^n + dt u*; the slides take their own velocity and exactly their rigid
        displacement (``v_star`` is set for them in place). Returns r* (n_local, 2)."""
        o = self.owned
        with self.timers("predictor"):
            for move in moves:
                v_star[move.sel] = move.velocity
            x_star = o.x + dt * v_star
            for move in moves:
                x_star[move.sel] = o.x[move.sel] + move.displacement
        return x_star

    def _halo_at_r_star(self, at_n, x_star, v_star):
        """4. Halo refresh of r*, u* on the halo of r^n: a :class:`Frame` without pairs, whose
        ``rho`` is rho0 (the incompressible fluid's 1/rho in the PPE, the corrector and the
        particle volumes; the kernel sum rho* only measures compression, in the source)."""
        pr = at_n.particles
        with self.timers("communication"):
            xs, vs = extend_with_halo(at_n.halo, [x_star, v_star])
        return Frame(at_n.halo, Particles(xs, vs, pr.m, np.full(len(xs), self.rho0), pr.kind, pr.normal),
                     at_n.g_minus_a, None)

    def _pairs_at_r_star(self, star):
        """4b. The neighbour pairs at r* of the frame ``star``."""
        pr, n = star.particles, self.owned.n_local
        with self.timers("neighbours"):
            ptr, idx, pw, pf = build_pairs(pr.x, n, len(pr.x), self.h, self.kernel, self._pairs_hint, pr.kind)
        return star._replace(pairs=Pairs(ptr, idx, n, pw, pf))

    def _ppe_numbering(self, fluid):
        """The PETSc rows: one per owned fluid particle, numbered consecutively from this rank's
        ``row_start``; ``col`` (n_local,) is each owned particle's global row or -1."""
        n_rows = int(fluid.sum())
        row_start = self.comm.exscan(n_rows) or 0
        col = np.full(len(fluid), -1, dtype=np.int64)
        col[fluid] = row_start + np.arange(n_rows, dtype=np.int64)
        return PPERows(n_rows, row_start, col)

    def _geometry_at_r_star(self, star, rho_wall_n, fluid, rows):
        """5. One pass over the pairs at r*: density rho*, free surface, kernel correction, the
        divergence and gradient of u*, the shifting's concentration gradient; the surface
        pressure; then the halo values of the surface flags, the row numbers and the surface
        pressure. Returns a :class:`SurfaceGeometry`."""
        c, pr, pairs, rho0 = self.case, star.particles, star.pairs, self.rho0
        o, n = self.owned, star.pairs.n_local
        with self.timers("density"):
            (rho_fluid_star, div_r, fs, L, normal, weight, div_u, grad_u_star,
             grad_c) = density_geometry(pr, pairs, rho0, c.free_surface_threshold, c.surface_transition, self.w_dx)
            rho = rho_fluid_star + rho_wall_n
            rho[~fluid] = rho0
            depth = 0.5 * self.dx if c.surface_pressure == "depth" else 0.0
            p_surf = surface_pressure(normal, self.g, fs, weight, o.kind, n, rho0, depth)
        with self.timers("communication"):
            fs_all, col_all, p_surf_all = extend_with_halo(star.halo, [fs, rows.col, p_surf])
        near_surface = near_free_surface(pr.kind, fs_all, pairs)
        return SurfaceGeometry(rho, div_r, fs, L, normal, weight, div_u, grad_u_star, grad_c, fs_all, col_all,
                               p_surf_all, near_surface)

    def _wall_response(self, dt, star, t_wall, t_slide):
        """Each boundary particle's response time (0: within the step): the fixed walls', and
        the slides' faces while their slide moves (a slide at rest answers within the step); the
        faces of a moving slide take the fluid's own tangential gradient if the case asks."""
        pr = star.particles
        moving = (pr.kind == SLIDE) & np.any(pr.v != 0.0, axis=1)
        t_resp = np.where(moving, t_slide, np.where(pr.kind == WALL, t_wall, 0.0))
        own_tangent = (moving & (self.case.slide_tangential_gradient == "fluid")).astype(np.int8)
        return WallResponse(star.g_minus_a, t_resp, own_tangent, self.rho0, dt)

    def density_relaxation_alpha(self, dt):
        """Fraction of a density error the blend source removes in a step of ``dt``.

        ``per_step`` (default): ``blend_alpha`` every step; its velocity, about eps h alpha / dt
        for a density error eps, grows as the step shrinks. ``time_scale``: ``min(dt / tau,
        blend_alpha)`` with the fixed time ``tau = solver.density_relaxation_time_factor *
        sqrt(h / |g|)``, whose velocity eps h / tau does not. ``none``: 0. The default stays
        ``per_step``: on Heinrich at 2 cm the density term is not what makes the gauges depend
        on the step (docs/notes/density_relaxation.md)."""
        c = self.case
        if c.density_relaxation == "none":
            return 0.0
        if c.density_relaxation == "per_step":
            return c.blend_alpha
        tau = c.density_relaxation_time_factor * math.sqrt(self.h / float(np.linalg.norm(self.g)))
        return min(dt / tau, c.blend_alpha)

    def _solve_pressure(self, dt, star, geo, rows, resp, rho_n, reordered):
        """6. PPE rows of the owned fluid particles -> one PETSc solve: p^{n+1} of the owned
        fluid (n_rows,). Records the iterations; a solve that does not converge ends the run."""
        c, pr, pairs, rho0 = self.case, star.particles, star.pairs, self.rho0
        o, n = self.owned, star.pairs.n_local
        with self.timers("ppe_assembly"):
            div_u = geo.div_u if c.ppe_source != "density_invariant" else np.zeros(n)
            neg_src = ppe_rhs_source(geo.rho, rho_n, div_u, geo.div_r, pr.kind, geo.near_surface, n, rho0, dt,
                                     SOURCE_IDS[c.ppe_source], self.density_relaxation_alpha(dt))
            inputs = PPEInputs(geo.fs_all, geo.col_all, geo.p_surf_all, neg_src, rho0 * (self.g - o.acc), geo.weight,
                               rows.row_start)
            ppe_rows, rhs = assemble_ppe(pr, pairs, resp, inputs, self.h)
        with self.timers("ppe_solve"):
            fluid = o.kind == FLUID
            p_fluid, its, reason = self.solver.solve(rows.n_rows, ppe_rows, rhs, o.p[fluid], same_ordering=not reordered)
        self.ppe_iterations.append(its)
        if reason < 0:
            raise RunFailure("ppe", f"PPE did not converge (PETSc reason {reason}, {its} iterations) "
                             f"at step {self.step_count + 1}, t = {self.t + dt:.6g} s")
        return p_fluid

    def _clamp(self, p_fluid, counters):
        """6b. No tension (``solver.clamp_negative_pressure``, on by default): gauge pressure
        below 0 would pull particles together (tensile instability); clamped to 0, counted in
        ``counters.clamped``. Every quick validation case also runs through with it off, but
        the probes get noisier (docs/notes/pressure_clamp.md)."""
        if not self.case.clamp_negative_pressure:
            return p_fluid
        counters.clamped += int(np.sum(p_fluid < 0.0))
        return np.maximum(p_fluid, 0.0)

    def _pressure_with_halo(self, star, fluid, p_fluid):
        """7a. The owned pressure (fluid from the solve, 0 on boundary particles) with its halo."""
        p = np.zeros(len(fluid))
        p[fluid] = p_fluid
        with self.timers("communication"):
            (p_all,) = extend_with_halo(star.halo, [p])
        return p_all

    def _correct(self, dt, star, geo, resp, p_all, v_star, fluid, moves):
        """7. u^{n+1} = u* - dt grad p / rho0, r^{n+1} = r^n + dt (u^{n+1} + u^n)/2 for the fluid;
        the slides keep r*, u*. Returns r^{n+1}, u^{n+1} (owned) and the pressure field the
        probes read (:mod:`isph_mpi.simulation.monitors`): the owned positions before shifting
        (the slides' at r^n), their pressure and the corrector's grad p."""
        c, pr, pairs, rho0 = self.case, star.particles, star.pairs, self.rho0
        o, n = self.owned, star.pairs.n_local
        with self.timers("corrector"):
            gp = pressure_gradient(pr, p_all, pairs, resp, geo.L, GRADIENT_IDS[c.pressure_gradient], geo.near_surface,
                                   self.dx)
            v_new = v_star.copy()
            v_new[fluid] -= dt * gp[fluid] / rho0
            x_new = o.x.copy()
            x_new[fluid] += 0.5 * dt * (v_new[fluid] + o.v[fluid])
            probe_field = (x_new.copy(), p_all[:n], gp)
            x_star = pr.x[:n]
            for move in moves:
                x_new[move.sel] = x_star[move.sel]
                v_new[move.sel] = v_star[move.sel]
        return x_new, v_new, probe_field

    def _boundary_pressure(self, star, resp, p_all):
        """7b. The owned pressure to keep: the fluid's, and on each boundary particle the
        Shepard average of its fluid neighbours' pressure extended into the wall
        (:func:`isph_mpi.physics.ppe.boundary_pressure`)."""
        pr, pairs = star.particles, star.pairs
        with self.timers("corrector"):
            return boundary_pressure(pr, p_all, pairs, resp)

    def _slide_forces(self, dt, star, p_all, t_slide):
        """7c. The fluid's pressure force (N per m of width) on each slide, summed over the ranks
        (:func:`isph_mpi.simulation.slide.body_pressure_force`)."""
        if not self.slides:
            return self.slide_force
        c, pr = self.case, star.particles
        forces = []
        with self.timers("slide"):
            lo, hi = self.cuts[self.rank], self.cuts[self.rank + 1]
            for motion in self.slides:
                moving = motion.state.v != 0.0
                f = body_pressure_force(motion, c, pr, p_all, star.g_minus_a, dt, (lo, hi), t_slide if moving else 0.0,
                                        c.slide_tangential_gradient == "fluid" and moving)
                forces.append(tuple(self.comm.allreduce(np.asarray(f), op=MPI.SUM)))
        return forces

    def _shift(self, dt, star, geo, x_new, v_new):
        """8. Fickian shifting of r^{n+1} with a Taylor correction of u^{n+1}, in place."""
        c = self.case
        if c.shifting_coefficient <= 0:
            return
        pr, pairs = star.particles, star.pairs
        with self.timers("shifting"):
            settings = Shifting(c.shifting_coefficient, c.shifting_max_fraction, c.shifting_surface == "tangential")
            dr = shifting_displacement(pr, pairs, geo.grad_c, v_new, geo.near_surface, geo.normal, self.h, self.dx, dt,
                                       settings)
            x_new += dr
            v_new += np.einsum("iab,ib->ia", geo.grad_u_star, dr)

    def _keep_out_of_walls(self, dt, star, x_new, v_new, counters):
        """8b. The kinematic wall condition (``solver.wall_no_penetration``, see
        :mod:`isph_mpi.physics.no_penetration`): fluid closer than dx to a boundary particle
        loses its approaching normal velocity and displacement, in place; counted in
        ``counters.no_penetration``."""
        if not self.case.wall_no_penetration:
            return
        pr, pairs = star.particles, star.pairs
        with self.timers("corrector"):
            counters.no_penetration += remove_wall_approach(self.owned.x, x_new, v_new, pr, pairs, self.dx, dt)

    def _detect_and_guard(self, fluid, rho_wall_n, x_new, v_new, counters):
        """9. Detectors, always on: fluid behind a wall line or inside a slide
        (``counters.wall_crossings``) and fluid faster than ``case.fast_speed``
        (``counters.fast_steps``). The safety valves (``solver.push_out``,
        ``solver.max_speed_m_s``), off unless a case asks, act on what the detectors find, in
        place; every action is counted."""
        c = self.case
        with self.timers("detectors"):
            near_wall = fluid & (rho_wall_n > 0)  # a boundary particle within 2h at r^n
            if near_wall.any():
                d = geometry.signed_wall_distance(x_new[near_wall], c.walls)
                counters.wall_crossings += int(np.sum(d < 0.0))
                if c.push_out:
                    # no water more than dx/4 behind a wall line (see geometry.push_out_of_walls)
                    xn, vn, moved = geometry.push_out_of_walls(x_new[near_wall], v_new[near_wall], c.walls,
                                                               0.25 * self.dx, 0.25 * self.dx, distance=d)
                    x_new[near_wall], v_new[near_wall] = xn, vn
                    counters.pushed_out += int(moved.sum())
            for motion in self.slides:
                st = motion.state
                poly = motion.polygon + st.s * motion.t_hat
                lo, hi = poly.min(axis=0), poly.max(axis=0)
                near = fluid & np.all((x_new >= lo) & (x_new <= hi), axis=1)
                if not near.any():
                    continue
                counters.wall_crossings += int(np.sum(geometry.inside_polygon(x_new[near], poly)))
                if c.push_out:
                    # no water inside a slide (see geometry.push_out_of_polygon)
                    xn, vn, moved = geometry.push_out_of_polygon(x_new[near], v_new[near], poly,
                                                                 st.v * motion.t_hat, 0.5 * self.dx)
                    x_new[near], v_new[near] = xn, vn
                    counters.pushed_out += int(moved.sum())
            speed = np.hypot(v_new[:, 0], v_new[:, 1])
            counters.fast_steps += int(np.sum(fluid & (speed > self.fast_speed)))
            if c.max_speed_m_s > 0:
                # the spray valve: a fluid particle faster than solver.max_speed_m_s is slowed to it
                fast = fluid & (speed > c.max_speed_m_s)
                if fast.any():
                    v_new[fast] *= (c.max_speed_m_s / speed[fast])[:, None]
                    counters.speed_limited += int(fast.sum())

    def _commit(self, dt, fluid, x_new, v_new, p_new, rho_new, fs_new):
        """10. The new state becomes the owned state (the fluid's acceleration from its velocity
        change); the clock moves on."""
        o = self.owned
        acc = np.where(fluid[:, None], (v_new - o.v) / dt, o.acc)
        o.replace([x_new, v_new, acc, o.m, p_new, rho_new, o.kind, o.gid, fs_new, o.nw, o.body])
        self.t += dt
        self.step_count += 1

    # ---------------------------------------------------------------------------------------
    def check_health(self):
        """End the run (:class:`RunFailure`, on every rank) if a position, velocity or pressure is
        not finite, or a particle has left ``domain.box_m``."""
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
        The CFL each case uses: docs/notes/time_step.md.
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
        """The fluid's mass over all ranks, kg per m of width."""
        o = self.owned
        return self.comm.allreduce(float(np.sum(o.m[o.kind == FLUID])))
