"""Case files: TOML -> validated, typed objects, before any rank allocates particle memory.

A case file is data: geometry, water, gauges, output times and solver options,
with units in the key names. Every problem is reported as one :class:`CaseError` naming the key
and the fix; the command line turns it into one line on stderr and exit status 2.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

from .geometry import Wall


class CaseError(ValueError):
    """A case file that cannot be run. ``str(err)`` is one line: key, problem, fix."""


# --------------------------------------------------------------------------------------------
# typed objects
@dataclass(frozen=True)
class Water:
    """A box of still water at the start (``[[water]]``), filled on the water side of the walls."""
    name: str
    box_m: tuple  # (x0, x1, y0, y1)


@dataclass(frozen=True)
class Slide:
    """A rigid slide (``[[slides]]``): its outline (m), direction of motion and motion law; the
    keys are described in :data:`ARRAY_SCHEMA` (``python -m isph_mpi keys``)."""
    name: str
    polygon_m: tuple
    direction: tuple
    density_kg_m3: float
    motion: str
    friction_coefficient: float
    stop_distance_m: float  # math.inf when the motion ends otherwise (table, quadratic, stop_time_s)
    added_mass_coefficient: float
    terminal_velocity_m_s: float
    table: tuple  # ((t...), (s...)) for motion = "table"
    stop_deceleration_m_s2: float
    area_m2: float
    density_ratio: float
    table_interpolation: str = "pchip"
    fill: str = "layers"
    acceleration_m_s2: float = 0.0  # motion = "quadratic": s = a t^2/2 ...
    accelerate_until_s: float = 0.0  # ... for t <= t_s
    stop_time_s: float | None = None  # a prescribed motion comes to rest then (the braking is computed)
    shape: str = "polygon"  # how the case gave polygon_m: as vertices or by a shape's parameters
    outline_key: str = "polygon_m"  # the key that gave the vertices (polygon_m or polygon_file), for messages


@dataclass(frozen=True)
class InitialWave:
    """A solitary wave on the still water at the start (:mod:`isph_mpi.model.wave`)."""
    height_m: float
    depth_m: float
    crest_x_m: float
    direction: str  # "negative_x" or "positive_x"
    theory: str = "boussinesq"  # or "long_wave", "grimshaw"
    still_level_m: float = 0.0  # the top of the water box under the crest
    water_box_m: tuple = ()  # that water box: the crest continues its lattice


@dataclass(frozen=True)
class Gauge:
    """A free-surface gauge at ``x_m`` (``[gauges] x_m``)."""
    name: str
    x_m: float


@dataclass(frozen=True)
class Probe:
    """A pressure probe: a point on a wall (or in the water) whose pressure is sampled."""
    name: str
    point_m: tuple  # (x, y)


@dataclass
class Case:
    """A validated case: every key of the file with its default filled in (units in the field
    names), the geometry as :class:`Wall`, :class:`Water`, :class:`Slide`, :class:`Gauge` and
    :class:`Probe` objects, and the file's ``text`` and ``path`` for provenance. Made by
    :func:`load_case` or :func:`parse_case`; :meth:`with_overrides` applies the command line."""
    name: str
    title: str
    path: Path | None
    text: str
    # time
    end_s: float
    start_s: float
    output_interval_s: float
    output_times_s: tuple
    cfl: float
    force_factor: float
    viscous_factor: float
    pressure_factor: float
    dt_max_s: float
    dt_min_s: float
    dt_initial_s: float
    # particles
    spacing_m: float
    h_factor: float
    kernel: str
    wall_layers: int
    # fluid
    density_kg_m3: float
    kinematic_viscosity_m2_s: float
    gravity_m_s2: tuple
    turbulence: str
    smagorinsky_coefficient: float
    # solver
    ppe_source: str
    blend_alpha: float
    density_relaxation: str
    density_relaxation_time_factor: float
    pressure_gradient: str
    free_surface_threshold: float
    surface_transition: float
    surface_pressure: str
    shifting_coefficient: float
    shifting_max_fraction: float
    rebalance_threshold: float
    petsc_options: dict
    clamp_negative_pressure: bool
    max_speed_m_s: float
    push_out: bool
    wall_no_penetration: bool
    collision_distance: float
    collision_restitution: float
    artificial_viscosity: float
    fast_speed_m_s: float
    # geometry
    domain_box_m: tuple
    walls: tuple
    water: tuple
    gauges: tuple = ()
    gauge_interval_s: float = 0.01
    probes: tuple = ()
    probe_interval_s: float = 0.001
    probe_patch_m: float = 0.0  # [probes] patch_m: the wall sensors' diameter, 0 for point probes only
    slides: tuple = ()
    runup_beach_m: tuple | None = None  # ((x0, y0), (x1, y1)): the beach line, water's edge searched along it
    initial_wave: InitialWave | None = None  # [initial_wave]: a solitary wave at the start
    vtk_enabled: bool = True
    checkpoint_enabled: bool = True
    checkpoint_interval_s: float = 0.0  # 0: at every snapshot time
    checkpoint_wall_interval_s: float = 1800.0
    checkpoint_keep: int = 2
    wall_response_cfl: float = 0.0  # solver.wall_response_cfl (physics.ppe.extension_dp)
    slide_response_cfl: float = 0.2  # solver.slide_response_cfl (physics.ppe.extension_dp)
    slide_tangential_gradient: str = "slide"  # solver.slide_tangential_gradient (physics.ppe.neumann_dp)
    shifting_surface: str = "tangential"  # solver.shifting_surface (physics.shifting)
    realisation: int = 0  # --realisation (solver.realisation_offset): 0 is the lattice as built
    #: the files the case names (points_file, polygon_file, table_file): (the name as the case gives
    #: it, the path it was read from), for a copy of the case elsewhere to carry them along
    files: tuple = ()
    #: the SHA-256 of each of ``files`` as it was read, in the same order
    files_sha256: tuple = ()

    @property
    def h_m(self) -> float:
        """The smoothing length h = ``h_factor`` dx in m."""
        return self.h_factor * self.spacing_m

    @property
    def boundary_layers(self) -> int:
        """Layers of boundary particles on walls and slides: ``particles.wall_layers``, or enough
        to fill the kernel support (2h)."""
        return self.wall_layers or int(math.ceil(2.0 * self.h_factor))

    @property
    def fast_speed(self) -> float:
        """The speed (m/s) above which a fluid particle-step counts as fast in summary.json:
        ``solver.fast_speed_m_s``, or Ritter's dam-break front speed ``2 sqrt(g H)`` of the
        tallest water box, the fastest a flow released from rest by gravity alone can run (with
        an ``[initial_wave]``, H is at least its depth plus its height: twice its celerity)."""
        if self.fast_speed_m_s > 0:
            return self.fast_speed_m_s
        height = max(w.box_m[3] - w.box_m[2] for w in self.water)
        if self.initial_wave is not None:
            height = max(height, self.initial_wave.depth_m + self.initial_wave.height_m)
        return 2.0 * math.sqrt(math.hypot(*self.gravity_m_s2) * height)

    @property
    def sha256(self) -> str:
        """SHA-256 of the case file's text and, where it names files (``files``), of their names
        and contents as read: provenance, and what a restart checks, so that a changed
        bathymetry file is noticed like a changed case file. A case that names no file hashes its
        text alone."""
        h = hashlib.sha256(self.text.encode())
        for (name, _), digest in zip(self.files, self.files_sha256):
            h.update(f"\0{name}\0{digest}".encode())
        return h.hexdigest()

    def with_overrides(self, spacing_m=None, end_s=None, realisation=None) -> "Case":
        """A copy with the command line's ``--spacing`` (m), ``--end-time`` (s) and
        ``--realisation`` applied (None: keep the case's), its geometry checked again at the new
        spacing. Raises :class:`CaseError` (one line naming the option) for a bad value."""
        c = dataclasses.replace(self)
        if realisation is not None:
            if not (isinstance(realisation, int) and realisation >= 0):
                raise CaseError(f"--realisation: {realisation!r} is not a whole number >= 0; give e.g. --realisation 1 "
                                "(0 is the unperturbed run)")
            c.realisation = realisation
        if spacing_m is not None:
            if not (spacing_m > 0 and math.isfinite(spacing_m)):
                raise CaseError(f"--spacing: {spacing_m} is not a positive length in m; give e.g. --spacing 0.01")
            c.spacing_m = float(spacing_m)
        if end_s is not None:
            if not (end_s > c.start_s and math.isfinite(end_s)):
                raise CaseError(f"--end-time: {end_s} s is not a finite time after the start time {c.start_s} s; "
                                f"give a later end time, e.g. --end-time {c.end_s:g}")
            c.end_s = float(end_s)
            c.output_times_s = tuple(t for t in c.output_times_s if t <= c.end_s + 1e-12)
        _check_geometry(c)
        return c

    def snapshot_times(self) -> list[float]:
        """Times at which particle snapshots are written (always including start and end)."""
        times = set(self.output_times_s)
        if self.output_interval_s > 0:
            n = int(math.floor((self.end_s - self.start_s) / self.output_interval_s + 1e-9))
            times.update(round(self.start_s + k * self.output_interval_s, 12) for k in range(n + 1))
        times.add(self.start_s)
        times.add(self.end_s)
        return sorted(t for t in times if self.start_s - 1e-12 <= t <= self.end_s + 1e-12)


# --------------------------------------------------------------------------------------------
# schema: section -> key -> Key(type, default or REQUIRED, check, fix hint, description)
REQUIRED = object()


class Key(NamedTuple):
    """One key of the schema. ``default`` is :data:`REQUIRED`, or None where other keys decide
    (a shape's parameters, the alternatives ``points_m``/``points_file``); ``check`` tests a value
    of the right type (None: any) and carries in ``check.allowed`` the text of what it allows;
    ``hint`` is the fix a refusal gives ("give ..."); ``doc`` is the sentence of the case
    reference (``python -m isph_mpi keys``, :mod:`isph_mpi.model.reference`); ``unit`` overrides
    the unit read from the key's name (``_m``, ``_s``, ``_kg_m3``, ...)."""

    type: type
    default: object
    check: Callable | None
    hint: str
    doc: str
    unit: str = ""


def _rule(allowed, test):
    """``test`` (value -> bool) with ``test.allowed``, the text of what it allows."""
    test.allowed = allowed
    return test


_pos = _rule("> 0", lambda v: v > 0 and math.isfinite(v))
_nonneg = _rule(">= 0", lambda v: v >= 0 and math.isfinite(v))


def _range(lo, hi, ends="[]"):
    """A number between ``lo`` and ``hi``, each end closed (``[``, ``]``) or open (``(``, ``)``)."""
    closed_lo, closed_hi = ends[0] == "[", ends[1] == "]"
    return _rule(f"{ends[0]}{lo:g}, {hi:g}{ends[1]}",
                 lambda v: (lo <= v if closed_lo else lo < v) and (v <= hi if closed_hi else v < hi))


def _one_of(*values):
    names = [f'"{v}"' for v in values]
    return _rule(" or ".join([", ".join(names[:-1]), names[-1]] if len(names) > 2 else names), lambda v: v in values)


def _length(n, what="numbers"):
    return _rule(f"{n} {what}", lambda v: len(v) == n)


def _at_least(n, what):
    return _rule(f"at least {n} {what}", lambda v: len(v) >= n)


_box = _rule("[x_min, x_max, y_min, y_max] with min < max",
             lambda v: len(v) == 4 and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
             and v[0] < v[1] and v[2] < v[3])

#: one sentence per section, for the case reference
SECTION_DOCS = {
    "case": "The case's name and title.",
    "time": "The simulated time span, the particle snapshot times and the limits of the adaptive time step.",
    "particles": "The particle spacing, which sets the resolution and the cost of a run, and the kernel.",
    "fluid": "The water's properties and gravity.",
    "solver": "Options of the ISPH method (docs/method.md); the defaults are the ones the validation uses, and "
              "the safety valves are off unless a case turns them on.",
    "domain": "The box every particle must stay in: a particle that leaves it stops the run.",
    "walls": "Fixed walls and bathymetry as polylines (one [[walls]] block each), lined with boundary particles "
             "on the side away from the water.",
    "water": "Boxes of water at rest at the start (one [[water]] block each), filled with a square lattice where "
             "they lie on the water side of the walls and outside every slide.",
    "slides": "Rigid slides (one [[slides]] block each): the outline, its density and how it moves.",
    "initial_wave": "An optional solitary wave on the still water at the start (isph_mpi.model.wave).",
    "gauges": "Free-surface gauges, written to gauges.csv during the run.",
    "probes": "Pressure probes, written to pressure.csv during the run, and wall sensors (patch_m > 0), written "
              "to sensors.csv.",
    "runup": "The beach line along which the water's edge is tracked, written to runup.csv.",
    "output": "What the run writes besides its series.",
    "checkpoint": "Checkpoints that a run can be continued from with --restart.",
}

SCHEMA = {
    "case": {
        "name": Key(str, REQUIRED, _rule("a non-empty name", lambda v: bool(v.strip())),
                    "a short name such as \"dambreak\"",
                    "The case's name: the default output folder is output/<name>."),
        "title": Key(str, "", None, "a one-line description",
                     "A one-line description of the case, shown on the check --plot picture."),
    },
    "time": {
        "end_s": Key(float, REQUIRED, _pos, "a positive end time in s",
                     "The simulated time at which the run ends (--end-time overrides it)."),
        "start_s": Key(float, 0.0, _nonneg, "0 or a positive start time in s",
                       "The simulated time of the initial state (the clock of every series starts there)."),
        "output_interval_s": Key(float, 0.0, _nonneg, "a positive interval in s, or 0 for none",
                                 "The interval between particle snapshots; 0 writes only the first and the last "
                                 "(and output_times_s)."),
        "output_times_s": Key(list, [], None, "a list of times in s",
                              "Further times at which particle snapshots are written, within [start_s, end_s]."),
        "cfl": Key(float, 0.2, _range(0, 1, "(]"), "a Courant number in (0, 1], e.g. 0.2",
                   "The Courant number C of the time step limit dt <= C h / u_max."),
        "force_factor": Key(float, 0.25, _range(0, 1, "(]"), "a number in (0, 1], e.g. 0.25",
                            "The factor C_F of the acceleration limit dt <= C_F sqrt(h / a_max), which also sets "
                            "the first step with g for a_max."),
        "viscous_factor": Key(float, 0.125, _range(0, 1, "(]"), "a number in (0, 1], e.g. 0.125",
                              "The factor C_v of the viscous limit dt <= C_v h^2 / (nu + nu_t,max)."),
        "pressure_factor": Key(float, 0.5, _range(0, 2, "(]"), "a number in (0, 2], e.g. 0.5",
                               "The factor C_p of the limit dt <= C_p h / sqrt(p_max / rho0), applied only with "
                               "solver.pressure_gradient = \"symmetric\"."),
        "dt_max_s": Key(float, 0.005, _pos, "a positive time step cap in s",
                        "The longest time step."),
        "dt_min_s": Key(float, 1e-8, _pos, "a positive time step floor in s",
                        "The shortest time step: a run whose step falls below it stops as unstable (exit status 3)."),
        "dt_initial_s": Key(float, 0.0, _nonneg, "a positive first time step in s, or 0 for automatic",
                            "The first time step, or 0 for min(dt_max_s, force_factor sqrt(h / |g|))."),
    },
    "particles": {
        "spacing_m": Key(float, REQUIRED, _pos, "a positive particle spacing in m, e.g. 0.01",
                         "The lattice spacing dx of the particles (--spacing overrides it); halving it makes a run "
                         "about 8 times as long in 2-D (4 times the particles, twice the steps)."),
        "h_factor": Key(float, 1.3, _range(1.0, 2.0), "h/dx between 1.0 and 2.0, e.g. 1.3",
                        "The smoothing length h as a multiple of dx (the kernel reaches 2h)."),
        "kernel": Key(str, "cubic_spline", _one_of("cubic_spline", "wendland_c2"),
                      "\"cubic_spline\" or \"wendland_c2\"", "The SPH kernel."),
        "wall_layers": Key(int, 0, _range(0, 10), "0 (automatic) or a layer count up to 10",
                           "The rows of boundary particles behind each wall line and inside each slide face, or 0 "
                           "for enough to fill the kernel's reach (ceil(2 h_factor)).", unit="-"),
    },
    "fluid": {
        "density_kg_m3": Key(float, 1000.0, _pos, "a positive density in kg/m3, e.g. 1000",
                             "The water's rest density rho0."),
        "kinematic_viscosity_m2_s": Key(float, 1e-6, _nonneg, "a kinematic viscosity >= 0 in m2/s, e.g. 1e-6",
                                        "The water's kinematic viscosity nu (laminar)."),
        "gravity_m_s2": Key(list, [0.0, -9.81], _length(2), "two numbers [gx, gy] in m/s2",
                            "The gravity vector [gx, gy]; y is up in every case in runs/."),
        "turbulence": Key(str, "none", _one_of("none", "sps"), "\"none\" or \"sps\" (Smagorinsky eddy viscosity)",
                          "The turbulence model: none, or \"sps\", a Smagorinsky eddy viscosity nu_t = (C_s dx)^2 |S| "
                          "added to nu."),
        "smagorinsky_coefficient": Key(float, 0.12, _range(0.0, 0.5, "(]"), "a coefficient in (0, 0.5], e.g. 0.12",
                                       "The Smagorinsky coefficient C_s of turbulence = \"sps\"."),
    },
    "solver": {
        "ppe_source": Key(str, "blend", _one_of("density_invariant", "divergence_free", "blend"),
                          "\"density_invariant\", \"divergence_free\" or \"blend\"",
                          "The source term of the pressure Poisson equation: the density error, the velocity "
                          "divergence, or the divergence plus a relaxation of the density error (isph_mpi.physics.ppe)."),
        "blend_alpha": Key(float, 0.1, _range(0, 1),
                           "a weight in [0, 1]: the largest fraction of a density error removed in one step",
                           "The largest fraction of a particle's density error that ppe_source = \"blend\" removes "
                           "in one step."),
        "density_relaxation": Key(str, "per_step", _one_of("time_scale", "per_step", "none"),
                                  "\"time_scale\" (errors relaxed over a fixed time), \"per_step\" "
                                  "(a fraction blend_alpha per step) or \"none\"",
                                  "How the blend relaxes density errors: blend_alpha of the error every step, over a "
                                  "fixed time (density_relaxation_time_factor), or not at all."),
        "density_relaxation_time_factor": Key(float, 1.0, _pos,
                                              "tau / sqrt(h/|g|) > 0 of the blend's density relaxation, e.g. 1",
                                              "The relaxation time tau of density_relaxation = \"time_scale\" in units "
                                              "of sqrt(h / |g|).", unit="-"),
        "pressure_gradient": Key(str, "contact", _one_of("contact", "corrected_difference", "symmetric"),
                                 "\"contact\", \"corrected_difference\" or \"symmetric\"",
                                 "The pressure gradient of the corrector: the corrected difference, that plus a "
                                 "short-range repulsion at the free surface (\"contact\"), or the symmetric form "
                                 "(isph_mpi.physics.pressure_gradient)."),
        "free_surface_threshold": Key(float, 1.5, _range(0, 2, "()"), "a value of div r in (0, 2), e.g. 1.5",
                                      "A fluid particle whose kernel divergence of position div r is below this is "
                                      "on the free surface (2 inside the water)."),
        "surface_transition": Key(float, 0.0, _range(0, 0.5, "[)"),
                                  "a width in div r in [0, 0.5) of the free-surface transition, e.g. 0.2, or 0 for none",
                                  "The width in div r over which the free-surface pressure condition fades into "
                                  "the interior, or 0 for a sharp switch at free_surface_threshold."),
        "surface_pressure": Key(str, "depth", _one_of("depth", "zero"), "\"depth\" or \"zero\"",
                                "The pressure of free-surface particles: the hydrostatic pressure of dx/2 of water "
                                "(\"depth\") or 0."),
        "shifting_coefficient": Key(float, 2.0, _nonneg, "A >= 0 in D = A h |u| dt, e.g. 2",
                                    "The coefficient A of the particle shifting dr = -D grad C with D = A h |u| dt "
                                    "(isph_mpi.physics.shifting); 0 turns shifting off.", unit="-"),
        "shifting_max_fraction": Key(float, 0.2, _range(0, 1), "a fraction of dx in [0, 1]",
                                     "The longest shift in one step as a fraction of dx.", unit="-"),
        "shifting_surface": Key(str, "tangential", _one_of("tangential", "none"),
                                "\"tangential\" (the shift along the surface only) or \"none\" (no shift at and next "
                                "to the free surface)",
                                "The shift at and next to the free surface: along the surface only, or none."),
        "rebalance_threshold": Key(float, 0.1, _pos, "a load imbalance fraction, e.g. 0.1",
                                   "The slabs are moved when the largest rank's work exceeds the mean by this "
                                   "fraction (runs on more than one rank).", unit="-"),
        "clamp_negative_pressure": Key(bool, True, None, "true or false",
                                       "Negative pressures from the PPE are set to 0 (counted in summary.json)."),
        "max_speed_m_s": Key(float, 0.0, _nonneg, "a speed limit for spray in m/s (a safety valve), or 0 for none",
                             "A safety valve: fluid particles faster than this are slowed to it (counted in "
                             "summary.json), or 0 for none."),
        "artificial_viscosity": Key(float, 0.0, _range(0, 1),
                                    "alpha >= 0 of the artificial viscosity on approaching pairs, e.g. 0.05, or 0",
                                    "The coefficient alpha of a Monaghan artificial viscosity on approaching fluid "
                                    "pairs, or 0 for none.", unit="-"),
        "wall_no_penetration": Key(bool, False, None,
                                   "true (fluid closer than dx to a wall or slide particle loses its approaching normal "
                                   "velocity) or false",
                                   "The kinematic wall condition: a fluid particle closer than dx to a wall or slide "
                                   "particle loses its velocity towards it."),
        "collision_distance": Key(float, 0.85, _range(0, 1, "[)"),
                                  "r_c / dx in [0, 1) below which approaching pairs collide inelastically, e.g. 0.85, "
                                  "or 0 for none",
                                  "Fluid pairs that approach closer than this times dx collide inelastically "
                                  "(isph_mpi.physics.collision), or 0 for no collisions.", unit="-"),
        "collision_restitution": Key(float, 0.2, _range(0, 1),
                                     "a coefficient of restitution in [0, 1] for the collisions, e.g. 0.2",
                                     "The coefficient of restitution of those collisions (0: the pair's approach "
                                     "is stopped, 1: reversed).", unit="-"),
        "push_out": Key(bool, False, None,
                        "true (safety valve: put fluid found behind a wall or inside a slide back) or false",
                        "A safety valve: fluid found behind a wall line or inside a slide is put back on the water "
                        "side (counted in summary.json)."),
        "wall_response_cfl": Key(float, 0.0, _range(0, 1),
                                 "C in [0, 1]: the walls answer a fluid particle's approach over max(dt, C h / max(u_max, "
                                 "sqrt(g h))) instead of one step, e.g. 0.2, or 0 for one step",
                                 "The walls answer a fluid particle's approach over max(dt, C h / max(u_max, sqrt(g h))) "
                                 "with C this value, or within one step for 0.", unit="-"),
        "slide_response_cfl": Key(float, 0.2, _range(0, 1),
                                  "C in [0, 1]: the slides' faces answer a fluid particle's approach over "
                                  "max(dt, C h / max(u_max, sqrt(g h))) instead of one step, e.g. 0.2, or 0 for one step",
                                  "The same as wall_response_cfl for the faces of the slides.", unit="-"),
        "slide_tangential_gradient": Key(str, "slide", _one_of("slide", "fluid"),
                                         "\"slide\" (the slide frame's hydrostatic estimate along a moving slide's "
                                         "faces) or \"fluid\" (each fluid particle's own lagged g - a, rho0 (g - a) "
                                         "estimating its pressure gradient)",
                                         "The pressure gradient assumed along a moving slide's faces: the slide "
                                         "frame's hydrostatic one, or rho0 (g - a) with each fluid particle's own "
                                         "lagged acceleration a."),
        "fast_speed_m_s": Key(float, 0.0, _nonneg,
                              "the speed above which summary.json counts a fluid particle-step as fast, in m/s, "
                              "or 0 for 2 sqrt(g H) of the tallest water box",
                              "The speed above which summary.json counts a fluid particle-step as fast, or 0 for "
                              "2 sqrt(g H), H the tallest water box (Ritter's dam-break front speed)."),
        "petsc_options": Key(dict, {}, None, "a table of PETSc options without the ppe_ prefix",
                             "PETSc options of the PPE solver without the ppe_ prefix, e.g. { ksp_type = \"cg\", "
                             "pc_type = \"gamg\" }; a -ppe_... option on the command line overrides them.", unit="-"),
    },
    "domain": {
        "box_m": Key(list, REQUIRED, _box, "[x_min, x_max, y_min, y_max] with min < max",
                     "The box [x_min, x_max, y_min, y_max] that holds every particle, boundary particles included "
                     "(they lie up to wall_layers dx behind the wall lines)."),
    },
    "gauges": {
        "interval_s": Key(float, 0.01, _pos, "a positive sampling interval in s",
                          "The sampling interval of the gauges."),
        "x_m": Key(dict, {}, None, "a table name = x position in m",
                   "The gauges as name = x: the free-surface elevation at x is written to gauges.csv as "
                   "the column <name>_eta_m."),
    },
    "probes": {
        "interval_s": Key(float, 0.001, _pos, "a positive sampling interval in s, e.g. 0.001",
                          "The sampling interval of the pressure probes."),
        "points_m": Key(dict, {}, None, "a table name = [x, y] in m",
                        "The probes as name = [x, y], on a wall line or in the water: the pressure there is "
                        "written to pressure.csv."),
        "patch_m": Key(float, 0.0, _nonneg,
                       "the sensors' diameter in m (at most the wall segment they sit on), or 0 for point probes only",
                       "One diameter for every probe: with patch_m > 0 each probe is also a wall sensor, which must "
                       "sit on a fixed wall line (within one spacing) with its patch on one segment of it, and "
                       "reads the mean pressure of the first row of wall particles over the patch (at least the "
                       "nearest one), written to sensors.csv as <name>_sensor_Pa at the probes' sampling times "
                       "(isph_mpi.simulation.monitors); 0 writes pressure.csv alone."),
    },
    "output": {
        "vtk": Key(bool, True, None, "true or false",
                   "Particle snapshots (particles.pvd and vtk/) are written; --no-vtk turns them off."),
    },
    "checkpoint": {
        "enabled": Key(bool, True, None, "true or false", "Checkpoints are written."),
        "interval_s": Key(float, 0.0, _nonneg,
                          "a simulated-time interval in s, or 0 for a checkpoint at every snapshot time",
                          "The simulated time between checkpoints, or 0 for one at every snapshot time."),
        "wall_interval_s": Key(float, 1800.0, _nonneg, "a wall-clock interval in s, or 0 for none",
                               "A checkpoint is also written after this much wall-clock time, or 0 for none."),
        "keep": Key(int, 2, _rule(">= 1", lambda v: v >= 1), "how many complete checkpoints to keep, at least 1",
                    "The number of newest complete checkpoints kept (older ones are deleted).", unit="-"),
    },
    "runup": {
        "beach_m": Key(list, [], _rule("[] or two points", lambda v: len(v) in (0, 2)),
                       "two points [[x0, y0], [x1, y1]] along the beach",
                       "The beach as two points [[x0, y0], [x1, y1]] on a wall line: the water's edge is searched "
                       "along it, and runup.csv gets the run-up height and distance; [] for none."),
    },
}
#: sections that are optional as a whole: their required keys are required only when the section is there
OPTIONAL_SCHEMA = {
    "initial_wave": {
        "height_m": Key(float, REQUIRED, _pos, "the solitary wave's height H > 0 in m above the still level",
                        "The wave's height H above the still level (at most 0.78 depth_m)."),
        "depth_m": Key(float, REQUIRED, _pos, "the still depth d > 0 in m under the crest (the water box's height)",
                       "The still depth d under the crest, which must be the height of the water box there."),
        "crest_x_m": Key(float, REQUIRED, _rule("finite", lambda v: math.isfinite(v)),
                         "the crest's x position at t = 0 in m", "The crest's x position at the start."),
        "direction": Key(str, REQUIRED, _one_of("negative_x", "positive_x"),
                         "\"negative_x\" or \"positive_x\", the direction the wave travels",
                         "The direction the wave travels."),
        "theory": Key(str, "boussinesq", _one_of("boussinesq", "long_wave", "grimshaw"),
                      "\"boussinesq\" (U = c eta/(d + eta), w from continuity), \"long_wave\" (u = sqrt(g/d) eta) "
                      "or \"grimshaw\" (third order)",
                      "The solitary-wave theory of the initial surface and velocity: Boussinesq (U = c eta/(d + eta)), "
                      "long wave (u = sqrt(g/d) eta) or Grimshaw's third order."),
    },
}
MOTIONS = ("free", "lncosh", "table", "quadratic")
#: the slide shapes given by parameters (beside polygon_m): their keys, required and optional
SHAPES = {
    "truncated_cosine": (("thickness_m", "length_m", "cosine_length_m", "midpoint_m", "incline_deg"), ("top_points",)),
    "wedge": (("corner_m", "length_m", "incline_deg"), ()),
}
ARRAY_SCHEMA = {
    "walls": {
        "name": Key(str, REQUIRED, None, "a name", "The wall's name (in messages)."),
        "points_m": Key(list, None, _at_least(2, "[x, y] points"), "a list of at least two [x, y] points",
                        "The wall line as [[x, y], ...], walked from its first point to its last; give this or "
                        "points_file."),
        "points_file": Key(str, "", None, "the path of a file of x, y columns in m, relative to the case file",
                           "The wall line from a file instead of points_m: two columns x, y in m (CSV or whitespace), "
                           "one point a line, # comment lines and one header line allowed; the path is relative to "
                           "the case file.", unit="m (in the file)"),
        "fluid_side": Key(str, "left", _one_of("left", "right"), "\"left\" or \"right\"",
                          "The side of the line where the water is, seen walking from its first point to its last: a "
                          "flume walked from the top of its left end wall down, along the floor and up the right "
                          "wall has the water on its \"left\"; the boundary particles lie on the other side, and "
                          "water boxes are filled only on this side."),
    },
    "slides": {
        "name": Key(str, REQUIRED, None, "a name", "The slide's name (in slide.csv, messages and the check --plot picture)."),
        "shape": Key(str, "polygon", _one_of("polygon", *SHAPES),
                     "\"polygon\" (polygon_m or polygon_file), \"truncated_cosine\" or \"wedge\"",
                     "How the outline is given: by its vertices (polygon_m or polygon_file), or by the parameters "
                     "of a truncated cosine or a wedge on an incline."),
        "polygon_m": Key(list, None, _at_least(3, "[x, y] vertices"), "a list of at least three [x, y] vertices",
                         "With shape = \"polygon\", the outline's vertices [[x, y], ...] in either order (a last vertex "
                         "equal to the first is dropped); give this or polygon_file."),
        "polygon_file": Key(str, "", None, "the path of a file of x, y columns in m, relative to the case file",
                            "With shape = \"polygon\", the outline's vertices from a file instead of polygon_m, two columns "
                            "x, y in m as for walls.points_file.", unit="m (in the file)"),
        "thickness_m": Key(float, None, _pos, "bm > 0 in m, the truncated cosine's largest thickness",
                           "With shape = \"truncated_cosine\", the largest thickness bm, normal to the incline."),
        "length_m": Key(float, None, _pos, "a length > 0 in m: Lm, the truncated cosine's length along the incline, "
                                           "or the wedge's horizontal top",
                        "With shape = \"truncated_cosine\", the length Lm along the incline; with shape = \"wedge\", the "
                        "horizontal top's length."),
        "cosine_length_m": Key(float, None, _pos, "L0 >= length_m in m, the length of the full cosine",
                               "With shape = \"truncated_cosine\", the length L0 >= length_m of the full cosine "
                               "b = (bm/2)(1 + cos(2 pi xi/L0))."),
        "midpoint_m": Key(list, None, _length(2), "[x, y], the middle of the truncated cosine's base, on the incline",
                          "With shape = \"truncated_cosine\", the middle [x, y] of the base, on the incline."),
        "corner_m": Key(list, None, _length(2), "[x, y], the wedge's vertex where its top meets the incline",
                        "With shape = \"wedge\", the vertex [x, y] where the top meets the incline."),
        "incline_deg": Key(float, None, _range(0, 90, "()"),
                           "the incline's angle below the horizontal in deg, in (0, 90), descending towards +x",
                           "The incline's angle below the horizontal, descending towards +x, for a shape by "
                           "parameters; it also gives the direction of motion."),
        "top_points": Key(int, 41, _rule(">= 3", lambda v: v >= 3),
                          "the number of points sampling the truncated cosine's top, >= 3",
                          "With shape = \"truncated_cosine\", the number of vertices along the top.", unit="-"),
        "direction": Key(list, None, _length(2), "[dx, dy], the direction down the incline",
                         "The direction [dx, dy] of the slide's motion (any length); required unless incline_deg "
                         "gives it.", unit="-"),
        "density_kg_m3": Key(float, REQUIRED, _pos, "the slide's density in kg/m3, e.g. 2000",
                             "The slide's density (its mass per unit width is the density times the area)."),
        "motion": Key(str, REQUIRED, _one_of(*MOTIONS), "\"free\", \"lncosh\", \"table\" or \"quadratic\"",
                      "How the slide moves along direction: under gravity, buoyancy, friction and the water's force "
                      "(\"free\"), on the ln cosh law of Watts (\"lncosh\"), on a displacement table (\"table\") or "
                      "with a constant acceleration (\"quadratic\")."),
        "friction_coefficient": Key(float, 0.0, _nonneg, "a Coulomb friction coefficient >= 0",
                                    "With motion = \"free\", the Coulomb friction coefficient on the incline.", unit="-"),
        "stop_distance_m": Key(float, None, _pos, "the travel in m after which the slide stops",
                               "The travel along direction after which the slide stops; required for motion = "
                               "\"free\"."),
        "stop_time_s": Key(float, None, _pos, "the time in s at which a prescribed slide comes to rest",
                           "A prescribed slide is at rest at this time: motion = \"lncosh\" starts braking at "
                           "stop_deceleration_m_s2 so as to stop then, \"table\" and \"quadratic\" brake from the "
                           "end of their law at the deceleration that takes."),
        "stop_deceleration_m_s2": Key(float, 10.0, _nonneg,
                                      "the braking deceleration before the stop, m/s2 (0: instant)",
                                      "The deceleration with which a slide brakes to its stop, or 0 to stop at once."),
        "acceleration_m_s2": Key(float, 0.0, _nonneg, "a > 0 in m/s2 of motion = \"quadratic\" (s = a t^2/2)",
                                 "With motion = \"quadratic\", the acceleration a of s = a t^2/2."),
        "accelerate_until_s": Key(float, 0.0, _nonneg,
                                  "t_s > 0 in s, the end of the acceleration of motion = \"quadratic\"",
                                  "With motion = \"quadratic\", the time at which the acceleration ends and the braking "
                                  "starts."),
        "added_mass_coefficient": Key(float, 1.0, _nonneg, "C_m >= 0 of the ln cosh law",
                                      "With motion = \"lncosh\", the added-mass coefficient C_m of the law.", unit="-"),
        "terminal_velocity_m_s": Key(float, 0.0, _nonneg, "u_t > 0 in m/s for motion = \"lncosh\"",
                                     "With motion = \"lncosh\", the terminal velocity u_t of the law."),
        "table_file": Key(str, "", None, "a two-column file (t in s, s in m), relative to the case file",
                          "With motion = \"table\", the displacement table from a file of columns t and s, s times "
                          "table_scale in m (further columns ignored), relative to the case file.", unit="s, m"),
        "table_s_m": Key(list, [], None, "a list of [t, s] pairs",
                         "With motion = \"table\", the displacement table inline, [[t, s], ...] with t increasing and "
                         "s times table_scale in m.",
                         unit="s, m"),
        "table_scale": Key(float, 1.0, _pos, "a factor turning the table's displacement into m",
                           "The factor that turns the table's displacement into m (0.001 for mm).", unit="m per unit"),
        "fill": Key(str, "layers", _one_of("layers", "lattice"),
                    "\"layers\" (rows along each face) or \"lattice\" (rows along the direction of motion)",
                    "How the slide is filled with particles: rows along each face, or a square lattice aligned "
                    "with the direction of motion."),
        "table_interpolation": Key(str, "pchip", _one_of("pchip", "linear"),
                                   "\"pchip\" (monotone cubic: continuous velocity) or \"linear\"",
                                   "With motion = \"table\", the interpolation between the table's rows."),
    },
    "water": {
        "name": Key(str, REQUIRED, None, "a name", "The water box's name (in messages)."),
        "box_m": Key(list, REQUIRED, _box, "[x0, x1, y0, y1] with x0 < x1 and y0 < y1",
                     "The box [x0, x1, y0, y1] of still water; the part on the water side of the walls and outside "
                     "the slides is filled, and its top y1 is the still-water level there."),
    },
}


def _typed(where, value, typ, fix):
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CaseError(f"{where}: expected a number, got {value!r}; give {fix}")
        return float(value)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(f"{where}: expected an integer, got {value!r}; give {fix}")
        return value
    if not isinstance(value, typ):
        raise CaseError(f"{where}: expected {typ.__name__}, got {value!r}; give {fix}")
    return value


def _section(table, spec, where):
    if not isinstance(table, dict):
        raise CaseError(f"{where}: expected a table; see runs/dambreak.toml for the layout")
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise CaseError(f"{where}.{unknown[0]}: unknown key; known keys are {', '.join(spec)}")
    out = {}
    for key, (typ, default, check, fix, *_) in spec.items():
        name = f"{where}.{key}"
        if key not in table:
            if default is REQUIRED:
                raise CaseError(f"{name}: missing required key; add {key} = {fix}")
            out[key] = default
            continue
        value = _typed(name, table[key], typ, fix)
        if check is not None and not check(value):
            raise CaseError(f"{name}: {value!r} is not allowed; give {fix}")
        out[key] = value
    return out


def _number_list(where, seq, n=None):
    vals = []
    for v in seq:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CaseError(f"{where}: {v!r} is not a finite number; give numbers in m")
        vals.append(float(v))
    if n is not None and len(vals) != n:
        raise CaseError(f"{where}: expected {n} numbers, got {len(vals)}; give {n}")
    return tuple(vals)


def _beside(name, case_path):
    """The file ``name`` of a case: relative to the case file's folder unless absolute."""
    path = Path(name)
    return path if path.is_absolute() or case_path is None else case_path.parent / path


def _number_file(key, name, case_path, columns, fix, exact=True):
    """The rows of numbers of a file that a case names (``walls.points_file``,
    ``slides.polygon_file``, ``slides.table_file``), each with its line number.

    ``name`` is relative to the case file's folder (``case_path``; the working directory for a
    case given as text). Columns are separated by commas, semicolons or whitespace; lines that
    are blank or start with ``#`` or ``%`` are skipped, as is the rest of a line after ``#``, and
    so is one header line (the first other line, when none of its fields is a number). A row has
    ``columns`` numbers (with ``exact=False``, at least that many: the first ``columns`` are
    kept). Returns ``[(line_number, (v1, ..., v_columns)), ...]``; raises :class:`CaseError`,
    naming ``key``, the file and the line, for a file that is missing, a folder, unreadable, not
    text, or with a line that is not ``columns`` finite numbers (``fix`` says what to give)."""
    import re

    path = _beside(name, case_path)
    if path.is_dir():
        raise CaseError(f"{key}: {path} is a folder; give the path of a file of {fix}, relative to the case file")
    if not path.is_file():
        raise CaseError(f"{key}: {path} not found; give the path of a file of {fix}, relative to the case file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(f"{key}: {path} is not a table of numbers (not text: byte 0x{exc.object[exc.start]:02x} "
                        f"at offset {exc.start}); give {fix}") from None
    except OSError as exc:
        raise CaseError(f"{key}: {path} cannot be read ({exc.strerror}); check its permissions") from None
    rows, header_allowed = [], True
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body or body.startswith("%"):
            continue
        fields = [f for f in re.split(r"[,;\s]+", body) if f]
        values = []
        for f in fields:
            try:
                values.append(float(f))
            except ValueError:
                values.append(None)
        if header_allowed and all(v is None for v in values):
            header_allowed = False  # one header line, before the first row
            continue
        header_allowed = False
        if None in values:
            raise CaseError(f"{key}: {path} line {number}: {body!r} is not a row of numbers; give {fix}")
        if len(values) < columns or (exact and len(values) != columns):
            count = f"{len(values)} column{'s' if len(values) != 1 else ''}"
            raise CaseError(f"{key}: {path} line {number} has {count}; give {fix}")
        bad = next((f for f, v in zip(fields, values[:columns]) if not math.isfinite(v)), None)
        if bad is not None:
            raise CaseError(f"{key}: {path} line {number}: {bad} is not a finite number; give {fix}")
        rows.append((number, tuple(values[:columns])))
    return rows


def _first_crossing(points, closed):
    """The first two edges of a polyline (``closed``: a polygon, its last vertex joined to its
    first) that cross, touch or fold back onto each other, as their start indices ``(i, j)``,
    ``i < j``, or None. A block of edges is compared with the edges whose bounding boxes reach
    its own (numpy): a profile of 10^4 points takes a fraction of a second."""
    import numpy as np

    p = np.asarray(points, dtype=float)
    a, b = (p, np.roll(p, -1, axis=0)) if closed else (p[:-1], p[1:])
    n = len(a)
    scale = float(np.ptp(p, axis=0).max()) or 1.0
    tol, eps = 1e-12 * scale, 1e-12 * scale * scale

    def cross(o, q, r):
        return (q[..., 0] - o[..., 0]) * (r[..., 1] - o[..., 1]) - (q[..., 1] - o[..., 1]) * (r[..., 0] - o[..., 0])

    def on(o, q, r):  # r, collinear with o-q, lies on the segment o-q
        return ((np.minimum(o[..., 0], q[..., 0]) - tol <= r[..., 0]) & (r[..., 0] <= np.maximum(o[..., 0], q[..., 0]) + tol)
                & (np.minimum(o[..., 1], q[..., 1]) - tol <= r[..., 1]) & (r[..., 1] <= np.maximum(o[..., 1], q[..., 1]) + tol))

    # neighbours share a vertex: they meet elsewhere only by folding back along one line
    e = b - a
    nxt = np.arange(n) + 1 if not closed else (np.arange(n) + 1) % n
    pairs = np.arange(n if closed else n - 1)
    turn = cross(np.zeros_like(e[pairs]), e[pairs], e[nxt[pairs]])
    fold = (np.abs(turn) <= eps) & (np.einsum("ij,ij->i", e[pairs], e[nxt[pairs]]) < 0)
    if fold.any():
        i = int(pairs[np.argmax(fold)])
        return tuple(sorted((i, int(nxt[i]))))
    block = 256
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    for i0 in range(0, n, block):
        i = np.arange(i0, min(n, i0 + block))[:, None]
        # the edges whose bounding boxes reach the block's
        near = np.all((lo <= hi[i0:i0 + block].max(axis=0) + tol) & (hi >= lo[i0:i0 + block].min(axis=0) - tol), axis=1)
        j = np.flatnonzero(near)
        keep = (j[None, :] >= i + 2) & ~(closed & (i == 0) & (j[None, :] == n - 1))
        if not keep.any():
            continue
        ai, bi, c, d = a[i], b[i], a[j][None, :], b[j][None, :]
        o1, o2, o3, o4 = cross(ai, bi, c), cross(ai, bi, d), cross(c, d, ai), cross(c, d, bi)
        hit = (((o1 * o2 < 0) & (o3 * o4 < 0))
               | ((np.abs(o1) <= eps) & on(ai, bi, c)) | ((np.abs(o2) <= eps) & on(ai, bi, d))
               | ((np.abs(o3) <= eps) & on(c, d, ai)) | ((np.abs(o4) <= eps) & on(c, d, bi))) & keep
        if hit.any():
            row = int(np.argmax(hit.any(axis=1)))
            return i0 + row, int(j[np.argmax(hit[row])])
    return None


def _geometry_points(key, d, case_path, minimum, closed):
    """The points of a wall line or slide outline (``key`` names the owner, e.g. ``walls[0]``),
    from its ``*_m`` list or its ``*_file`` (exactly one of them): at least ``minimum`` points, no
    point repeated next to itself, no edges that cross. For an outline (``closed``) a last vertex
    equal to the first is dropped. Returns a tuple of (x, y)."""
    inline, file_key = ("points_m", "points_file") if "points_file" in d else ("polygon_m", "polygon_file")
    given_file = bool(d[file_key])
    if d[inline] is not None and given_file:
        raise CaseError(f"{key}.{file_key}: conflicts with {inline} (both give the points); give only one of them")
    what = "outline" if closed else "wall line"
    fix = "two columns, x and y in m, one point a line"
    if given_file:
        path = _beside(d[file_key], case_path)
        where = f"{key}.{file_key}: {path}"
        rows = _number_file(f"{key}.{file_key}", d[file_key], case_path, 2, fix)
        pts = [row for _, row in rows]
        label = [f"line {number}" for number, _ in rows]
    else:
        if d[inline] is None:
            raise CaseError(f"{key}.{inline}: missing required key; add {inline} = a list of at least {minimum} "
                            f"[x, y] points, or {file_key} = the path of a file of {fix}")
        where = f"{key}.{inline}"
        pts = [_number_list(f"{where}[{i}]", p if isinstance(p, list) else [p], 2) for i, p in enumerate(d[inline])]
        label = [f"point {i}" for i in range(len(pts))]
    if closed and len(pts) > 1 and pts[-1] == pts[0]:
        pts, label = pts[:-1], label[:-1]
    if len(pts) < minimum:
        raise CaseError(f"{where}: {len(pts)} point{'s' if len(pts) != 1 else ''}, fewer than {minimum}; give at "
                        f"least {minimum} ({fix})")
    for k in range(1, len(pts)):
        if pts[k] == pts[k - 1]:
            raise CaseError(f"{where}: {label[k]} repeats {label[k - 1]} {list(pts[k])}; remove the duplicate")
    crossing = _first_crossing(pts, closed)
    if crossing is not None:
        i, j = crossing
        nxt = lambda k: label[(k + 1) % len(pts)]  # noqa: E731
        raise CaseError(f"{where}: the {what} crosses itself (the edge from {label[i]} to {nxt(i)} meets the edge "
                        f"from {label[j]} to {nxt(j)}); give the points in order along the {what}")
    return tuple(tuple(p) for p in pts)


def _slide_shape(where, d, given, case_path=None):
    """The slide's polygon and direction of motion from its keys: ``polygon_m`` (or the file
    ``polygon_file``, relative to ``case_path``'s folder) and ``direction`` as given, or a shape
    by its parameters (:data:`SHAPES`; :func:`isph_mpi.model.geometry.truncated_cosine_polygon`,
    :func:`isph_mpi.model.geometry.wedge_polygon`), whose ``incline_deg`` also gives the direction
    unless ``direction`` says the same."""
    from . import geometry

    shape = d["shape"]
    params = {"polygon": ((), ("polygon_m", "polygon_file")), **SHAPES}
    needed, optional = params[shape]
    for key in sorted(k for req, opt in params.values() for k in req + opt
                      if k in given and k not in needed + optional):
        owner = next(n for n, (req, opt) in params.items() if key in req + opt)
        raise CaseError(f"{where}.{key}: not a parameter of shape = \"{shape}\" (it belongs to shape = "
                        f"\"{owner}\"); remove it or set shape = \"{owner}\"")
    for key in needed:
        if d[key] is None:
            fix = ARRAY_SCHEMA["slides"][key][3]
            raise CaseError(f"{where}.{key}: missing required key for shape = \"{shape}\"; add {key} = {fix}")
    if shape == "polygon":
        poly = _geometry_points(where, d, case_path, 3, closed=True)
    elif shape == "truncated_cosine":
        if d["length_m"] > d["cosine_length_m"]:
            raise CaseError(f"{where}.length_m: {d['length_m']} m is longer than cosine_length_m = "
                            f"{d['cosine_length_m']} m (the thickness would be negative at the ends); give Lm <= L0")
        mid = _number_list(f"{where}.midpoint_m", d["midpoint_m"], 2)
        poly = geometry.truncated_cosine_polygon(mid, d["incline_deg"], d["thickness_m"], d["length_m"],
                                                 d["cosine_length_m"], d["top_points"])
    else:
        corner = _number_list(f"{where}.corner_m", d["corner_m"], 2)
        poly = geometry.wedge_polygon(corner, d["incline_deg"], d["length_m"])
    if d["direction"] is None:
        if d["incline_deg"] is None:
            raise CaseError(f"{where}.direction: missing required key; add direction = [dx, dy], the direction "
                            f"down the incline")
        return poly, geometry.incline_direction(d["incline_deg"])
    direction = _number_list(f"{where}.direction", d["direction"], 2)
    if math.hypot(*direction) == 0:
        raise CaseError(f"{where}.direction: zero vector; give the direction down the incline, e.g. [1, -1]")
    if d["incline_deg"] is not None:
        tx, ty = geometry.incline_direction(d["incline_deg"])
        off = math.degrees(abs(math.atan2(tx * direction[1] - ty * direction[0], tx * direction[0] + ty * direction[1])))
        if off > 0.01:
            raise CaseError(f"{where}.direction: {list(direction)} is {off:.3g} deg off the incline of incline_deg = "
                            f"{d['incline_deg']:g}; remove direction (the incline gives it) or make them agree")
    return poly, direction


def _check_stop(where, d, given, table):
    """How a slide's motion ends: one of the stop keys, never two that decide the same thing.

    * ``free``: at ``stop_distance_m`` (required; its forces decide when).
    * ``lncosh``: at ``stop_distance_m`` or at ``stop_time_s`` (one of them: the law never ends by
      itself), braking at ``stop_deceleration_m_s2``.
    * ``table`` and ``quadratic``: the law ends at the table's last time or at ``accelerate_until_s``
      and the slide brakes to rest from there, at ``stop_deceleration_m_s2`` or so that it is at rest
      at ``stop_time_s`` (the deceleration is then computed, so the two are not given together);
      ``stop_distance_m`` is optional, a travel at which it stops at once, and not given with
      ``stop_time_s``.
    """
    motion, t_stop = d["motion"], d["stop_time_s"]
    if motion == "free":
        if t_stop is not None:
            raise CaseError(f"{where}.stop_time_s: a free slide's forces decide when it stops; "
                            f"remove stop_time_s and give stop_distance_m")
        if d["stop_distance_m"] is None:
            raise CaseError(f"{where}.stop_distance_m: missing required key for motion = \"free\"; "
                            f"add stop_distance_m = the travel in m after which the slide stops")
        return
    if t_stop is not None and d["stop_distance_m"] is not None:
        raise CaseError(f"{where}.stop_time_s: conflicts with stop_distance_m (both say where the motion ends); "
                        f"give only one of them")
    if motion == "lncosh":
        if t_stop is None and d["stop_distance_m"] is None:
            raise CaseError(f"{where}.stop_distance_m: motion = \"lncosh\" never ends by itself; "
                            f"add stop_distance_m (m) or stop_time_s (s)")
        return
    if t_stop is None:
        return
    if "stop_deceleration_m_s2" in given:
        raise CaseError(f"{where}.stop_deceleration_m_s2: conflicts with stop_time_s (the braking that ends "
                        f"the {motion} motion at rest at stop_time_s is computed); give only one of them")
    t_end, what = (table[0][-1], "the table's last time") if motion == "table" else \
        (d["accelerate_until_s"], "accelerate_until_s")
    if t_stop <= t_end:
        raise CaseError(f"{where}.stop_time_s: {t_stop:g} s is not after {what} ({t_end:g} s), where the "
                        f"braking starts; give a later time, or remove it and set stop_deceleration_m_s2 = 0 "
                        f"to stop there at once")


def load_case(path) -> Case:
    """Read and validate the case file at ``path`` (TOML, UTF-8) and return its :class:`Case`.

    Files the case names (``walls.points_file``, ``slides.polygon_file``, ``slides.table_file``)
    are read relative to the case file's folder. Raises :class:`CaseError` with one line (the key,
    the problem, the fix) on any problem, before anything is allocated."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(f"case file {path}: is a folder; give the path of a .toml file such as runs/dambreak.toml")
    if not path.is_file():
        raise CaseError(f"case file {path}: not found; give the path of a .toml file such as runs/dambreak.toml")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(f"case file {path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
                        f"{exc.start}); give a TOML text file such as runs/dambreak.toml") from None
    except OSError as exc:
        raise CaseError(f"case file {path}: cannot be read ({exc.strerror}); check its permissions") from None
    return parse_case(text, path)


def parse_case(text: str, path: Path | None = None) -> Case:
    """Validate the TOML ``text`` of a case against the schema (:data:`SCHEMA`,
    :data:`OPTIONAL_SCHEMA`, :data:`ARRAY_SCHEMA`) and return its :class:`Case`.

    ``path`` is where the text came from: files the case names are read relative to its folder
    (to the working directory when it is None), and it is kept for provenance. Raises
    :class:`CaseError` with one line naming the key and the fix on any problem."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"case file {path or '<text>'}: not valid TOML ({exc}); fix the syntax") from None
    known = set(SCHEMA) | set(ARRAY_SCHEMA) | set(OPTIONAL_SCHEMA)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise CaseError(f"[{unknown[0]}]: unknown section; known sections are {', '.join(sorted(known))}")
    sec = {name: _section(raw.get(name, {}), spec, name) for name, spec in SCHEMA.items()}
    for name in ("case", "time", "particles", "domain"):
        if name not in raw:
            raise CaseError(f"[{name}]: missing required section; add it (see runs/dambreak.toml)")

    walls = []
    for k, tab in enumerate(raw.get("walls", [])):
        d = _section(tab, ARRAY_SCHEMA["walls"], f"walls[{k}]")
        pts = _geometry_points(f"walls[{k}]", d, path, 2, closed=False)
        walls.append(Wall(d["name"], pts, d["fluid_side"]))
    if not walls:
        raise CaseError("[[walls]]: no walls; add at least one [[walls]] polyline that holds the water")
    water = []
    for k, tab in enumerate(raw.get("water", [])):
        d = _section(tab, ARRAY_SCHEMA["water"], f"water[{k}]")
        water.append(Water(d["name"], _number_list(f"water[{k}].box_m", d["box_m"], 4)))
    if not water:
        raise CaseError("[[water]]: no water; add a [[water]] block with box_m = [x0, x1, y0, y1]")

    slides = []
    for k, tab in enumerate(raw.get("slides", [])):
        d = _section(tab, ARRAY_SCHEMA["slides"], f"slides[{k}]")
        where = f"slides[{k}] ({d['name']})"
        poly, direction = _slide_shape(where, d, tab, path)
        outline_key = "polygon_file" if d["polygon_file"] else "polygon_m"
        area = 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1]))
        if abs(area) < 1e-12:
            raise CaseError(f"{where}.{outline_key}: the polygon has no area; give the vertices of the cross-section")
        table = ((), ())
        if d["motion"] == "table":
            rows, key = d["table_s_m"], f"{where}.table_s_m"
            if d["table_file"]:
                key = f"{where}.table_file"
                rows = [list(row) for _, row in _number_file(key, d["table_file"], path, 2, "two columns, t in s and s",
                                                             exact=False)]
            if len(rows) < 2:
                raise CaseError(f"{where}: motion = \"table\" needs table_file or table_s_m with at least two rows")
            rows = [_number_list(f"{key}[{i}]", r if isinstance(r, list) else [r], 2) for i, r in enumerate(rows)]
            ts = [float(r[0]) for r in rows]
            ss = [float(r[1]) * d["table_scale"] for r in rows]
            if any(b <= a for a, b in zip(ts, ts[1:])):
                raise CaseError(f"{where}: table times must increase; sort the table")
            table = (tuple(ts), tuple(ss))
        if d["motion"] == "lncosh" and d["terminal_velocity_m_s"] <= 0:
            raise CaseError(f"{where}.terminal_velocity_m_s: needed (> 0) for motion = \"lncosh\"")
        if d["motion"] == "quadratic":
            for key in ("acceleration_m_s2", "accelerate_until_s"):
                if d[key] <= 0:
                    raise CaseError(f"{where}.{key}: needed (> 0) for motion = \"quadratic\"; give {ARRAY_SCHEMA['slides'][key][3]}")
        _check_stop(where, d, tab, table)
        rho_f = sec["fluid"]["density_kg_m3"]
        slides.append(Slide(d["name"], poly, direction, d["density_kg_m3"], d["motion"], d["friction_coefficient"],
                            d["stop_distance_m"] or math.inf, d["added_mass_coefficient"], d["terminal_velocity_m_s"],
                            table, d["stop_deceleration_m_s2"], abs(area), d["density_kg_m3"] / rho_f,
                            d["table_interpolation"], d["fill"], d["acceleration_m_s2"], d["accelerate_until_s"],
                            d["stop_time_s"], d["shape"], outline_key))
    files = [(tab[key], _beside(tab[key], path)) for tab in [*raw.get("walls", []), *raw.get("slides", [])]
             for key in ("points_file", "polygon_file", "table_file") if tab.get(key)]
    files_sha256 = tuple(hashlib.sha256(f.read_bytes()).hexdigest() for _, f in files)  # read and checked above
    wave = _initial_wave(raw["initial_wave"], water) if "initial_wave" in raw else None
    beach = sec["runup"]["beach_m"]
    beach = tuple(_number_list(f"runup.beach_m[{i}]", b, 2) for i, b in enumerate(beach)) if beach else None

    t, p, f, s = sec["time"], sec["particles"], sec["fluid"], sec["solver"]
    if t["end_s"] <= t["start_s"]:
        raise CaseError(f"time.end_s: {t['end_s']} s is not after time.start_s = {t['start_s']} s; give a later end time")
    if t["dt_min_s"] >= t["dt_max_s"]:
        raise CaseError("time.dt_min_s: must be smaller than time.dt_max_s; lower dt_min_s")
    if t["output_interval_s"] > t["end_s"] - t["start_s"]:
        raise CaseError(f"time.output_interval_s: {t['output_interval_s']} s is longer than the run "
                        f"({t['end_s'] - t['start_s']:g} s); give a shorter interval, or 0 for the first and last "
                        f"snapshots only")
    out_times = _number_list("time.output_times_s", t["output_times_s"])
    for v in out_times:
        if v > t["end_s"] + 1e-12 or v < t["start_s"]:
            raise CaseError(f"time.output_times_s: {v} s lies outside [start_s, end_s]; remove it or raise time.end_s")
    gravity = _number_list("fluid.gravity_m_s2", f["gravity_m_s2"], 2)
    if math.hypot(*gravity) == 0.0:
        # the free surface's pressure, the hydrostatic start and the wall extension need a 'down'
        raise CaseError("fluid.gravity_m_s2: [0, 0] is not supported (the free-surface and wall conditions need "
                        "gravity); give e.g. [0.0, -9.81]")
    opts = {}
    for k, v in s["petsc_options"].items():
        if not isinstance(v, (str, int, float, bool)):
            raise CaseError(f"solver.petsc_options.{k}: {v!r} is not a scalar; give a string or number")
        opts[k.lstrip("-").removeprefix("ppe_")] = v
    gauges = []
    for gname, gx in sec["gauges"]["x_m"].items():
        gauges.append(Gauge(gname, _number_list(f"gauges.x_m.{gname}", [gx], 1)[0]))
    probes = []
    for pname, pt in sec["probes"]["points_m"].items():
        if not isinstance(pt, list):
            raise CaseError(f"probes.points_m.{pname}: {pt!r} is not a point; give [x, y] in m")
        probes.append(Probe(pname, _number_list(f"probes.points_m.{pname}", pt, 2)))
    case = Case(
        name=sec["case"]["name"], title=sec["case"]["title"], path=path, text=text,
        end_s=t["end_s"], start_s=t["start_s"], output_interval_s=t["output_interval_s"],
        output_times_s=out_times, cfl=t["cfl"], force_factor=t["force_factor"],
        viscous_factor=t["viscous_factor"], pressure_factor=t["pressure_factor"], dt_max_s=t["dt_max_s"], dt_min_s=t["dt_min_s"],
        dt_initial_s=t["dt_initial_s"],
        spacing_m=p["spacing_m"], h_factor=p["h_factor"], kernel=p["kernel"], wall_layers=p["wall_layers"],
        density_kg_m3=f["density_kg_m3"], kinematic_viscosity_m2_s=f["kinematic_viscosity_m2_s"],
        gravity_m_s2=gravity, turbulence=f["turbulence"], smagorinsky_coefficient=f["smagorinsky_coefficient"],
        ppe_source=s["ppe_source"], blend_alpha=s["blend_alpha"],
        density_relaxation=s["density_relaxation"],
        density_relaxation_time_factor=s["density_relaxation_time_factor"], pressure_gradient=s["pressure_gradient"],
        free_surface_threshold=s["free_surface_threshold"], surface_transition=s["surface_transition"], surface_pressure=s["surface_pressure"],
        shifting_coefficient=s["shifting_coefficient"], shifting_max_fraction=s["shifting_max_fraction"],
        shifting_surface=s["shifting_surface"],
        rebalance_threshold=s["rebalance_threshold"], petsc_options=opts,
        clamp_negative_pressure=s["clamp_negative_pressure"], max_speed_m_s=s["max_speed_m_s"],
        push_out=s["push_out"], wall_no_penetration=s["wall_no_penetration"],
        collision_distance=s["collision_distance"], collision_restitution=s["collision_restitution"],
        artificial_viscosity=s["artificial_viscosity"], fast_speed_m_s=s["fast_speed_m_s"],
        wall_response_cfl=s["wall_response_cfl"], slide_response_cfl=s["slide_response_cfl"],
        slide_tangential_gradient=s["slide_tangential_gradient"],
        domain_box_m=_number_list("domain.box_m", sec["domain"]["box_m"], 4),
        walls=tuple(walls), water=tuple(water), gauges=tuple(gauges),
        gauge_interval_s=sec["gauges"]["interval_s"],
        probes=tuple(probes), probe_interval_s=sec["probes"]["interval_s"],
        probe_patch_m=sec["probes"]["patch_m"], vtk_enabled=sec["output"]["vtk"],
        slides=tuple(slides), runup_beach_m=beach, initial_wave=wave,
        checkpoint_enabled=sec["checkpoint"]["enabled"], checkpoint_interval_s=sec["checkpoint"]["interval_s"],
        checkpoint_wall_interval_s=sec["checkpoint"]["wall_interval_s"], checkpoint_keep=sec["checkpoint"]["keep"],
        files=tuple(files), files_sha256=files_sha256,
    )
    _check_geometry(case)
    return case


def _initial_wave(table, water) -> InitialWave:
    """``[initial_wave]``: its keys, and a crest that stands on a water box as deep as ``depth_m``.

    The still level is the top of the water box under the crest; the wave is
    ``eta = H sech^2(gamma (x - X1)/d)`` above it (:mod:`isph_mpi.model.wave`)."""
    d = _section(table, OPTIONAL_SCHEMA["initial_wave"], "initial_wave")
    if d["height_m"] > 0.78 * d["depth_m"]:
        raise CaseError(f"initial_wave.height_m: {d['height_m']:g} m is more than 0.78 depth_m (a solitary wave "
                        f"that high breaks at once); give at most {0.78 * d['depth_m']:.3g} m")
    under = [w for w in water if w.box_m[0] <= d["crest_x_m"] <= w.box_m[1]]
    if not under:
        raise CaseError(f"initial_wave.crest_x_m: {d['crest_x_m']:g} m is over no [[water]] box; "
                        f"put the crest over the still water")
    box = max(under, key=lambda w: w.box_m[3]).box_m
    depth = box[3] - box[2]
    if abs(depth - d["depth_m"]) > 1e-6 * depth:
        raise CaseError(f"initial_wave.depth_m: {d['depth_m']:g} m is not the depth of the water box under the crest "
                        f"({depth:g} m); give depth_m = {depth:g}")
    return InitialWave(d["height_m"], d["depth_m"], d["crest_x_m"], d["direction"], d["theory"], box[3], box)


def _check_wall_layers(case: Case) -> None:
    """The walls' boundary particles (``boundary_layers`` rows behind each wall line, O(sqrt N)
    of them) must lie in the domain box: a coarse ``--spacing`` could otherwise put them outside
    it, and the run would stop at its first step with a particle "outside the domain"."""
    from .geometry import all_wall_particles

    if not case.walls:
        return
    length = sum(math.dist(a, b) for w in case.walls for a, b in zip(w.points_m, w.points_m[1:]))
    if length / case.spacing_m * case.boundary_layers > 2e5:
        return  # a fine spacing: layers this thin are not what reaches out (and the memory check comes later)
    pts = all_wall_particles(case.walls, case.spacing_m, case.boundary_layers)
    x0, x1, y0, y1 = case.domain_box_m
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    if lo[0] < x0 or hi[0] > x1 or lo[1] < y0 or hi[1] > y1:
        need = [min(x0, lo[0]), max(x1, hi[0]), min(y0, lo[1]), max(y1, hi[1])]
        raise CaseError(f"domain.box_m: at particles.spacing_m = {case.spacing_m:g} m the walls' "
                        f"{case.boundary_layers} layers of boundary particles reach outside it; enlarge it to at "
                        f"least [{', '.join(f'{v:.4g}' for v in need)}] or lower the spacing")


def _check_geometry(case: Case) -> None:
    x0, x1, y0, y1 = case.domain_box_m
    dx = case.spacing_m
    for wall in case.walls:
        for pt in wall.points_m:
            if not (x0 <= pt[0] <= x1 and y0 <= pt[1] <= y1):
                raise CaseError(f"walls ({wall.name}): point {pt} lies outside domain.box_m; enlarge the domain box")
    for wat in case.water:
        a, b, c, d = wat.box_m
        if not (x0 <= a and b <= x1 and y0 <= c and d <= y1):
            raise CaseError(f"water ({wat.name}).box_m: {wat.box_m} is not inside domain.box_m; shrink it")
        if (b - a) < dx or (d - c) < dx:
            raise CaseError(f"water ({wat.name}).box_m: smaller than one particle spacing {dx} m; "
                            "enlarge the box or lower particles.spacing_m")
    for g in case.gauges:
        if not (x0 < g.x_m < x1):
            raise CaseError(f"gauges.x_m.{g.name}: x = {g.x_m} m lies outside the domain; move the gauge")
    _check_probes(case)
    _check_wall_layers(case)
    wave = case.initial_wave
    if wave is not None and wave.height_m < 2 * dx:
        raise CaseError(f"particles.spacing_m: {dx} m is too coarse for the initial wave ({wave.height_m:g} m high: "
                        f"fewer than 2 rows); use at most {wave.height_m / 2:.3g} m")
    if wave is not None and wave.still_level_m + wave.height_m > y1:
        raise CaseError(f"initial_wave.height_m: the crest ({wave.still_level_m + wave.height_m:g} m) is above "
                        f"domain.box_m; raise the box's y_max")
    for sl in case.slides:
        for pt in sl.polygon_m:
            if not (x0 <= pt[0] <= x1 and y0 <= pt[1] <= y1):
                key = sl.outline_key if sl.shape == "polygon" else f"shape = \"{sl.shape}\""
                raise CaseError(f"slides ({sl.name}).{key}: vertex ({pt[0]:.6g}, {pt[1]:.6g}) lies outside "
                                f"domain.box_m; enlarge the box or move the slide")
        perimeter = sum(math.dist(a, b) for a, b in zip(sl.polygon_m, sl.polygon_m[1:] + sl.polygon_m[:1]))
        thickness = 2 * sl.area_m2 / perimeter  # the inradius of a triangle, a fair measure otherwise
        if thickness < 1.5 * dx:
            raise CaseError(f"particles.spacing_m: {dx} m is too coarse for slide {sl.name} "
                            f"({thickness:.3g} m thick); use at most {thickness / 1.5:.3g} m")
    width = x1 - x0
    if dx > width / 4:
        raise CaseError(f"particles.spacing_m: {dx} m is too coarse for a {width} m domain; lower it")


class SensorSite(NamedTuple):
    """Where a wall sensor sits (:func:`sensor_site`): the wall segment from ``a`` to ``b`` nearest
    to the probe point, its unit ``tangent`` (a to b) and unit ``normal`` into the water, its
    ``length``, the probe's position ``s`` along it from ``a`` (the foot of the perpendicular,
    clipped to the segment) and ``distance`` from it (m)."""

    wall: str
    a: tuple
    b: tuple
    tangent: tuple
    normal: tuple
    length: float
    s: float
    distance: float


def sensor_site(point, walls) -> SensorSite | None:
    """The wall segment a sensor at ``point`` sits on: the nearest segment of all wall lines
    (the first of equals); None without walls."""
    import numpy as np

    p = np.asarray(point, dtype=float)
    best = None
    for wall in walls:
        pts = np.asarray(wall.points_m, dtype=float)
        for k in range(len(pts) - 1):
            a, b = pts[k], pts[k + 1]
            length = float(np.linalg.norm(b - a))
            t = (b - a) / length
            n = np.array([-t[1], t[0]]) if wall.fluid_side == "left" else np.array([t[1], -t[0]])
            s = float(np.clip((p - a) @ t, 0.0, length))
            dist = float(np.linalg.norm(p - (a + s * t)))
            if best is None or dist < best.distance - 1e-12:
                best = SensorSite(wall.name, *(tuple(float(v) for v in u) for u in (a, b, t, n)), length, s, dist)
    return best


def _check_probes(case: Case) -> None:
    """A probe must lie in the domain, on the fluid side of (or on) every wall line and outside
    every slide at its start position. With ``probes.patch_m > 0`` (wall sensors) each probe must
    also sit on a wall line (within one spacing of its nearest segment), and its patch must lie on
    that segment: no longer than it, and not reaching past either end."""
    import numpy as np

    from .geometry import inside_polygon, signed_wall_distance

    x0, x1, y0, y1 = case.domain_box_m
    tol = 1e-6 * case.spacing_m
    patch = case.probe_patch_m
    for pr in case.probes:
        x, y = pr.point_m
        if not (x0 < x < x1 and y0 < y < y1):
            raise CaseError(f"probes.points_m.{pr.name}: {list(pr.point_m)} lies outside domain.box_m; move the probe")
        d = float(signed_wall_distance(np.array([pr.point_m]), case.walls)[0])
        if d < -tol:
            raise CaseError(f"probes.points_m.{pr.name}: {list(pr.point_m)} lies {-d:.3g} m inside a wall; "
                            "put the probe on the wall line or on its water side")
        for sl in case.slides:
            if inside_polygon(np.array([pr.point_m]), sl.polygon_m)[0]:
                raise CaseError(f"probes.points_m.{pr.name}: {list(pr.point_m)} lies inside slide {sl.name}; "
                                "move the probe")
        if patch <= 0:
            continue
        site = sensor_site(pr.point_m, case.walls)
        if site is None or site.distance > case.spacing_m + tol:
            off = "there are no walls" if site is None else f"it lies {site.distance:.3g} m off every wall line"
            raise CaseError(f"probes.points_m.{pr.name}: a wall sensor (probes.patch_m = {patch:g} m) must sit on a "
                            f"wall line, and {off}; move the probe onto a wall or set probes.patch_m = 0")
        if patch > site.length + tol:
            raise CaseError(f"probes.patch_m: the {patch:g} m sensor patch of probe {pr.name} is larger than the wall "
                            f"segment it sits on ({site.wall}, {site.length:.6g} m long); lower probes.patch_m")
        past = max(0.5 * patch - site.s, site.s + 0.5 * patch - site.length)
        if past > tol:
            raise CaseError(f"probes.patch_m: the {patch:g} m sensor patch of probe {pr.name} reaches {past:.3g} m past "
                            f"the end of its wall segment ({site.wall}, from {list(site.a)} to {list(site.b)}); "
                            "move the probe or lower probes.patch_m")
