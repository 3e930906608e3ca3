"""Pictures of a run's output folder: ``python -m isph_mpi plot OUT``.

Reads what the run wrote (:mod:`isph_mpi.simulation.monitors` writes the series,
:class:`isph_mpi.io.output.SnapshotWriter` the particles) and draws, as PNG files in ``OUT/plots``:

* ``gauges.png``: the free-surface elevation at each gauge against time (``gauges.csv``), one
  panel per gauge;
* ``runup.png``: the run-up height above the still-water level and its distance along the beach
  (``runup.csv``);
* ``slide.png``: each slide's travel, speed, acceleration and the water's force on it, along and
  normal to its motion (``slide.csv``);
* ``probes.png``: the pressure at each probe (``pressure.csv``) and, for a case with wall sensors
  (``probes.patch_m``), each sensor's (``sensors.csv``) in a panel below;
* ``particles_FIELD_tTTT.TTTs.png``: the particles at chosen times, the water coloured by a field
  of the snapshots (``particles.pvd``), walls and slides in their own colours; one colour scale for
  all the times, so that they compare.

It needs no MPI and no PETSc (the command line dispatches it before mpi4py is imported), so it
runs where the run's folder was copied to. Every input is checked and every file read before the
first picture is written: bad input (a folder that is not a run, a series or a field that the run
does not have, a time outside its snapshots) ends with one line (:class:`PlotError`) and writes
nothing. matplotlib's object interface on the Agg canvas, as :mod:`isph_mpi.io.plot`.
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from ..cmdline import EXIT_BAD_INPUT, OneLineParser, fail
from ..physics.kinds import FLUID, KIND_NAMES, SLIDE, WALL

#: the series a run writes: the name in ``--what``, its file, and why a run may lack it
SERIES = {
    "gauges": ("gauges.csv", "its case has no [gauges] x_m"),
    "runup": ("runup.csv", "its case has no [runup] beach_m"),
    "slide": ("slide.csv", "its case has no [[slides]]"),
    "probes": ("pressure.csv", "its case has no [probes] points_m"),
}
WHAT = (*SERIES, "particles")
#: the files by which a folder is known as a run's output (rank 0 writes both as the run starts)
RUN_MARKERS = ("provenance.json", "case.toml")
#: fields derived from the snapshots' velocity (m/s)
VELOCITY_FIELDS = ("speed", "velocity_x", "velocity_y")
#: units of the fields, for the colour bar
UNITS = {"pressure": "Pa", "density": "kg/m$^3$", "speed": "m/s", "velocity_x": "m/s", "velocity_y": "m/s"}
#: fields of a few integer values: a colour per value and a legend, not a colour bar
DISCRETE = ("kind", "free_surface", "rank")
#: colours of the particle kinds (the same as ``check --plot``'s)
KIND_COLOURS = {FLUID: "#4a90d9", WALL: "#8c8c8c", SLIDE: "#c0703a"}
DEFAULT_FIELD = "speed"
N_DEFAULT_TIMES = 4


class PlotError(ValueError):
    """Input that ``plot`` refuses (``str(err)`` is one line: what is wrong and the fix)."""


# ---------------------------------------------------------------------------------------------
# reading


def run_folder(out):
    """``out`` as a Path once it is known to be a run's output folder (it holds one of
    :data:`RUN_MARKERS`); otherwise :class:`PlotError`."""
    out = Path(out)
    hint = "give a run's output folder (output/CASE_NAME, or the run's --out)"
    if not out.exists():
        raise PlotError(f"{out}: no such folder; {hint}")
    if not out.is_dir():
        raise PlotError(f"{out}: is a file, not a folder; {hint}")
    if not any((out / m).is_file() for m in RUN_MARKERS):
        raise PlotError(f"{out}: not a run's output folder (it has no {' or '.join(RUN_MARKERS)}); {hint}")
    return out


def read_csv_series(path):
    """A CSV series of the run (``# provenance`` line, header, rows): (column names, array
    (rows, columns)). A last line cut short (a run killed while writing it) is left out; any other
    line that is not numbers is a :class:`PlotError`."""
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise PlotError(f"{path}: cannot be read ({getattr(exc, 'strerror', None) or exc}); "
                        f"check the file or leave it out of --what") from None
    numbered = [(k + 1, ln) for k, ln in enumerate(lines) if ln.strip() and not ln.startswith("#")]
    if not numbered:
        raise PlotError(f"{path}: empty (no header line); the run stopped before its first sample, "
                        f"leave it out of --what")
    names = numbered[0][1].split(",")
    rows = []
    for i, (lineno, ln) in enumerate(numbered[1:]):
        try:
            row = [float(v) for v in ln.split(",")]
        except ValueError:
            row = None
        if row is None or len(row) != len(names):
            if i == len(numbered) - 2:  # the last line, cut short
                break
            raise PlotError(f"{path}: line {lineno} is not {len(names)} numbers; the file is damaged, "
                            f"leave it out of --what")
        rows.append(row)
    if not rows:
        raise PlotError(f"{path}: no samples after the header; the run stopped before its first sample, "
                        f"leave it out of --what")
    return names, np.array(rows)


def run_info(out):
    """Name, title and particle spacing of the run in ``out`` (from its ``case.toml`` and, for
    the spacing, its ``summary.json``, which has the spacing the run used; None where unknown)."""
    name, title, dx = out.name, "", None
    try:
        case = tomllib.loads((out / "case.toml").read_text())
        name = case.get("case", {}).get("name", name)
        title = case.get("case", {}).get("title", "")
        dx = case.get("particles", {}).get("spacing_m")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        pass  # only the pictures' titles use these
    try:
        dx = json.loads((out / "summary.json").read_text())["spacing_m"]
    except (OSError, ValueError, KeyError, TypeError):
        pass  # a run still going (or stopped) has no summary: the case's own spacing
    return name, title, dx


def available(out):
    """The names in :data:`WHAT` that the run in ``out`` has files for."""
    have = [w for w, (f, _) in SERIES.items() if (out / f).is_file()]
    if (out / "particles.pvd").is_file():
        have.append("particles")
    return have


def snapshot_list(out):
    """[(time, .pvtu path)] of the run's particle series, oldest first."""
    import xml.etree.ElementTree as ET

    from .output import read_pvd

    pvd = out / "particles.pvd"
    try:
        steps = sorted(read_pvd(pvd))
    except (OSError, ET.ParseError, KeyError, ValueError) as exc:
        raise PlotError(f"{pvd}: cannot be read ({exc}); the run may have been stopped while writing it, "
                        f"leave particles out of --what") from None
    if not steps:
        raise PlotError(f"{pvd}: lists no snapshots; leave particles out of --what")
    return steps


def choose_times(steps, times):
    """The snapshots (time, path) nearest to ``times`` (s), or :data:`N_DEFAULT_TIMES` spread from
    the first to the last if ``times`` is None. A time outside the snapshots' span is refused."""
    t_all = np.array([t for t, _ in steps])
    if times is None:
        idx = np.unique(np.round(np.linspace(0, len(steps) - 1, min(N_DEFAULT_TIMES, len(steps)))).astype(int))
        return [steps[i] for i in idx]
    gap = float(np.max(np.diff(t_all))) if len(t_all) > 1 else 0.0
    chosen = []
    for t in times:
        if not np.isfinite(t) or t < t_all[0] - 0.5 * gap - 1e-9 or t > t_all[-1] + 0.5 * gap + 1e-9:
            raise PlotError(f"--times: {t:g} s is outside the run's snapshots ({t_all[0]:g} to {t_all[-1]:g} s, "
                            f"{len(t_all)} of them); give times in that range")
        i = int(np.argmin(np.abs(t_all - t)))
        if steps[i] not in chosen:
            chosen.append(steps[i])
    return chosen


def snapshot_fields(data):
    """The names of the fields that ``--field`` can take for point data ``data``: its scalar
    arrays and, from ``velocity``, :data:`VELOCITY_FIELDS`."""
    names = [k for k, v in data.items() if np.ndim(v) == 1]
    if "velocity" in data:
        names += list(VELOCITY_FIELDS)
    return names


def field_values(data, field):
    """The values (n,) of ``field`` in point data ``data``."""
    if field in VELOCITY_FIELDS:
        v = np.asarray(data["velocity"], dtype=float)
        return {"speed": np.hypot(v[:, 0], v[:, 1]), "velocity_x": v[:, 0], "velocity_y": v[:, 1]}[field]
    return np.asarray(data[field])


def read_snapshot(path):
    """Points (n, 2) and point data of one step, or a :class:`PlotError` naming the file."""
    import xml.etree.ElementTree as ET

    import meshio

    from .output import read_pvtu_points

    try:
        return read_pvtu_points(path)
    except (OSError, ET.ParseError, ValueError, KeyError, IndexError, meshio.ReadError) as exc:
        where = getattr(exc, "filename", None) or path
        raise PlotError(f"{where}: cannot be read ({getattr(exc, 'strerror', None) or exc}); the run may have "
                        f"been stopped while writing it: choose other --times") from None


# ---------------------------------------------------------------------------------------------
# drawing


def _figure(width_in, height_in):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def plot_panels(panels, path, title, dpi=120):
    """Write ``path`` (PNG): time series stacked in panels that share the time axis. ``panels``:
    [(y label, [(line label, t (n,), y (n,)), ...]), ...]."""
    fig = _figure(9.0, 1.2 + 2.1 * len(panels))
    axs = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, lines) in zip(axs, panels):
        for label, t, y in lines:
            ax.plot(t, y, "-" if len(t) > 1 else "o", lw=1.0, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.4, alpha=0.5)
        if len(lines) > 1 or lines[0][0]:
            ax.legend(loc="best", fontsize=8)
    axs[-1].set_xlabel("t (s)")
    axs[0].set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)


def series_panels(what, names, data):
    """The panels (:func:`plot_panels`) of the series ``what`` (a :data:`SERIES` name) with
    columns ``names`` and rows ``data``."""
    t = data[:, 0]
    col = {n: data[:, k] for k, n in enumerate(names)}
    if what == "gauges":
        return [(f"{n.removesuffix('_eta_m')}: $\\eta$ (m)", [("", t, col[n])]) for n in names[1:]]
    if what == "runup":
        return [("run-up above SWL (m)", [("", t, col["runup_m"])]),
                ("distance along beach (m)", [("", t, col["distance_along_beach_m"])])]
    if what == "probes":
        return [("pressure (Pa)", [(n.removesuffix("_Pa"), t, col[n]) for n in names[1:]])]
    slides = [n.removesuffix("_s_m") for n in names[1:] if n.endswith("_s_m")]
    return [("travel s (m)", [(s, t, col[f"{s}_s_m"]) for s in slides]),
            ("speed (m/s)", [(s, t, col[f"{s}_v_m_s"]) for s in slides]),
            ("acceleration (m/s$^2$)", [(s, t, col[f"{s}_a_m_s2"]) for s in slides]),
            ("water's force (N/m)", [(f"{s} {d}", t, col[f"{s}_force_{d}_N_per_m"])
                                     for s in slides for d in ("along", "normal")])]


def plot_particles(snaps, field, path_of, title, dx=None, value_range=None, dpi=120):
    """Write one PNG per snapshot: ``snaps`` [(time, points (n, 2), point data)], the water
    coloured by ``field`` (one scale over all the snapshots: ``value_range`` (lo, hi), or the
    0.5 to 99.5 percentiles of the water's values), walls and slides in their kind's colour (all
    kinds by :data:`KIND_COLOURS` for ``field = "kind"``). ``path_of(t)`` names the file; the
    view is the particles' extent over all the snapshots. Returns the paths written."""
    import matplotlib
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    allx = np.concatenate([x for _, x, _ in snaps])
    lo, hi = allx.min(axis=0), allx.max(axis=0)
    pad = 0.02 * max(hi[0] - lo[0], hi[1] - lo[1], 1e-9)
    x0, x1, y0, y1 = lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad
    width_in = 12.0
    height_in = float(np.clip(0.85 * width_in * (y1 - y0) / (x1 - x0), 1.5, 12.0)) + 1.4
    if dx is None:
        dx = _lattice_spacing(snaps[0][1])
    points_per_m = 0.85 * width_in * 72.0 / (x1 - x0)
    size = float(np.clip((0.9 * dx * points_per_m) ** 2, 0.05, 30.0))
    discrete = field in DISCRETE
    water = [np.asarray(d["kind"]) == FLUID for _, _, d in snaps]
    if not discrete:
        vals = np.concatenate([field_values(d, field)[w] for (_, _, d), w in zip(snaps, water)]).astype(float)
        vals = vals[np.isfinite(vals)]
        if value_range is not None:
            vmin, vmax = value_range
        elif len(vals):
            vmin, vmax = (float(v) for v in np.percentile(vals, [0.5, 99.5]))
            if field in VELOCITY_FIELDS[1:]:  # a signed component: a scale symmetric about 0
                vmax = max(abs(vmin), abs(vmax))
                vmin = -vmax
        else:
            vmin, vmax = 0.0, 1.0
        if vmax <= vmin:
            vmin, vmax = vmin - 0.5 * max(abs(vmin), 1e-12), vmax + 0.5 * max(abs(vmax), 1e-12)
        cmap = matplotlib.colormaps["RdBu_r" if field in VELOCITY_FIELDS[1:] else "viridis"]
    else:
        levels = sorted({int(v) for _, _, d in snaps for v in np.unique(field_values(d, field))})
        palette = matplotlib.colormaps["tab10"]
    paths = []
    for (t, x, d), w in zip(snaps, water):
        fig = _figure(width_in, height_in)
        ax = fig.add_subplot()
        kind = np.asarray(d["kind"])
        values = field_values(d, field)
        if field == "kind":
            for k in levels:
                sel = kind == k
                ax.scatter(x[sel, 0], x[sel, 1], s=size, c=KIND_COLOURS.get(k, palette(k % 10)), linewidths=0,
                           label=f"{KIND_NAMES.get(k, k)} ({int(sel.sum())})", rasterized=True)
        else:
            for k in (WALL, SLIDE):
                sel = kind == k
                if sel.any():
                    ax.scatter(x[sel, 0], x[sel, 1], s=size, c=KIND_COLOURS[k], linewidths=0,
                               label=KIND_NAMES[k], rasterized=True)
            if discrete:
                for i, lev in enumerate(levels):
                    sel = w & (values == lev)
                    if sel.any():
                        ax.scatter(x[sel, 0], x[sel, 1], s=size, color=palette(i % 10), linewidths=0,
                                   label=f"water, {field} = {lev} ({int(sel.sum())})", rasterized=True)
            else:
                sc = ax.scatter(x[w, 0], x[w, 1], s=size, c=values[w], cmap=cmap, vmin=vmin, vmax=vmax,
                                linewidths=0, rasterized=True)
                unit = UNITS.get(field)
                cax = make_axes_locatable(ax).append_axes("right", size="1.5%", pad=0.1)
                fig.colorbar(sc, cax=cax,
                             label=f"{field.replace('_', ' ')} ({unit})" if unit else field.replace("_", " "))
        ax.set_aspect("equal")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{title}: t = {t:.4g} s, water coloured by {field} ({int(w.sum())} water particles)",
                     fontsize=9, loc="left")
        handles = ax.get_legend_handles_labels()[0]
        if handles:  # under the x axis' label, clear of the particles and the title
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(len(handles), 6), fontsize=8,
                      frameon=False, markerscale=max(1.0, 4.0 / np.sqrt(size)), borderaxespad=4.0)
        fig.tight_layout()
        path = path_of(t)
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths


def _lattice_spacing(x):
    """The particles' spacing where a run's summary does not say it: the median distance of a
    particle to its nearest neighbour (dx on the lattice the run starts from)."""
    from scipy.spatial import cKDTree

    if len(x) < 2:
        return 0.01 * float(np.ptp(x[:, 0]) or 1.0)
    d, _ = cKDTree(x).query(x, k=2)
    return float(np.median(d[:, 1]))


# ---------------------------------------------------------------------------------------------
# the command


def plot_run(out, what=None, times=None, field=DEFAULT_FIELD, plot_dir=None, value_range=None, dpi=120):
    """Draw the pictures of the run in ``out`` (see the module's docstring) into ``plot_dir``
    (default ``out/plots``) and return their paths. ``what``: names from :data:`WHAT` (default:
    all that the run has); ``times``: snapshot times in s (default: :data:`N_DEFAULT_TIMES`
    spread over the run); ``field``: what colours the water. Raises :class:`PlotError` (and
    writes nothing) on input it cannot draw."""
    out = run_folder(out)
    have = available(out)
    if what is None:
        what = have
        if not what:
            raise PlotError(f"{out}: nothing to plot (no {', '.join(f for f, _ in SERIES.values())} and no "
                            f"particles.pvd); the run has written none of them yet")
    for w in what:
        if w not in WHAT:
            raise PlotError(f"--what: {w!r} is not one of {', '.join(WHAT)}; give a comma-separated list of them")
        if w not in have:
            why = SERIES[w][1] if w in SERIES else ("it wrote no particle snapshots (run with --no-vtk or "
                                                    "output.vtk = false)")
            fname = SERIES[w][0] if w in SERIES else "particles.pvd"
            raise PlotError(f"--what {w}: {out} has no {fname} ({why}); leave {w} out of --what "
                            f"(this run has: {', '.join(have) or 'nothing to plot'})")
    if value_range is not None and not (value_range[0] < value_range[1]):
        raise PlotError(f"--range: {value_range[0]:g} {value_range[1]:g} is not LOW HIGH with LOW < HIGH; "
                        f"give e.g. --range 0 2")
    name, title, dx = run_info(out)
    label = f"{name}" + (f" ({title})" if title else "")
    # read everything before writing anything: bad input leaves no picture behind
    series = {w: read_csv_series(out / SERIES[w][0]) for w in what if w in SERIES}
    for w, (names, data) in series.items():
        try:
            series_panels(w, names, data)
        except KeyError as exc:
            raise PlotError(f"{out / SERIES[w][0]}: no column {exc}; not a file as isph_mpi writes it, leave "
                            f"{w} out of --what") from None
    sensors = read_csv_series(out / "sensors.csv") if "probes" in what and (out / "sensors.csv").is_file() else None
    snaps = []
    if "particles" in what:
        for t, path in choose_times(snapshot_list(out), times):
            x, data = read_snapshot(path)
            fields = snapshot_fields(data)
            if field not in fields:
                raise PlotError(f"--field: {field!r} is not a field of the run's snapshots; give one of "
                                f"{', '.join(fields)}")
            if "kind" not in data:
                raise PlotError(f"{path}: has no kind field (not a snapshot of isph_mpi); leave particles "
                                f"out of --what")
            snaps.append((t, x, data))
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise PlotError("matplotlib is not installed; pip install matplotlib (tools/setup.sh does)") from None
    plot_dir = Path(plot_dir) if plot_dir is not None else out / "plots"
    _prepare_plot_dir(plot_dir)
    written = []
    try:
        for w, (names, data) in series.items():
            path = plot_dir / f"{w}.png"
            panels = series_panels(w, names, data)
            if w == "probes" and sensors is not None:
                s_names, s_data = sensors
                panels.append(("wall sensor pressure (Pa)", [(n.removesuffix("_sensor_Pa"), s_data[:, 0], s_data[:, k])
                                                             for k, n in enumerate(s_names) if k > 0]))
            plot_panels(panels, path, f"{label}: {w}", dpi=dpi)
            written.append(path)
        if snaps:
            written += plot_particles(snaps, field, lambda t: plot_dir / f"particles_{field}_t{t:08.3f}s.png",
                                      label, dx=dx, value_range=value_range, dpi=dpi)
    except OSError as exc:
        raise PlotError(f"--out: cannot write into {plot_dir} ({exc.strerror}); choose a folder you can write") from None
    return written


def _prepare_plot_dir(plot_dir):
    """Make the pictures' folder (or say in one line why it cannot be)."""
    if plot_dir.exists() and not plot_dir.is_dir():
        raise PlotError(f"--out: {plot_dir} is a file, not a folder; give a folder for the pictures")
    try:
        plot_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f"--out: cannot create {plot_dir} ({exc.strerror}); choose a folder you can write") from None


def _what_list(text):
    items = [w.strip() for w in text.split(",") if w.strip()]
    if not items:
        raise ValueError(text)
    return items


_what_list.__name__ = "comma-separated list"  # argparse names the type in its message


def parser():
    p = OneLineParser(
        prog="python -m isph_mpi plot",
        description="Draw a run's gauges, run-up, slide motion, pressure probes and particle snapshots as PNG "
                    "files. Needs no MPI: run it as it is, on the run's output folder (or a copy of it).",
        epilog="Example: python -m isph_mpi plot output/heinrich1992 --times 0.5 1.0 --field pressure")
    p.add_argument("out", metavar="OUT", help="the run's output folder (output/CASE_NAME, or the run's --out)")
    p.add_argument("--what", type=_what_list, metavar="LIST",
                   help=f"comma-separated pictures to draw, of {', '.join(WHAT)} (default: all that the run "
                        f"has: {', '.join(f'{w} from {f}' for w, (f, _) in SERIES.items())}, particles from "
                        f"particles.pvd)")
    p.add_argument("--times", type=float, nargs="+", metavar="T",
                   help=f"times in s of the particle pictures, each drawn from the nearest snapshot (default: "
                        f"{N_DEFAULT_TIMES} spread from the first snapshot to the last)")
    p.add_argument("--field", default=DEFAULT_FIELD,
                   help=f"what colours the water in the particle pictures (default {DEFAULT_FIELD}): pressure "
                        f"(Pa), speed, velocity_x, velocity_y (m/s), density (kg/m3), kind (water, wall, slide: "
                        f"all particles), free_surface (1 on the surface), rank (the MPI rank that wrote it), "
                        f"gid (particle id); any scalar field of the snapshots")
    p.add_argument("--range", type=float, nargs=2, metavar=("LOW", "HIGH"), dest="value_range",
                   help="the colour scale of --field (default: the 0.5 to 99.5 percentiles of the water's "
                        "values over the chosen times)")
    p.add_argument("--out", dest="plot_dir", metavar="DIR", help="folder for the PNG files (default OUT/plots)")
    p.add_argument("--dpi", type=int, default=120, help="resolution of the PNG files in dots per inch (default 120)")
    return p


def main(argv=None):
    """``python -m isph_mpi plot``: returns 0, or ends with one line and exit status 2."""
    args = parser().parse_args(argv)
    if args.dpi <= 0:
        fail("isph_mpi", f"--dpi: {args.dpi} is not a positive resolution; give e.g. --dpi 120", EXIT_BAD_INPUT)
    try:
        written = plot_run(args.out, what=args.what, times=args.times, field=args.field, plot_dir=args.plot_dir,
                           value_range=args.value_range, dpi=args.dpi)
    except PlotError as exc:
        fail("isph_mpi", str(exc), EXIT_BAD_INPUT)
    for path in written:
        print(f"wrote {path}")
    return 0
