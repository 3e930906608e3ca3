"""Case files: TOML -> validated, typed objects, before any rank allocates particle memory.

A case file is data: geometry, water, gauges, output times and solver options,
with units in the key names. Every problem is reported as one :class:`CaseError` naming the key
and the fix; the command line turns it into one line on stderr and exit status 2.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .geometry import Wall


class CaseError(ValueError):
    """A case file that cannot be run. ``str(err)`` is one line: key, problem, fix."""


# --------------------------------------------------------------------------------------------
# typed objects
@dataclass(frozen=True)
class Water:
    name: str
    box_m: tuple  # (x0, x1, y0, y1)


@dataclass(frozen=True)
class Slide:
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
    name: str
    x_m: float


@dataclass(frozen=True)
class Probe:
    """A pressure probe: a point on a wall (or in the water) whose pressure is sampled."""
    name: str
    point_m: tuple  # (x, y)


@dataclass
class Case:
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

    @property
    def h_m(self) -> float:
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
        """SHA-256 of the case file's text (provenance; a restart checks it)."""
        import hashlib

        return hashlib.sha256(self.text.encode()).hexdigest()

    def with_overrides(self, spacing_m=None, end_s=None, realisation=None) -> "Case":
        """Command-line overrides, re-validated."""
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
# schema: section -> key -> (type, default or REQUIRED, check, fix hint)
REQUIRED = object()


def _pos(v):
    return v > 0 and math.isfinite(v)


def _nonneg(v):
    return v >= 0 and math.isfinite(v)


def _frac(v):
    return 0 < v <= 1


SCHEMA = {
    "case": {
        "name": (str, REQUIRED, lambda v: bool(v.strip()), "a short name such as \"dambreak\""),
        "title": (str, "", None, "a one-line description"),
    },
    "time": {
        "end_s": (float, REQUIRED, _pos, "a positive end time in s"),
        "start_s": (float, 0.0, _nonneg, "0 or a positive start time in s"),
        "output_interval_s": (float, 0.0, _nonneg, "a positive interval in s, or 0 for none"),
        "output_times_s": (list, [], None, "a list of times in s"),
        "cfl": (float, 0.2, lambda v: 0 < v <= 1, "a Courant number in (0, 1], e.g. 0.2"),
        "force_factor": (float, 0.25, lambda v: 0 < v <= 1, "a number in (0, 1], e.g. 0.25"),
        "viscous_factor": (float, 0.125, lambda v: 0 < v <= 1, "a number in (0, 1], e.g. 0.125"),
        "pressure_factor": (float, 0.5, lambda v: 0 < v <= 2, "a number in (0, 2], e.g. 0.5"),
        "dt_max_s": (float, 0.005, _pos, "a positive time step cap in s"),
        "dt_min_s": (float, 1e-8, _pos, "a positive time step floor in s"),
        "dt_initial_s": (float, 0.0, _nonneg, "a positive first time step in s, or 0 for automatic"),
    },
    "particles": {
        "spacing_m": (float, REQUIRED, _pos, "a positive particle spacing in m, e.g. 0.01"),
        "h_factor": (float, 1.3, lambda v: 1.0 <= v <= 2.0, "h/dx between 1.0 and 2.0, e.g. 1.3"),
        "kernel": (str, "cubic_spline", lambda v: v in ("cubic_spline", "wendland_c2"),
                   "\"cubic_spline\" or \"wendland_c2\""),
        "wall_layers": (int, 0, lambda v: 0 <= v <= 10, "0 (automatic) or a layer count up to 10"),
    },
    "fluid": {
        "density_kg_m3": (float, 1000.0, _pos, "a positive density in kg/m3, e.g. 1000"),
        "kinematic_viscosity_m2_s": (float, 1e-6, _nonneg, "a kinematic viscosity >= 0 in m2/s, e.g. 1e-6"),
        "gravity_m_s2": (list, [0.0, -9.81], lambda v: len(v) == 2, "two numbers [gx, gy] in m/s2"),
        "turbulence": (str, "none", lambda v: v in ("none", "sps"), "\"none\" or \"sps\" (Smagorinsky eddy viscosity)"),
        "smagorinsky_coefficient": (float, 0.12, lambda v: 0.0 < v <= 0.5, "a coefficient in (0, 0.5], e.g. 0.12"),
    },
    "solver": {
        "ppe_source": (str, "blend",
                       lambda v: v in ("density_invariant", "divergence_free", "blend"),
                       "\"density_invariant\", \"divergence_free\" or \"blend\""),
        "blend_alpha": (float, 0.1, lambda v: 0 <= v <= 1,
                        "a weight in [0, 1]: the largest fraction of a density error removed in one step"),
        "density_relaxation": (str, "per_step", lambda v: v in ("time_scale", "per_step", "none"),
                               "\"time_scale\" (errors relaxed over a fixed time), \"per_step\" "
                               "(a fraction blend_alpha per step) or \"none\""),
        "density_relaxation_time_factor": (float, 1.0, _pos,
                                           "tau / sqrt(h/|g|) > 0 of the blend's density relaxation, e.g. 1"),
        "pressure_gradient": (str, "contact",
                              lambda v: v in ("contact", "corrected_difference", "symmetric"),
                              "\"contact\", \"corrected_difference\" or \"symmetric\""),
        "free_surface_threshold": (float, 1.5, lambda v: 0 < v < 2, "a value of div r in (0, 2), e.g. 1.5"),
        "surface_transition": (float, 0.0, lambda v: 0 <= v < 0.5,
                               "a width in div r in [0, 0.5) of the free-surface transition, e.g. 0.2, or 0 for none"),
        "surface_pressure": (str, "depth", lambda v: v in ("depth", "zero"), "\"depth\" or \"zero\""),
        "shifting_coefficient": (float, 2.0, _nonneg, "A >= 0 in D = A h |u| dt, e.g. 2"),
        "shifting_max_fraction": (float, 0.2, lambda v: 0 <= v <= 1, "a fraction of dx in [0, 1]"),
        "shifting_surface": (str, "tangential", lambda v: v in ("tangential", "none"),
                             "\"tangential\" (the shift along the surface only) or \"none\" (no shift at and next "
                             "to the free surface)"),
        "rebalance_threshold": (float, 0.1, _pos, "a load imbalance fraction, e.g. 0.1"),
        "clamp_negative_pressure": (bool, True, None, "true or false"),
        "max_speed_m_s": (float, 0.0, _nonneg, "a speed limit for spray in m/s (a safety valve), or 0 for none"),
        "artificial_viscosity": (float, 0.0, lambda v: 0 <= v <= 1,
                                 "alpha >= 0 of the artificial viscosity on approaching pairs, e.g. 0.05, or 0"),
        "wall_no_penetration": (bool, False, None,
                                "true (fluid closer than dx to a wall or slide particle loses its approaching normal "
                                "velocity) or false"),
        "collision_distance": (float, 0.85, lambda v: 0 <= v < 1,
                               "r_c / dx in [0, 1) below which approaching pairs collide inelastically, e.g. 0.85, "
                               "or 0 for none"),
        "collision_restitution": (float, 0.2, lambda v: 0 <= v <= 1,
                                  "a coefficient of restitution in [0, 1] for the collisions, e.g. 0.2"),
        "push_out": (bool, False, None,
                     "true (safety valve: put fluid found behind a wall or inside a slide back) or false"),
        "wall_response_cfl": (float, 0.0, lambda v: 0 <= v <= 1,
                              "C in [0, 1]: the walls answer a fluid particle's approach over max(dt, C h / max(u_max, sqrt(g h))) "
                              "instead of one step, e.g. 0.2, or 0 for one step"),
        "slide_response_cfl": (float, 0.2, lambda v: 0 <= v <= 1,
                               "C in [0, 1]: the slides' faces answer a fluid particle's approach over "
                               "max(dt, C h / max(u_max, sqrt(g h))) instead of one step, e.g. 0.2, or 0 for one step"),
        "slide_tangential_gradient": (str, "slide", lambda v: v in ("slide", "fluid"),
                                      "\"slide\" (the slide frame's hydrostatic estimate along a moving slide's faces) or "
                                      "\"fluid\" (each fluid particle's own lagged g - a, rho0 (g - a) estimating its pressure gradient)"),
        "fast_speed_m_s": (float, 0.0, _nonneg,
                           "the speed above which summary.json counts a fluid particle-step as fast, in m/s, "
                           "or 0 for 2 sqrt(g H) of the tallest water box"),
        "petsc_options": (dict, {}, None, "a table of PETSc options without the ppe_ prefix"),
    },
    "domain": {
        "box_m": (list, REQUIRED, lambda v: len(v) == 4 and v[0] < v[1] and v[2] < v[3],
                  "[x_min, x_max, y_min, y_max] with min < max"),
    },
    "gauges": {
        "interval_s": (float, 0.01, _pos, "a positive sampling interval in s"),
        "x_m": (dict, {}, None, "a table name = x position in m"),
    },
    "probes": {
        "interval_s": (float, 0.001, _pos, "a positive sampling interval in s, e.g. 0.001"),
        "points_m": (dict, {}, None, "a table name = [x, y] in m"),
    },
    "output": {
        "vtk": (bool, True, None, "true or false"),
    },
    "checkpoint": {
        "enabled": (bool, True, None, "true or false"),
        "interval_s": (float, 0.0, _nonneg,
                       "a simulated-time interval in s, or 0 for a checkpoint at every snapshot time"),
        "wall_interval_s": (float, 1800.0, _nonneg, "a wall-clock interval in s, or 0 for none"),
        "keep": (int, 2, lambda v: v >= 1, "how many complete checkpoints to keep, at least 1"),
    },
    "runup": {
        "beach_m": (list, [], lambda v: len(v) in (0, 2), "two points [[x0, y0], [x1, y1]] along the beach"),
    },
}
#: sections that are optional as a whole: their required keys are required only when the section is there
OPTIONAL_SCHEMA = {
    "initial_wave": {
        "height_m": (float, REQUIRED, _pos, "the solitary wave's height H > 0 in m above the still level"),
        "depth_m": (float, REQUIRED, _pos, "the still depth d > 0 in m under the crest (the water box's height)"),
        "crest_x_m": (float, REQUIRED, lambda v: math.isfinite(v), "the crest's x position at t = 0 in m"),
        "direction": (str, REQUIRED, lambda v: v in ("negative_x", "positive_x"),
                      "\"negative_x\" or \"positive_x\", the direction the wave travels"),
        "theory": (str, "boussinesq", lambda v: v in ("boussinesq", "long_wave", "grimshaw"),
                   "\"boussinesq\" (U = c eta/(d + eta), w from continuity), \"long_wave\" (u = sqrt(g/d) eta) "
                   "or \"grimshaw\" (third order)"),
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
        "name": (str, REQUIRED, None, "a name"),
        "points_m": (list, REQUIRED, lambda v: len(v) >= 2, "a list of at least two [x, y] points"),
        "fluid_side": (str, "left", lambda v: v in ("left", "right"), "\"left\" or \"right\""),
    },
    "slides": {
        "name": (str, REQUIRED, None, "a name"),
        "shape": (str, "polygon", lambda v: v in ("polygon",) + tuple(SHAPES),
                  "\"polygon\" (polygon_m), \"truncated_cosine\" or \"wedge\""),
        "polygon_m": (list, None, lambda v: len(v) >= 3, "a list of at least three [x, y] vertices"),
        "thickness_m": (float, None, _pos, "bm > 0 in m, the truncated cosine's largest thickness"),
        "length_m": (float, None, _pos, "a length > 0 in m: Lm, the truncated cosine's length along the incline, "
                                        "or the wedge's horizontal top"),
        "cosine_length_m": (float, None, _pos, "L0 >= length_m in m, the length of the full cosine"),
        "midpoint_m": (list, None, lambda v: len(v) == 2, "[x, y], the middle of the truncated cosine's base, on the incline"),
        "corner_m": (list, None, lambda v: len(v) == 2, "[x, y], the wedge's vertex where its top meets the incline"),
        "incline_deg": (float, None, lambda v: 0 < v < 90,
                        "the incline's angle below the horizontal in deg, in (0, 90), descending towards +x"),
        "top_points": (int, 41, lambda v: v >= 3, "the number of points sampling the truncated cosine's top, >= 3"),
        "direction": (list, None, lambda v: len(v) == 2, "[dx, dy], the direction down the incline"),
        "density_kg_m3": (float, REQUIRED, _pos, "the slide's density in kg/m3, e.g. 2000"),
        "motion": (str, REQUIRED, lambda v: v in MOTIONS, "\"free\", \"lncosh\", \"table\" or \"quadratic\""),
        "friction_coefficient": (float, 0.0, _nonneg, "a Coulomb friction coefficient >= 0"),
        "stop_distance_m": (float, None, _pos, "the travel in m after which the slide stops"),
        "stop_time_s": (float, None, _pos, "the time in s at which a prescribed slide comes to rest"),
        "stop_deceleration_m_s2": (float, 10.0, _nonneg, "the braking deceleration before the stop, m/s2 (0: instant)"),
        "acceleration_m_s2": (float, 0.0, _nonneg, "a > 0 in m/s2 of motion = \"quadratic\" (s = a t^2/2)"),
        "accelerate_until_s": (float, 0.0, _nonneg, "t_s > 0 in s, the end of the acceleration of motion = \"quadratic\""),
        "added_mass_coefficient": (float, 1.0, _nonneg, "C_m >= 0 of the ln cosh law"),
        "terminal_velocity_m_s": (float, 0.0, _nonneg, "u_t > 0 in m/s for motion = \"lncosh\""),
        "table_file": (str, "", None, "a two-column file (t in s, s in m), relative to the case file"),
        "table_s_m": (list, [], None, "a list of [t, s] pairs"),
        "table_scale": (float, 1.0, _pos, "a factor turning the table's displacement into m"),
        "fill": (str, "layers", lambda v: v in ("layers", "lattice"),
                 "\"layers\" (rows along each face) or \"lattice\" (rows along the direction of motion)"),
        "table_interpolation": (str, "pchip", lambda v: v in ("pchip", "linear"),
                                "\"pchip\" (monotone cubic: continuous velocity) or \"linear\""),
    },
    "water": {
        "name": (str, REQUIRED, None, "a name"),
        "box_m": (list, REQUIRED, lambda v: len(v) == 4 and v[0] < v[1] and v[2] < v[3],
                  "[x0, x1, y0, y1] with x0 < x1 and y0 < y1"),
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
    for key, (typ, default, check, fix) in spec.items():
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


def _table_file(key, name, case_path):
    """The rows of a slide's displacement table file (two or more numeric columns)."""
    import warnings

    import numpy as np

    tp = Path(name)
    if not tp.is_absolute() and case_path is not None:
        tp = case_path.parent / tp
    if tp.is_dir():
        raise CaseError(f"{key}: {tp} is a folder; give the path of the displacement table file")
    if not tp.is_file():
        raise CaseError(f"{key}: {tp} not found; give the path of the displacement table")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file: "input contained no data"
            arr = np.loadtxt(tp, comments=("#", "%"), ndmin=2)
    except (ValueError, OSError) as exc:  # UnicodeDecodeError is a ValueError
        reason = " ".join(str(exc).split())
        raise CaseError(f"{key}: {tp} is not a table of numbers ({reason}); give two columns, t in s and s") from None
    if arr.size and arr.shape[1] < 2:
        raise CaseError(f"{key}: {tp} has {arr.shape[1]} column; give two columns, t in s and s")
    return arr[:, :2].tolist()


def _slide_shape(where, d, given):
    """The slide's polygon and direction of motion from its keys: ``polygon_m`` and ``direction``
    as given, or a shape by its parameters (:data:`SHAPES`; :func:`isph_mpi.model.geometry.truncated_cosine_polygon`,
    :func:`isph_mpi.model.geometry.wedge_polygon`), whose ``incline_deg`` also gives the direction
    unless ``direction`` says the same."""
    from . import geometry

    shape = d["shape"]
    params = {"polygon": (("polygon_m",), ()), **SHAPES}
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
        poly = tuple(_number_list(f"{where}.polygon_m[{i}]", pt if isinstance(pt, list) else [pt], 2)
                     for i, pt in enumerate(d["polygon_m"]))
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
    """Read and validate a case file. Raises :class:`CaseError` with one line on any problem."""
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
        pts = tuple(_number_list(f"walls[{k}].points_m[{i}]", p, 2) if isinstance(p, list) else
                    _number_list(f"walls[{k}].points_m[{i}]", [p], 2) for i, p in enumerate(d["points_m"]))
        for a, b in zip(pts[:-1], pts[1:]):
            if a == b:
                raise CaseError(f"walls[{k}] ({d['name']}).points_m: repeated point {a}; remove the duplicate")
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
        poly, direction = _slide_shape(where, d, tab)
        area = 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1]))
        if abs(area) < 1e-12:
            raise CaseError(f"{where}.polygon_m: the polygon has no area; give the vertices of the cross-section")
        table = ((), ())
        if d["motion"] == "table":
            rows, key = d["table_s_m"], f"{where}.table_s_m"
            if d["table_file"]:
                rows, key = _table_file(f"{where}.table_file", d["table_file"], path), f"{where}.table_file"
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
                            d["stop_time_s"], d["shape"]))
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
        probes=tuple(probes), probe_interval_s=sec["probes"]["interval_s"], vtk_enabled=sec["output"]["vtk"],
        slides=tuple(slides), runup_beach_m=beach, initial_wave=wave,
        checkpoint_enabled=sec["checkpoint"]["enabled"], checkpoint_interval_s=sec["checkpoint"]["interval_s"],
        checkpoint_wall_interval_s=sec["checkpoint"]["wall_interval_s"], checkpoint_keep=sec["checkpoint"]["keep"],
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
                key = "polygon_m" if sl.shape == "polygon" else f"shape = \"{sl.shape}\""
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


def _check_probes(case: Case) -> None:
    """A probe must lie in the domain, on the fluid side of (or on) every wall line and outside
    every slide at its start position."""
    import numpy as np

    from .geometry import inside_polygon, signed_wall_distance

    x0, x1, y0, y1 = case.domain_box_m
    tol = 1e-6 * case.spacing_m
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
