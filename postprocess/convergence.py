"""Convergence table: the same case run at several spacings, gauge series compared pairwise.

    python postprocess/convergence.py RUN_COARSE RUN_MEDIUM RUN_FINE [--t-end 3.0] [--json FILE]

Each RUN is an output folder (gauges.csv, summary.json). For each pair of successive spacings
the script prints, per gauge, the RMS difference of the elevation series (the finer series
interpolated onto the coarser one's sample times, over 0 <= t <= t_end) and the leading crest of
each run; the issue's acceptance is an RMS difference below 5 mm between the two finest runs at
every gauge. Writes the table as JSON (default: convergence.json next to the finest run) and,
beside it, the gauge series of all runs, one panel per gauge (convergence.png).
"""
import argparse
import json
from pathlib import Path

from common import ArgumentParser, fail, guarded, pyplot, run_folder
from isph_mpi.checks.analysis import leading_waves, on_times, read_series, rms


def _spacing_option(command):
    """The ``--spacing`` of a recorded command line (``sys.argv``) as the run's argparse read it:
    ``--spacing X``, ``--spacing=X`` or an abbreviation; None if it has none."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--spacing", type=float)
    return p.parse_known_args(command[1:])[0].spacing


def _summary(run, g):
    """summary.json, or for a run stopped without one (killed) what its case file and last
    checkpoint say."""
    if (run / "summary.json").is_file():
        return json.loads((run / "summary.json").read_text())
    import tomllib

    from isph_mpi.io.checkpoint import CheckpointError, find_checkpoint, read_marker

    case = tomllib.loads((run / "case.toml").read_text())
    try:
        info = read_marker(find_checkpoint(run))["simulation"]
    except CheckpointError:
        fail(f"{run}: no summary.json and no checkpoint: the run stopped before its first checkpoint; "
             "run it again")
    prov = json.loads((run / "provenance.json").read_text())
    dx = _spacing_option(prov["command"])
    if dx is None:
        dx = case["particles"]["spacing_m"]
    return {"spacing_m": dx, "n_particles": info["n_fluid"] + info["n_boundary"], "wall_seconds": float("nan"),
            "t_end": float(g[-1, 0])}


def table(runs, t_end):
    rows = []
    series = []
    for run in runs:
        names, g = read_series(Path(run) / "gauges.csv")
        if series and set(names) != set(series[0][0]):
            fail(f"{run}: its gauges ({', '.join(names[1:])}) are not those of {runs[0]} "
                 f"({', '.join(series[0][0][1:])}): give runs of one case")
        series.append((names, g, _summary(Path(run), g)))
    for (n0, g0, s0), (n1, g1, s1) in zip(series, series[1:]):
        row = {"coarse": {"dx_m": s0["spacing_m"], "particles": s0["n_particles"]},
               "fine": {"dx_m": s1["spacing_m"], "particles": s1["n_particles"]}, "gauges": {}}
        sel = g0[:, 0] <= t_end + 1e-9
        for col, name in enumerate(n0[1:], start=1):
            fine = on_times(g1[:, 0], g1[:, n1.index(name)], g0[sel, 0])
            row["gauges"][name.removesuffix("_eta_m")] = {
                "rms_difference_m": rms(fine - g0[sel, col]),
                "crest_coarse": leading_waves(g0[sel, 0], g0[sel, col])["crest"],
                "crest_fine": leading_waves(g0[sel, 0], fine)["crest"],
            }
        rows.append(row)
    return {"t_end_s": t_end, "runs": [str(r) for r in runs], "dx_m": [s["spacing_m"] for _, _, s in series],
            "wall_seconds": [s["wall_seconds"] for _, _, s in series],
            "t_reached_s": [s["t_end"] for _, _, s in series], "pairs": rows}


def main():
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="output folders, coarsest first")
    p.add_argument("--t-end", type=float, default=3.0, metavar="SECONDS",
                   help="compare the gauge series over 0 <= t <= SECONDS (default 3.0)")
    p.add_argument("--json", metavar="FILE",
                   help="the JSON file to write (default convergence.json beside the finest run)")
    args = p.parse_args()
    for run in args.runs:
        run_folder(run, "gauges.csv")
    res = table(args.runs, args.t_end)
    print(f"gauge RMS differences between successive spacings, 0 <= t <= {args.t_end:g} s")
    for row in res["pairs"]:
        dx0, dx1 = row["coarse"]["dx_m"], row["fine"]["dx_m"]
        cells = ", ".join(f"{g} {1000 * v['rms_difference_m']:.1f} mm" for g, v in row["gauges"].items())
        print(f"  dx {100 * dx0:g} cm ({row['coarse']['particles']}) vs {100 * dx1:g} cm "
              f"({row['fine']['particles']}): {cells}")
    for run, w, t in zip(res["runs"], res["wall_seconds"], res["t_reached_s"]):
        print(f"  {run}: t = {t:g} s in {w:.0f} s wall time" if w == w else f"  {run}: stopped at t = {t:g} s")
    path = Path(args.json) if args.json else Path(args.runs[-1]) / "convergence.json"
    path.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {path}")
    plt = pyplot()
    if plt is None:
        return
    series = [(read_series(Path(run) / "gauges.csv"), dx) for run, dx in zip(args.runs, res["dx_m"])]
    names = series[0][0][0][1:]
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 2.6 * len(names)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        for (cols, g), dx in series:
            ax.plot(g[:, 0], 1000 * g[:, cols.index(name)], label=f"dx = {100 * dx:g} cm")
        ax.set_ylabel(f"{name.removesuffix('_eta_m')} eta (mm)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend()
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 0].set_xlim(0, args.t_end)
    fig.tight_layout()
    png = path.with_suffix(".png")
    fig.savefig(png, dpi=100)
    print(f"wrote {png}")


if __name__ == "__main__":
    guarded(main)
