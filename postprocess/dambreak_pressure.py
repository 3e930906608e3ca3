"""Dam-break wall pressure against the measurements of Buchner (2002) and Lobovsky et al. (2014).

    python postprocess/dambreak_pressure.py OUTPUT_DIR [--png pressure.png]

Reads ``pressure.csv`` of a run of ``runs/dambreak_buchner.toml`` or ``runs/dambreak_lobovsky.toml``
(the experiment is chosen by the case name in ``summary.json``), scales it to
``P = p / (rho g H)`` against ``T = t sqrt(g/H)`` (H = the water column's height), and measures
what the experiments are known for:

* Buchner, probe at 0.2 H: the first-impact plateau (the mean of P over 2.70 <= T <= 2.85,
  around the measured 0.687 at 2.77), the impact time (P first above 0.35, half the plateau),
  the second peak (the largest P over 5 <= T <= 7; measured 0.88 at 5.83), and the plateau
  after the series' own impact (the mean over the same window placed as the experiment's is
  after its impact, 0.11-0.26 later). The last tells the level of the plateau apart from its
  timing: a VOF solution of the idealised flow (interFoam at H/120, no gate) and isph_mpi both
  first pass 0.35 at T = 2.73-2.75, 0.15 after the experiment, so the fixed window catches
  them on their rise;
* Lobovsky, sensor p1 at z = 3 mm: the first rise (P first above 0.5; measured 2.43) and the
  impact peak (the largest P over 2.3 <= T <= 3.2; measured 2.84 at 2.45); p3 (z = 30 mm) the
  same way (measured 1.52 at 2.77).

The measures the peers report (issue 33; docs/notes/wall_pressure_measurement.md): Lobovsky p1's
impulse, the integral of P over 2.3 <= T <= 3.2 (measured 1.07); Buchner's first maximum over
2.5 <= T <= 3.2 (the digitized curve: 0.69) and the time-weighted mean over 3 <= T <= 5 (0.55).
They are taken of the series as written (``probes``) and box-filtered over 0.01 in T
(``probes_filtered``, as De Courcy et al. 2024 and TrixiParticles sample), and, where the run has
wall sensors (``probes.patch_m > 0``: ``sensors.csv``), of the sensors alike (``sensors``,
``sensors_filtered``); ``sampling`` gives each series' median sample spacing in T.

The same measures are applied to the digitized experimental curve, so the JSON holds both.
Writes ``pressure.json`` and a PNG (model and experiment per probe) into the output folder.
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from common import DATA, ArgumentParser, fail, guarded, load_summary, pyplot, run_folder
from isph_mpi.checks.analysis import box_filter, impulse, read_series, time_mean

REF = DATA / "dam_break_2d_3d_reference"

# experiment -> probe column in pressure.csv -> (data file, measures); measures: name ->
# (kind, T window or threshold, published value)
EXPERIMENTS = {
    "buchner": {
        "p_02H": ("buchner_2002_pressure_2d.txt", {
            "plateau": ("mean", (2.70, 2.85), 0.687),
            "impact_time": ("first_above", 0.35, None),
            "second_peak": ("max", (5.0, 7.0), 0.88),
            "plateau_after_impact": ("mean_after", (0.35, 0.11, 0.26), 0.687),
            "first_max": ("max", (2.5, 3.2), 0.69),
            "mean_3_5": ("time_mean", (3.0, 5.0), 0.55),
        }),
    },
    "lobovsky": {
        "p1": ("lobovsky_2014_pressure_p1.txt", {
            "first_rise": ("first_above", 0.5, 2.43),
            "peak": ("max", (2.3, 3.2), 2.84),
            "impulse": ("impulse", (2.3, 3.2), 1.07),
        }),
        "p3": ("lobovsky_2014_pressure_p3.txt", {
            "first_rise": ("first_above", 0.5, None),
            "peak": ("max", (2.3, 3.2), 1.52),
        }),
        "p4": ("lobovsky_2014_pressure_p4.txt", {
            "peak": ("max", (2.3, 3.2), None),
        }),
    },
}


#: the box filter's width in T = t sqrt(g/H), the peers' sampling interval
FILTER_T = 0.01
#: the series of a run that are measured: name -> (file, column suffix, box-filtered)
SERIES = {"probes": ("pressure.csv", "_Pa", False), "probes_filtered": ("pressure.csv", "_Pa", True),
          "sensors": ("sensors.csv", "_sensor_Pa", False), "sensors_filtered": ("sensors.csv", "_sensor_Pa", True)}


def measure(T, P, kind, arg):
    """One measure of a series: ``mean`` or ``max`` over a T window (max returns (value, T)),
    ``first_above`` the first T where P exceeds a level (NaN if never), ``mean_after`` (level,
    a, b) the mean over a T window from a to b after the series first exceeds the level;
    ``impulse`` the integral and ``time_mean`` the time-weighted mean over a T window
    (:mod:`isph_mpi.checks.analysis`)."""
    if kind == "impulse":
        return impulse(T, P, *arg)
    if kind == "time_mean":
        return time_mean(T, P, *arg)
    if kind == "first_above":
        above = np.flatnonzero(P > arg)
        return float(T[above[0]]) if len(above) else float("nan")
    if kind == "mean_after":
        start = measure(T, P, "first_above", arg[0])
        return measure(T, P, "mean", (start + arg[1], start + arg[2])) if np.isfinite(start) else float("nan")
    sel = (T >= arg[0]) & (T <= arg[1])
    if not sel.any():
        return float("nan")
    if kind == "mean":
        return float(np.mean(P[sel]))
    k = int(np.argmax(np.where(sel, P, -np.inf)))
    return [float(P[k]), float(T[k])]


def experiment_of(case_name):
    for name in EXPERIMENTS:
        if name in case_name:
            return name
    fail(f"case {case_name!r} is neither a Buchner nor a Lobovsky case; "
         "run runs/dambreak_buchner.toml or runs/dambreak_lobovsky.toml")


def main():
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir", help="the output folder of a run of runs/dambreak_buchner.toml or "
                                    "runs/dambreak_lobovsky.toml")
    ap.add_argument("--png", default=None, metavar="FILE",
                    help="the picture to write (default pressure.png in the output folder)")
    args = ap.parse_args()
    out = run_folder(args.out_dir, "summary.json", "case.toml", "pressure.csv")
    summary = load_summary(out)
    case = tomllib.loads((out / "case.toml").read_text())
    exp = experiment_of(summary["case"])
    H = max(w["box_m"][3] - w["box_m"][2] for w in case["water"])
    rho = case.get("fluid", {}).get("density_kg_m3", 1000.0)
    g = float(np.hypot(*case.get("fluid", {}).get("gravity_m_s2", [0.0, -9.81])))
    result = {"case": summary["case"], "experiment": exp, "H_m": H, "spacing_m": summary["spacing_m"],
              "H_over_dx": H / summary["spacing_m"], "filter_T": FILTER_T,
              "sensor_patch_m": case.get("probes", {}).get("patch_m", 0.0), "sampling": {}}
    series = {}
    for what, (csv, suffix, filtered) in SERIES.items():
        if not (out / csv).is_file():
            continue
        names, rows = read_series(out / csv)
        data = dict(zip(names, rows.T))
        T = data["time_s"] * np.sqrt(g / H)
        result["sampling"][what] = float(np.median(np.diff(T))) if len(T) > 1 else None
        result[what] = {}
        for probe, (fname, measures) in EXPERIMENTS[exp].items():
            col = f"{probe}{suffix}"
            if col not in data:
                continue
            P = data[col] / (rho * g * H)
            if filtered:
                P = box_filter(T, P, FILTER_T)
            ref = np.loadtxt(REF / fname)
            ref = ref[np.argsort(ref[:, 0], kind="stable")]
            row = {}
            for name, (kind, arg, published) in measures.items():
                model = measure(T, P, kind, arg)
                measured = measure(ref[:, 0], ref[:, 1], kind, arg)
                entry = {"model": model, "experiment_curve": measured, "published": published}
                value = model[0] if isinstance(model, list) else model
                if published is not None and np.isfinite(value):
                    entry["relative_error"] = (value - published) / published if kind != "first_above" else None
                    entry["difference"] = value - published
                row[name] = entry
                print(f"{what:16s} {probe:6s} {name:12s} model {_fmt(model)}  experiment curve {_fmt(measured)}"
                      + (f"  published {published}" if published is not None else ""))
            result[what][probe] = row
            if what == "probes":
                series[probe] = [T, P, ref, None]
            elif what == "sensors" and probe in series:
                series[probe][3] = (T, P)
    (out / "pressure.json").write_text(json.dumps(result, indent=1) + "\n")
    plt = pyplot()
    if plt is None:
        return
    png = args.png or str(out / "pressure.png")
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.6 * len(series)), squeeze=False)
    for ax, (probe, (T, P, ref, sensor)) in zip(axes[:, 0], series.items()):
        ax.plot(T, P, "k-", lw=0.8, label=f"isph_mpi probe, H/dx = {H / summary['spacing_m']:.0f}")
        if sensor is not None:
            ax.plot(*sensor, "-", color="tab:blue", lw=0.6,
                    label=f"isph_mpi wall sensor, {1000 * result['sensor_patch_m']:g} mm")
        ax.plot(ref[:, 0], ref[:, 1], "o", ms=3, mfc="none", label="experiment")
        ax.set_ylabel(f"{probe}: p / (rho g H)")
        ax.set_xlim(0, min(float(T.max()), 8.0))
        top = 2.0 * float(ref[:, 1].max())
        peak = max(float(np.nanmax(P)), float(np.nanmax(sensor[1])) if sensor is not None else 0.0)
        if peak > top:  # impact spikes would flatten the comparison: clip, and say so
            ax.set_ylim(min(0.0, float(np.nanmin(P))), top)
            ax.text(0.99, 0.95, f"clipped: model peaks up to {peak:.1f}", transform=ax.transAxes,
                    ha="right", va="top", fontsize=8)
        ax.legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("t (g/H)^1/2")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"written {png}")


def _fmt(v):
    return f"{v[0]:.3f} at T = {v[1]:.2f}" if isinstance(v, list) else f"{v:.3f}"


if __name__ == "__main__":
    guarded(main)
