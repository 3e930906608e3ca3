"""Compare a Zhou & Teng (2010) Case A run with the NTHMP BP11 measurements.

    python postprocess/bp11_compare.py OUTPUT_DIR [--data DIR] [--t-end 2.0] [--reference DIR]
                                       [--record-offset SECONDS]

Reads OUTPUT_DIR/gauges.csv (gauges g1, g2) and slide.csv, and the measured records
W080518_05B.dat (gauges, mm) and S0518_05B.dat (slide displacement, mm) from
tests/data/nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide/Case_A. Prints, per gauge, the RMS
of (model - measured) over 0 <= t <= t_end, its ratio to the gauge's largest measured |eta|, the
coefficient of determination R^2 of the model against the record over the same window, and the
leading trough and crest (measured and modelled amplitude and time); writes them to
OUTPUT_DIR/bp11.json and draws OUTPUT_DIR/bp11_gauges.png (gauges and slide motion with data).
The issue's acceptance: RMS <= 20 % of max |eta|, leading trough and crest within 20 % in
amplitude and 0.1 s in time; the paper's best model reaches R^2 = 0.931 at g2 (Table 3).

Clocks: the model's t = 0 is the release, as in the slide record S0518_05B.dat. The gauge
record is compared with the model at t = file time + ``--record-offset`` (the record shifted
later by the offset). The default, 0.064 s, is the alignment in which Zhou & Teng (2010) draw
the Case A record in their Fig. 7a and score their models (read from the figure's vector data:
tests/data/nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide/SOURCE.md). bp11.json holds the
scores in the chosen alignment (``gauges``) and, under ``alignments``, in both the file's own
clock (``file``, offset 0) and the published one (``published``), for the run and for the
``--reference`` model alike.

Two diagnostics go with it (never applied to the figures above):
* timing: the shift of the model series that minimises its RMS error ("best shift"), per gauge;
* velocities: the model's u and v at the PIV section (x = 0.915 m, still depth 161.4 mm, five
  depths of V080518_05B.dat) from the particle snapshots (Shepard average over 2h), against the
  PIV record, with RMS, peak and best shift per depth; drawn to OUTPUT_DIR/bp11_piv.png. The
  S and V records are both sampled at 29 frames/s (video), the gauges every 0.05 s: these say
  whether the flow is in time with the slide where the gauges are not.

``--reference DIR`` adds a second model to the gauge plot and to bp11.json (with its own scores),
e.g. the linear potential-flow solution of the same case (``python -m isph_mpi.checks.potential_flow
runs/zhou_teng_2010_case_a.toml --out DIR``), which shows what the case's inputs alone give.
"""
import json
from pathlib import Path

import numpy as np

from common import DATA, ArgumentParser, fail, guarded, load_summary, pyplot, run_folder, snapshots
from isph_mpi.checks.analysis import best_shift, compare_gauge, read_series, rms

BP11 = DATA / "nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide" / "Case_A"
GAUGES = ("g1", "g2")
PIV_X_M = 0.1614 / np.tan(np.radians(10.0))  # the section where the still depth is 161.4 mm
PIV_Z_M = (-0.023144, -0.050247, -0.079349, -0.10845, -0.13755)  # readme_080518_05B.txt
# Zhou & Teng (2010) Fig. 7a draws W080518_05B.dat at the file's time + 0.064 s (+-0.005 s), the
# release 0.064 s before the file's t = 0 (SOURCE.md of the data): the published alignment
RECORD_OFFSET_S = 0.064


def compare_gauges(out_dir, data_dir=BP11, t_end=2.0, record_offset=RECORD_OFFSET_S):
    """Scores of gauges g1 and g2 of ``out_dir`` against the record whose times are shifted by
    ``record_offset`` (s): a dict gauge -> :func:`isph_mpi.checks.analysis.compare_gauge` plus the
    best-shift diagnostic."""
    w = np.loadtxt(next(Path(data_dir).glob("W*.dat")))
    t_rec = w[:, 0] + record_offset
    names, g = read_series(Path(out_dir) / "gauges.csv")
    missing = [name for name in GAUGES if f"{name}_eta_m" not in names]
    if missing:
        fail(f"{out_dir}/gauges.csv has no gauge {missing[0]}: not a run of runs/zhou_teng_2010_case_a.toml")
    out = {}
    for k, name in enumerate(GAUGES):
        eta = 1000.0 * g[:, names.index(f"{name}_eta_m")]
        c = compare_gauge(t_rec, w[:, k + 1], g[:, 0], eta, (0.0, t_end))
        c["units"] = "mm"
        c["best_shift_s"], c["rms_at_best_shift"] = best_shift(t_rec, w[:, k + 1], g[:, 0], eta, (0.0, t_end))
        out[name] = c
    return out


def compare(out_dir, data_dir=BP11, t_end=2.0, record_offset=RECORD_OFFSET_S):
    """The comparison as a dict (also used by the tests): ``gauges`` scored with the record
    shifted by ``record_offset``, and ``alignments`` with the scores at offset 0 (``file``), at
    the published offset (``published``) and, if it is neither, at the one given (``given``)."""
    offsets = {"file": 0.0, "published": RECORD_OFFSET_S}
    if record_offset not in offsets.values():
        offsets["given"] = record_offset
    alignments = {name: {"record_offset_s": off, "gauges": compare_gauges(out_dir, data_dir, t_end, off)}
                  for name, off in offsets.items()}
    chosen = next(a for a in alignments.values() if a["record_offset_s"] == record_offset)
    return {"t_range_s": [0.0, t_end], "record_offset_s": record_offset, "gauges": chosen["gauges"],
            "alignments": alignments}


def model_piv(out_dir):
    """Model velocity at the PIV points from the snapshots: times (n,), u and v (n, 5) in m/s."""
    from isph_mpi.model.case import load_case
    from isph_mpi.physics.indicator import shepard_average
    from isph_mpi.physics.kernels import KERNEL_IDS

    out_dir = Path(out_dir)
    case = load_case(out_dir / "case.toml")  # the run's copy; its spacing may be a --spacing override
    h = load_summary(out_dir)["spacing_m"] * case.h_factor
    kernel = KERNEL_IDS[case.kernel]
    pts = np.array([[PIV_X_M, z] for z in PIV_Z_M])
    times, vel = [], []
    for t, x, data in snapshots(out_dir):
        times.append(t)
        vel.append(shepard_average(pts, x, data["velocity"][:, :2], data["kind"], h, kernel))
    vel = np.array(vel)
    return np.array(times), vel[:, :, 0], vel[:, :, 1]


def compare_piv(out_dir, data_dir=BP11, t_end=2.0):
    """Per PIV depth and component: RMS of (model - measured) at the snapshot times over
    0 <= t <= t_end, the measured peak |velocity| and the model's best shift."""
    v = np.loadtxt(next(Path(data_dir).glob("V*.dat")))
    tm, um, vm = model_piv(out_dir)
    sel = (tm >= 0.0) & (tm <= t_end + 1e-9)
    data_sel = (v[:, 0] >= 0.0) & (v[:, 0] <= t_end + 1e-9)
    rows = []
    for k, z in enumerate(PIV_Z_M):
        for comp, model, col in (("u", um, 1 + k), ("v", vm, 6 + k)):
            meas = np.interp(tm[sel], v[:, 0], v[:, col])
            shift = best_shift(v[:, 0], v[:, col], tm, model[:, k], (0.0, t_end))
            rows.append({"z_m": z, "component": comp, "rms_m_s": rms(model[sel, k] - meas),
                         "max_abs_measured_m_s": float(np.max(np.abs(v[data_sel, col]))),
                         "best_shift_s": shift[0], "rms_at_best_shift_m_s": shift[1]})
    return {"x_m": PIV_X_M, "n_snapshots": int(sel.sum()), "rows": rows}, (tm, um, vm, v)


def _fmt(entry):
    d, m = entry["measured"], entry["model"]
    if not (d and m):
        return f"measured {d}, model {m}"
    return (f"measured {d[1]:+.2f} mm at {d[0]:.2f} s, model {m[1]:+.2f} mm at {m[0]:.2f} s "
            f"({100 * entry['amplitude_error']:+.0f} %, {entry['time_error_s']:+.3f} s)")


def _label(folder):
    """Legend label of a reference folder: the potential-flow solution says which one it is."""
    info = Path(folder) / "potential_flow.json"
    if info.is_file():
        return f"linear potential flow ({json.loads(info.read_text())['bottom']} bottom)"
    return Path(folder).name


def _report(res):
    print(f"gauge record at file time + {res['record_offset_s']:g} s:")
    for name, c in res["gauges"].items():
        print(f"{name}: RMS {c['rms']:.2f} mm = {100 * c['rms_over_max']:.0f} % of max |eta| {c['max_abs_measured']:.2f} mm;"
              f" R^2 {c['r2']:.3f}")
        print(f"    leading trough: {_fmt(c['leading_trough'])}")
        print(f"    leading crest:  {_fmt(c['leading_crest'])}")
        print(f"    (diagnostic) best shift: the model is {c['best_shift_s']:+.3f} s late; RMS then "
              f"{c['rms_at_best_shift']:.2f} mm = {100 * c['rms_at_best_shift'] / c['max_abs_measured']:.0f} %")
    for key, a in res["alignments"].items():
        if a["record_offset_s"] == res["record_offset_s"]:
            continue
        print(f"  in the {key} alignment (file time + {a['record_offset_s']:g} s):")
        for name, c in a["gauges"].items():
            tr, cr = c["leading_trough"], c["leading_crest"]
            waves = "; ".join(f"{w} {100 * e['amplitude_error']:+.0f} % / {e['time_error_s']:+.3f} s"
                              for w, e in (("trough", tr), ("crest", cr)) if "amplitude_error" in e)
            print(f"    {name}: RMS {100 * c['rms_over_max']:.0f} %, R^2 {c['r2']:.3f}" + (f"; {waves}" if waves else ""))


def main():
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", help="the output folder of a run of runs/zhou_teng_2010_case_a.toml")
    p.add_argument("--data", default=str(BP11),
                   help="the folder of the measured records W080518_05B.dat and S0518_05B.dat (default the Case_A "
                        "folder in tests/data)")
    p.add_argument("--t-end", type=float, default=2.0, metavar="SECONDS",
                   help="compare the gauges over 0 <= t <= SECONDS (default 2.0)")
    p.add_argument("--reference", default=None, help="a second output folder with gauges.csv, drawn and scored too")
    p.add_argument("--record-offset", type=float, default=RECORD_OFFSET_S, metavar="SECONDS",
                   help="compare the model at t with the gauge record at file time t - SECONDS (default "
                        f"{RECORD_OFFSET_S}: the alignment of Zhou & Teng 2010, Fig. 7a; 0: the file's own clock)")
    args = p.parse_args()
    out = run_folder(args.out, "gauges.csv")
    if not any(Path(args.data).glob("W*.dat")):
        fail(f"--data {args.data}: no W*.dat gauge record there; give the BP11 data folder")
    if args.reference:
        run_folder(args.reference, "gauges.csv")
    res = compare(out, args.data, args.t_end, args.record_offset)
    _report(res)
    if args.reference:
        res["reference"] = {"folder": str(args.reference),
                            **compare(args.reference, args.data, args.t_end, args.record_offset)}
        print(f"reference {args.reference}:")
        _report(res["reference"])
    piv = None
    if (out / "particles.pvd").is_file():
        res["piv"], piv = compare_piv(out, args.data, args.t_end)
        print(f"PIV section x = {res['piv']['x_m']:.3f} m, {res['piv']['n_snapshots']} snapshots "
              f"(RMS / measured peak, best shift):")
        for r in res["piv"]["rows"]:
            print(f"    {r['component']} at z = {1000 * r['z_m']:6.1f} mm: RMS {r['rms_m_s']:.3f} m/s / "
                  f"{r['max_abs_measured_m_s']:.3f} m/s = {100 * r['rms_m_s'] / r['max_abs_measured_m_s']:3.0f} %, "
                  f"model {r['best_shift_s']:+.3f} s late")
    (out / "bp11.json").write_text(json.dumps(res, indent=1) + "\n")
    plt = pyplot()
    if plt is None:
        return
    if piv is not None:
        tm, um, vm, v = piv
        fig, axes = plt.subplots(len(PIV_Z_M), 2, figsize=(11, 11), sharex=True)
        for k, z in enumerate(PIV_Z_M):
            for c, (name, model, col) in enumerate((("u", um, 1 + k), ("v", vm, 6 + k))):
                ax = axes[k, c]
                ax.plot(v[:, 0], v[:, col], "k.", ms=3, label="PIV")
                ax.plot(tm, model[:, k], "C0.-", label="isph_mpi")
                ax.set_ylabel(f"{name} (m/s), z = {1000 * z:.0f} mm")
                ax.grid(alpha=0.3)
        axes[0, 0].legend()
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
            ax.set_xlim(0, args.t_end)
        fig.tight_layout()
        fig.savefig(out / "bp11_piv.png", dpi=90)
        plt.close(fig)
    w = np.loadtxt(next(Path(args.data).glob("W*.dat")))
    s = np.loadtxt(next(Path(args.data).glob("S*.dat")))
    names, g = read_series(out / "gauges.csv")
    if args.reference:
        rn, rg = read_series(Path(args.reference) / "gauges.csv")
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for k, name in enumerate(GAUGES):
        ax = axes[k]
        ax.plot(w[:, 0] + args.record_offset, w[:, k + 1], "k.", ms=4,
                label=f"Zhou & Teng (2010), file time + {args.record_offset:g} s")
        ax.plot(g[:, 0], 1000 * g[:, names.index(f"{name}_eta_m")], "C0-", label="isph_mpi")
        if args.reference:
            ax.plot(rg[:, 0], 1000 * rg[:, rn.index(f"{name}_eta_m")], "C1--", label=_label(args.reference))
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
    print(f"wrote {out / 'bp11.json'}, {out / 'bp11_gauges.png'}" + (f" and {out / 'bp11_piv.png'}" if piv else ""))


if __name__ == "__main__":
    guarded(main)
