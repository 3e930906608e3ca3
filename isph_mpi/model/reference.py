"""The case-file reference, ``docs/case_reference.md``, written from the schema of
:mod:`isph_mpi.model.case` (``python -m isph_mpi keys``): every key with its section, type,
unit, default, allowed values and its sentence (``Key.doc``), and an example per section.

The schema is the one place a key is defined; this module only lays it out, so the reference
cannot disagree with what the code accepts (``tests/test_case_reference.py`` compares the
committed file with :func:`case_reference`).
"""
from __future__ import annotations

from .case import ARRAY_SCHEMA, OPTIONAL_SCHEMA, REQUIRED, SCHEMA, SECTION_DOCS, SHAPES

#: the order of the sections in the reference (a case file may give them in any order)
ORDER = ("case", "time", "particles", "fluid", "domain", "walls", "water", "slides", "initial_wave", "gauges",
         "probes", "runup", "output", "checkpoint", "solver")

#: one example per section; together they are one valid case (tests/test_case_reference.py
#: reads them as one), a wedge sliding into a 1 m deep flume
EXAMPLES = {
    "case": '''[case]
name = "my_slide"
title = "A wedge sliding into a 1 m deep flume"''',
    "time": '''[time]
end_s = 3.0
output_interval_s = 0.1      # a snapshot every 0.1 s ...
output_times_s = [0.25]      # ... and at 0.25 s
cfl = 0.2
dt_max_s = 0.005''',
    "particles": '''[particles]
spacing_m = 0.02
h_factor = 1.3
kernel = "cubic_spline"''',
    "fluid": '''[fluid]
density_kg_m3 = 1000.0
kinematic_viscosity_m2_s = 1e-6
gravity_m_s2 = [0.0, -9.81]
turbulence = "sps"''',
    "domain": '''[domain]
box_m = [-0.2, 7.2, -1.2, 4.0]   # room behind the walls for their boundary particles, and above for spray''',
    "walls": '''[[walls]]
name = "flume"
# walked from the top of the left end wall down the beach and the slope, along the floor and up
# the right end wall: the water is on the left of the walk
points_m = [[0.0, 3.0], [0.0, 0.268], [1.0, 0.0], [2.0, -1.0], [7.0, -1.0], [7.0, 3.0]]
# or the same points from a file beside the case file: points_file = "flume.csv"
fluid_side = "left"''',
    "water": '''[[water]]
name = "still water"
box_m = [0.0, 7.0, -1.0, 0.0]    # still-water level y = 0; the walls cut off what lies behind them''',
    "slides": '''[[slides]]
name = "wedge"
shape = "wedge"                  # or by its vertices (shape = "polygon", the default):
corner_m = [1.01, -0.01]         #   polygon_m = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]
length_m = 0.5                   #   or polygon_file = "wedge.csv",
incline_deg = 45.0               #   with direction = [1.0, -1.0]
density_kg_m3 = 2000.0
motion = "free"
friction_coefficient = 0.0
stop_distance_m = 0.693''',
    "initial_wave": '''[initial_wave]
height_m = 0.1
depth_m = 1.0                    # the height of the water box under the crest
crest_x_m = 5.0
direction = "negative_x"
theory = "boussinesq"''',
    "gauges": '''[gauges]
interval_s = 0.01
x_m = { g3 = 3.0, g4 = 4.0, g5 = 5.0 }''',
    "probes": '''[probes]
interval_s = 0.001
points_m = { floor = [5.0, -1.0] }   # on the floor's wall line''',
    "runup": '''[runup]
beach_m = [[0.0, 0.268], [1.0, 0.0]]   # along the first wall segment below the left end wall''',
    "output": '''[output]
vtk = true''',
    "checkpoint": '''[checkpoint]
enabled = true
interval_s = 0.0                 # at every snapshot time
wall_interval_s = 1800.0
keep = 2''',
    "solver": '''[solver]
ppe_source = "blend"
pressure_gradient = "contact"
petsc_options = { ksp_type = "cg", pc_type = "gamg" }''',
}

_TYPES = {float: "number", int: "integer", str: "string", bool: "boolean", list: "array", dict: "table"}
#: units read from the end of a key's name, longest first
_UNITS = (("_kg_m3", "kg/m3"), ("_m2_s", "m2/s"), ("_m_s2", "m/s2"), ("_m_s", "m/s"), ("_deg", "deg"),
          ("_s", "s"), ("_m", "m"))

_INTRO = """# Case file reference

<!-- Written by `python -m isph_mpi keys --out docs/case_reference.md` from the schema in
isph_mpi/model/case.py; edit the schema, not this file (tests/test_case_reference.py compares them). -->

A case is one TOML file (see `runs/` for complete ones). Every length is in metres, every time in
seconds; a key's unit is the end of its name (`_m`, `_s`, `_kg_m3`, `_m_s2`, `_deg`). Sections
may come in any order; a key that is not listed here, a value of the wrong type or outside its
allowed values, and a missing required key are refused before the run starts, in one line that
names the key and the fix (exit status 2). `python -m isph_mpi check CASE.toml` checks a case
without running it and prints its particle counts; `check --plot case.png` draws it.

**Coordinates.** x runs along the flume and y up (gravity `[0, -9.81]`); every case in `runs/`
puts y = 0 at the still-water level, which is the top of its `[[water]]` boxes.

**Walls and `fluid_side`.** A wall is a polyline. Walk it from its first point to its last:
`fluid_side = "left"` says the water is on your left, `"right"` on your right. The boundary
particles are laid on the other side, and a `[[water]]` box is filled only where it lies on the
water side of the nearest wall line (at least dx/2 from it) and outside every slide, so a box
may reach into or behind a sloping bottom and the walls clip it. A flume walked from the top of
its left end wall down to the floor and up the right end wall has the water on its left.

**Geometry from files.** `walls.points_file` and `slides.polygon_file` read the points from a text
file instead of the inline `points_m` / `polygon_m` (give one of the two): two columns x, y in m,
separated by commas, semicolons or spaces, one point a line; lines starting with `#` are comments,
and one header line (such as `x_m,y_m`) is skipped. The path is relative to the case file. A
wall line or slide outline that crosses itself, a point repeated next to itself, a NaN or a line
that is not two numbers is refused with the file's line number.

The tables list, for each key: its type, unit, default ("required": the key must be given; "-":
other keys decide when it is needed), the allowed values and what it does.
"""


def _unit(key, spec):
    if spec.unit:
        return spec.unit
    return next((unit for suffix, unit in _UNITS if key.endswith(suffix)), "-")


def _value(v):
    """A default as TOML writes it."""
    if v is REQUIRED:
        return "required"
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, float):
        return f"`{v:g}`"
    if isinstance(v, list):
        return "`[" + ", ".join(f"{x:g}" for x in v) + "]`"
    if isinstance(v, dict):
        return "`{}`"
    return f"`{v}`"


def _allowed(spec):
    if spec.type is bool:
        return "true or false"
    if spec.check is not None:
        return spec.check.allowed
    return spec.hint


def _cell(text):
    return str(text).replace("|", "\\|")


def _heading(name):
    if name in ARRAY_SCHEMA:
        return f"## `[[{name}]]`"
    return f"## `[{name}]`"


def _status(name):
    if name in ("case", "time", "particles", "domain"):
        return "Required section."
    if name in ("walls", "water"):
        return "At least one block is required."
    if name in ARRAY_SCHEMA:
        return "Optional: any number of blocks."
    return "Optional section."


def _table(name, spec):
    lines = ["| key | type | unit | default | allowed | what it does |", "|---|---|---|---|---|---|"]
    for key, k in spec.items():
        lines.append("| " + " | ".join(_cell(c) for c in (f"`{key}`", _TYPES[k.type], _unit(key, k), _value(k.default),
                                                          _allowed(k), k.doc)) + " |")
    return lines


def sections():
    """Every section of the schema, ``{name: {key: Key}}``, in the reference's order."""
    every = {**SCHEMA, **OPTIONAL_SCHEMA, **ARRAY_SCHEMA}
    missing = sorted(set(every) - set(ORDER))
    if missing:
        raise KeyError(f"sections {missing} have no place in isph_mpi.model.reference.ORDER")
    return {name: every[name] for name in ORDER}


def case_reference() -> str:
    """The Markdown text of ``docs/case_reference.md``, from the schema."""
    out = [_INTRO]
    for name, spec in sections().items():
        out += [_heading(name), "", f"{SECTION_DOCS[name]} {_status(name)}", ""]
        out += _table(name, spec)
        if name == "slides":
            shapes = "; ".join(f'`shape = "{s}"` takes {", ".join(f"`{k}`" for k in req)}'
                               + (f' (and optionally {", ".join(f"`{k}`" for k in opt)})' if opt else "")
                               for s, (req, opt) in SHAPES.items())
            out += ["", f'An outline is given by `polygon_m` or `polygon_file` (`shape = "polygon"`), or by the '
                        f"parameters of a shape: {shapes}; a shape's `incline_deg` also gives the direction of "
                        f"motion."]
        out += ["", "```toml", EXAMPLES[name], "```", ""]
    return "\n".join(out).rstrip("\n") + "\n"
