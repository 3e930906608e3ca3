"""Compare a Zhou & Teng (2010) Case A run with the NTHMP BP11 measurements.

    python postprocess/bp11_compare.py OUTPUT_DIR [--data DIR] [--t-end 2.0]

Reads OUTPUT_DIR/gauges.csv (gauges g1, g2) and slide.csv, and the measured records
W080518_05B.dat (gauges, mm) and S0518_05B.dat (slide displacement, mm) from
tests/data/nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide/Case_A. Prints, per gauge, the RMS
of (model - measured) over 0 <= t <= t_end, its ratio to the gauge's largest measured |eta|,
and the leading trough and crest (measured and modelled amplitude and time); writes them to
OUTPUT_DIR/bp11.json and draws OUTPUT_DIR/bp11_gauges.png (gauges and slide motion with data).
The issue's acceptance: RMS <= 20 % of max |eta|, leading trough and crest within 20 % in
amplitude and 0.1 s in time.
"""
import argparse
import json
from pathlib import Path

import numpy as np

from common import DATA, pyplot
from isph_mpi.analysis import compare_gauge, read_series

BP11 = DATA / "nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide" / "Case_A"
GAUGES = ("g1", "g2")


def compare(out_dir, data_dir=BP11, t_end=2.0):
    """The comparison as a dict (also used by the tests)."""
    out_dir, data_dir = Path(out_dir), Path(data_dir)
    w = np.loadtxt(next(data_dir.glob("W*.dat")))
    names, g = read_series(out_dir / "gauges.csv")
    res = {"t_range_s": [0.0, t_end], "gauges": {}}
    for k, name in enumerate(GAUGES):
        col = names.index(f"{name}_eta_m")
        c = compare_gauge(w[:, 0], w[:, k + 1], g[:, 0], 1000.0 * g[:, col], (0.0, t_end))
        c["units"] = "mm"
        res["gauges"][name] = c
    return res


def _fmt(entry):
    d, m = entry["measured"], entry["model"]
    if not (d and m):
        return f"measured {d}, model {m}"
    return (f"measured {d[1]:+.2f} mm at {d[0]:.2f} s, model {m[1]:+.2f} mm at {m[0]:.2f} s "
            f"({100 * entry['amplitude_error']:+.0f} %, {entry['time_error_s']:+.3f} s)")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--data", default=str(BP11))
    p.add_argument("--t-end", type=float, default=2.0)
    args = p.parse_args()
    out = Path(args.out)
    res = compare(out, args.data, args.t_end)
    for name, c in res["gauges"].items():
        print(f"{name}: RMS {c['rms']:.2f} mm = {100 * c['rms_over_max']:.0f} % of max |eta| {c['max_abs_measured']:.2f} mm")
        print(f"    leading trough: {_fmt(c['leading_trough'])}")
        print(f"    leading crest:  {_fmt(c['leading_crest'])}")
    (out / "bp11.json").write_text(json.dumps(res, indent=1) + "\n")
    plt = pyplot()
    if plt is None:
        return
    w = np.loadtxt(next(Path(args.data).glob("W*.dat")))
    s = np.loadtxt(next(Path(args.data).glob("S*.dat")))
    names, g = read_series(out / "gauges.csv")
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for k, name in enumerate(GAUGES):
        ax = axes[k]
        ax.plot(w[:, 0], w[:, k + 1], "k.", ms=4, label="Zhou & Teng (2010)")
        ax.plot(g[:, 0], 1000 * g[:, names.index(f"{name}_eta_m")], "C0-", label="isph_mpi")
        ax.set_ylabel(f"{name} eta (mm)")
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    try:
        sn, sl = read_series(out / "slide.csv")
        axes[2].plot(sl[:, 0], 1000 * sl[:, 1], "C0-", label="isph_mpi (prescribed)")
    except FileNotFoundError:
        pass
    axes[2].plot(s[:, 0], s[:, 1], "k.", label="measured")
    axes[2].set_ylabel("slide s (mm)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend()
    axes[2].set_xlim(0, args.t_end)
    fig.tight_layout()
    fig.savefig(out / "bp11_gauges.png", dpi=110)
    print(f"wrote {out / 'bp11.json'} and {out / 'bp11_gauges.png'}")


if __name__ == "__main__":
    main()
