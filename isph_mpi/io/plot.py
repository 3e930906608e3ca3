"""A picture of a case before it runs: ``python -m isph_mpi check CASE --plot FILE.png``.

Draws the initial particles coloured by kind (fluid, walls, slides), the wall polylines, the
slides' outlines with their direction of motion, the gauges (vertical lines at their x), the
pressure probes, the run-up beach and the domain box, so that a case file can be seen to say
what was meant (a slide under the right gauge, water on the fluid side of the walls) before any
time is spent on it. matplotlib's object interface on the Agg canvas: no display and no global
backend state.
"""
from __future__ import annotations

import numpy as np

#: colours of the particle kinds (0 fluid, 1 wall, 2 slide) and of the lines
KIND_STYLE = {0: ("fluid", "#4a90d9"), 1: ("walls", "#8c8c8c"), 2: ("slides", "#c0703a")}


def plot_case(case, x, kind, path, dpi=150):
    """Write ``path`` (PNG): the particles ``x`` (n, 2) of kinds ``kind`` (n,) generated for
    ``case`` (:func:`isph_mpi.simulation.solver.generate_particles`) and the case's geometry."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    x0, x1, y0, y1 = case.domain_box_m
    width_in = 12.0
    height_in = float(np.clip(width_in * (y1 - y0) / (x1 - x0), 3.0, 12.0)) + 1.0
    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # a marker about one spacing across at the figure's scale (area in points^2)
    points_per_m = 0.85 * width_in * 72.0 / (x1 - x0)
    size = float(np.clip((0.9 * case.spacing_m * points_per_m) ** 2, 0.02, 30.0))
    for k, (label, colour) in KIND_STYLE.items():
        sel = kind == k
        if sel.any():
            ax.scatter(x[sel, 0], x[sel, 1], s=size, c=colour, marker="o", linewidths=0,
                       label=f"{label} ({int(sel.sum())})", rasterized=True)
    for wall in case.walls:
        p = np.asarray(wall.points_m)
        ax.plot(p[:, 0], p[:, 1], "k-", lw=0.8)
    for sl in case.slides:
        p = np.asarray(sl.polygon_m + sl.polygon_m[:1])
        ax.plot(p[:, 0], p[:, 1], "-", color="#7a2e00", lw=0.8)
        c = np.mean(np.asarray(sl.polygon_m), axis=0)
        d = np.asarray(sl.direction, dtype=float)
        d *= 0.05 * (x1 - x0) / np.linalg.norm(d)
        ax.annotate("", xy=c + d, xytext=c, arrowprops={"arrowstyle": "->", "color": "#7a2e00"})
        ax.annotate(f"{sl.name} ({sl.motion})", c, xytext=(4, 6), textcoords="offset points", fontsize=8,
                    color="#7a2e00")
    for g in case.gauges:
        ax.axvline(g.x_m, color="#2a9d3f", ls="--", lw=0.8)
        ax.annotate(g.name, (g.x_m, y1), xytext=(2, -10), textcoords="offset points", fontsize=8, color="#2a9d3f")
    for pr in case.probes:
        ax.plot(*pr.point_m, "x", color="#d62728", ms=6)
        ax.annotate(pr.name, pr.point_m, xytext=(4, 4), textcoords="offset points", fontsize=8, color="#d62728")
    if case.runup_beach_m:
        b = np.asarray(case.runup_beach_m)
        ax.plot(b[:, 0], b[:, 1], "-", color="#9467bd", lw=2.0, alpha=0.6, label="run-up beach")
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], ":", color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{case.name}: {case.title or ''} (dx = {case.spacing_m:g} m)", fontsize=9)
    ax.legend(loc="best", fontsize=8, markerscale=max(1.0, 4.0 / np.sqrt(size)))
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
