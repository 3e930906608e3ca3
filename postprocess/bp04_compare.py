"""Compare a run of runs/synolakis_bp04_breaking.toml with the NTHMP BP04 laboratory data.

    python postprocess/bp04_compare.py OUTPUT_DIR [--data DIR] [--json FILE] [--png FILE]

Synolakis (1987): a solitary wave of H/d = 0.3 breaking on a 1:19.85 beach. All figures are in
the benchmark's axes and units: x = 0 at the still shoreline, x positive offshore, y = 0 at the
still-water level, lengths over d, times over T = sqrt(d/g), t = 0 when the crest is at X1.
The case is built in these axes; the script still takes the shoreline from the run-up beach line
(where it crosses the still level) and the offshore direction from the wave's direction, so a
mirrored or shifted case reads the same.

* **Profiles** at t/T = 15, 20, 25, 30 against profiles/Case0_3_tNN.txt: the model's surface at
  each measured x found as the gauges find it (:func:`indicator_surface`: where the fluid
  indicator drops through 1/2 going up from the bed; a dry line reads the bed), and the RMS of
  (model - measured) eta over the measured x range, as a fraction of H. Beside it (in the JSON
  and the plot) the highest fluid particle plus dx/2 in bins of dx (:func:`top_particle_surface`),
  which reads low by up to dx/2 where the top row has settled and high under spray.
* **Run-up**: the largest R/d of runup.csv (the beach line's water's edge, height above the
  still level), after a running median over 5 samples (0.05 s) that drops one-sample spikes of
  a film or a drop on the beach; the raw maximum beside it. The monitor finds the edge where
  the water is about dx/2 deep: on this gentle beach the still water reads about -1.1 dx (the
  lattice leaves the last 20 dx of the shoreline wedge dry), so the reading before the wave
  comes near (the median over t <= 5 T) is taken off as the gauge's zero
  (``still_water_reading_d``; ``max_R_d_uncorrected`` keeps it). The laboratory value is the
  mean R/d of Lab_runup.txt's points with 0.29 <= H/d <= 0.31 (listed in the JSON).
* **Toe gauge**: the gauge at x = X0 against the solitary wave's ``eta(t) = H sech^2(gamma
  (X0 - X1 + c t)/d)``, c = sqrt(g (d + H)), over 0 <= t <= 2 (X1 - X0)/c (the wave has not yet
  broken): crest height and time, RMS of the shape as a
  fraction of H, and the time shift that fits best (a diagnostic).
* **Health**: fluid volume change, wall crossings, fast and clamped particle-steps from
  summary.json; the largest share of the fluid faster than 2 sqrt(g (d + H)) in any snapshot.

Writes ``OUTPUT_DIR/bp04.json`` and ``OUTPUT_DIR/bp04.png`` (or ``--json``, ``--png``).
"""
import json
import math
from pathlib import Path

import numpy as np

from common import DATA, ArgumentParser, fail, guarded, load_summary, pyplot, run_folder, snapshots
from isph_mpi.model import wave as solitary
from isph_mpi.checks.analysis import best_shift, read_series, rms, running_median
from isph_mpi.model.case import parse_case

BP04 = DATA / "nthmp_bp04_solitary_wave_simple_beach_lab"
PROFILE_TIMES = (15, 20, 25, 30)  # t/T of profiles/Case0_3_tNN.txt
LAB_H_RANGE = (0.29, 0.31)


def lab_runup(data_dir=BP04, h_range=LAB_H_RANGE):
    """Mean R/d of the laboratory points with H/d in ``h_range``, and the points."""
    lab = np.loadtxt(Path(data_dir) / "Lab_runup.txt", comments="#")
    sel = lab[(lab[:, 0] >= h_range[0] - 1e-12) & (lab[:, 0] <= h_range[1] + 1e-12)]
    return float(sel[:, 1].mean()), [{"H_d": float(a), "R_d": float(b), "d_cm": float(c)} for a, b, c in sel]


class Axes:
    """The run's case and the map from its axes to the benchmark's."""

    def __init__(self, out):
        self.case = parse_case((Path(out) / "case.toml").read_text())
        self.summary = load_summary(out)
        self.dx = self.summary["spacing_m"]
        w = self.case.initial_wave
        if w is None or self.case.runup_beach_m is None:
            fail(f"{out}: the case has no [initial_wave] or no [runup] beach: not a BP04 run "
                 "(runs/synolakis_bp04_breaking.toml)")
        self.wave, self.d, self.H = w, w.depth_m, w.height_m
        self.g = float(np.hypot(*self.case.gravity_m_s2))
        self.T = math.sqrt(self.d / self.g)
        (xa, ya), (xb, yb) = self.case.runup_beach_m
        self.x_shore = xa + (w.still_level_m - ya) * (xb - xa) / (yb - ya)
        self.offshore = 1.0 if w.direction == "negative_x" else -1.0  # benchmark x grows offshore
        self.slope = abs((yb - ya) / (xb - xa))

    def xb(self, x):
        """Benchmark x (m) of the case's x."""
        return self.offshore * (np.asarray(x, float) - self.x_shore)

    def bed(self, x_b):
        """The still bottom's elevation (m, above the still level) at benchmark x."""
        return np.maximum(-self.slope * np.asarray(x_b, float), -self.d)


def top_particle_surface(x, kind, ax):
    """The surface as the highest fluid particle plus dx/2 in bins of dx along x (benchmark x
    bin centres, eta in m); particles with no other fluid particle within 1.5 dx (single drops)
    do not count; a bin with no water reads the bed."""
    from isph_mpi.physics.neighbours import build_neighbour_lists

    dx = ax.dx
    p = np.ascontiguousarray(x[kind == 0][:, :2])
    ptr, _ = build_neighbour_lists(p, len(p), len(p), 1.5 * dx)
    p = p[np.diff(ptr) > 1]  # the list holds the particle itself
    xb = ax.xb(p[:, 0])
    y = p[:, 1] - ax.wave.still_level_m
    edges = np.arange(xb.min() - dx, xb.max() + 2 * dx, dx)
    idx = np.digitize(xb, edges) - 1
    top = np.full(len(edges) - 1, -np.inf)
    np.maximum.at(top, idx, y + 0.5 * dx)
    centres = 0.5 * (edges[:-1] + edges[1:])
    bed = ax.bed(centres)
    return centres, np.maximum(np.where(np.isfinite(top), top, bed), bed)


def indicator_surface(x, kind, ax, xb_points):
    """The surface at benchmark x ``xb_points`` (m) as the gauges find it
    (:mod:`isph_mpi.simulation.monitors`): up a vertical line from the bed, where the kernel-smoothed fluid
    indicator first drops through 1/2 (sampled every dx/4, interpolated); spray above the water
    column does not count; a line with no wet point (the dry beach, a film thinner than about
    dx/2) reads the bed."""
    from isph_mpi.physics.indicator import column_top, fluid_indicator
    from isph_mpi.physics.kernels import KERNEL_IDS, lattice_kernel_sum

    c = ax.case
    dx, h, kern = ax.dx, c.h_factor * ax.dx, KERNEL_IDS[c.kernel]
    pts_all = np.ascontiguousarray(x[:, :2], dtype=np.float64)
    kind = np.ascontiguousarray(kind, dtype=np.int8)
    m = np.full(len(pts_all), c.density_kg_m3 / lattice_kernel_sum(dx, h, kern))
    step = 0.25 * dx
    xb_points = np.asarray(xb_points, float)
    x_case = ax.x_shore + ax.offshore * xb_points
    bed = ax.bed(xb_points)
    ys = np.arange(-ax.d - dx, 2.0 * ax.d, step)
    grid = np.stack([np.repeat(x_case, len(ys)), np.tile(ys + ax.wave.still_level_m, len(x_case))], axis=1)
    ind = fluid_indicator(np.ascontiguousarray(grid), pts_all, m, kind, len(pts_all), h, kern,
                          c.density_kg_m3).reshape(len(x_case), len(ys))
    top = np.array([column_top(col, ys, step) for col in ind])
    return np.where(np.isfinite(top), np.maximum(top, bed), bed)


def compare_profiles(out, ax, data_dir=BP04):
    snaps = {round(t / ax.T, 3): (t, x, d) for t, x, d in snapshots(out)}
    res, curves = {}, {}
    for tt in PROFILE_TIMES:
        lab = np.loadtxt(Path(data_dir) / "profiles" / f"Case0_3_t{tt}.txt")
        key = min(snaps, key=lambda k: abs(k - tt)) if snaps else None
        if key is None or abs(key - tt) > 0.01:
            res[str(tt)] = {"missing": f"no snapshot at t/T = {tt}"}
            continue
        t, x, d = snaps[key]
        xg = np.arange(-12.0 * ax.d, 25.0 * ax.d, ax.dx)
        eta_g = indicator_surface(x, d["kind"], ax, xg) / ax.d
        err = indicator_surface(x, d["kind"], ax, lab[:, 0] * ax.d) / ax.d - lab[:, 1]
        xc, eta_top = top_particle_surface(x, d["kind"], ax)
        err_top = np.interp(lab[:, 0] * ax.d, xc, eta_top / ax.d, left=np.nan, right=np.nan) - lab[:, 1]
        hd = ax.H / ax.d
        res[str(tt)] = {"t_s": t, "x_range_d": [float(lab[:, 0].min()), float(lab[:, 0].max())],
                        "n_points": int(len(lab)), "rms_eta_d": rms(err), "rms_over_H": rms(err) / hd,
                        "max_abs_error_over_H": float(np.nanmax(np.abs(err))) / hd,
                        "mean_error_over_H": float(np.nanmean(err)) / hd,
                        "top_particle": {"rms_over_H": rms(err_top) / hd,
                                         "mean_error_over_H": float(np.nanmean(err_top)) / hd}}
        curves[tt] = (xg / ax.d, eta_g, lab, xc / ax.d, eta_top / ax.d)
    return res, curves


def compare_runup(out, ax):
    _, r = read_series(Path(out) / "runup.csv")
    t, R = r[:, 0], r[:, 1]
    zero = float(np.nanmedian(R[t <= 5 * ax.T]))  # the still water's reading, before the wave is near
    R = R - zero
    ok = np.isfinite(R)
    med = running_median(R)
    k = int(np.nanargmax(np.where(np.isfinite(med), med, -np.inf)))
    k_raw = int(np.nanargmax(np.where(ok, R, -np.inf)))
    return {"max_R_d": float(med[k] / ax.d), "t_of_max_over_T": float(t[k] / ax.T),
            "still_water_reading_d": zero / ax.d, "max_R_d_uncorrected": float((med[k] + zero) / ax.d),
            "max_R_d_raw": float(R[k_raw] / ax.d), "t_of_raw_max_over_T": float(t[k_raw] / ax.T),
            "t_end_over_T": float(t[-1] / ax.T),
            "max_at_end_of_series": bool(t[-1] - t[k] < 2 * ax.T)}, (t / ax.T, med / ax.d, R / ax.d)


#: the wave at the toe is compared with the case's initial wave moved at its celerity
THEORY_LABEL = {"boussinesq": "c = sqrt(g (d + H))", "long_wave": "c = sqrt(g (d + H))",
                "grimshaw": "Grimshaw's third order"}


def compare_toe(out, ax):
    names, g = read_series(Path(out) / "gauges.csv")
    gx = {gg.name: gg.x_m for gg in ax.case.gauges}
    x0_b = ax.d / ax.slope  # the toe, X0 = d cot(beta)
    name = min(gx, key=lambda n: abs(ax.xb(gx[n]) - x0_b))
    if abs(ax.xb(gx[name]) - x0_b) > ax.dx:
        return {"missing": f"no gauge at the toe x = {x0_b:g} m"}, None
    t, eta = g[:, 0], g[:, names.index(f"{name}_eta_m")]
    c = solitary.celerity(ax.wave, ax.g)
    t_peak = abs(ax.wave.crest_x_m - gx[name]) / c
    sel = t <= 2 * t_peak + 1e-9
    theory = solitary.elevation(ax.wave, np.full(len(t), gx[name]), t, ax.g)
    k = int(np.nanargmax(np.where(sel, eta, -np.inf)))
    shift, shift_rms = best_shift(t[sel], theory[sel], t, eta, (0.0, 2 * t_peak), max_shift=0.1, step=0.002)
    return {"gauge": name, "x_benchmark_d": float(ax.xb(gx[name]) / ax.d),
            "window_s": [0.0, 2 * t_peak], "crest_height_over_H": float(eta[k] / ax.H),
            "crest_height_error": float(eta[k] / ax.H - 1.0),
            "crest_time_s": float(t[k]), "theory_crest_time_s": t_peak,
            "crest_time_error_over_T": float((t[k] - t_peak) / ax.T),
            "shape_rms_over_H": rms(eta[sel] - theory[sel]) / ax.H,
            "best_shift_s": shift, "shape_rms_over_H_at_best_shift": shift_rms / ax.H,
            "theory": THEORY_LABEL.get(ax.wave.theory, THEORY_LABEL["boussinesq"])}, (t, eta, theory, sel)


def health(out, ax):
    s = ax.summary
    fast = 2.0 * math.sqrt(ax.g * (ax.d + ax.H))
    worst, t_worst, umax = 0.0, None, 0.0
    for t, x, d in snapshots(out):
        fl = d["kind"] == 0
        speed = np.hypot(*d["velocity"][fl, :2].T)
        share = float(np.mean(speed > fast))
        umax = max(umax, float(speed.max()))
        if share > worst or t_worst is None:
            worst, t_worst = share, t
    steps = max(s["n_fluid"] * s["steps"], 1)  # all segments of a restarted run
    return {"status": s["status"], "t_end_s": s["t_end"], "n_fluid": s["n_fluid"], "n_boundary": s["n_boundary"],
            "spacing_m": ax.dx, "d_over_dx": ax.d / ax.dx, "steps": s["steps"], "wall_seconds": s["wall_seconds"],
            "n_ranks": s["n_ranks"],
            "fluid_volume_relative_change": s["fluid_volume_relative_change"],
            "wall_crossings": s["wall_crossings"], "wall_crossings_per_particle_step": s["wall_crossings"] / steps,
            "negative_pressure_clamped_particle_steps": s["negative_pressure_clamped_particle_steps"],
            "clamped_share_of_particle_steps": s["negative_pressure_clamped_particle_steps"] / steps,
            "fast_speed_m_s": fast, "largest_fast_share_in_a_snapshot": worst, "at_t_s": t_worst,
            "largest_speed_in_snapshots_m_s": umax,
            "summary_fast_particle_steps": s["fast_particle_steps"], "summary_fast_speed_m_s": s["fast_speed_m_s"],
            "speed_limited_particle_steps": s["speed_limited_particle_steps"],
            "pushed_out_of_walls_and_slides": s["pushed_out_of_walls_and_slides"]}


def compare(out, data_dir=BP04):
    ax = Axes(out)
    profiles, curves = compare_profiles(out, ax, data_dir)
    runup, rseries = compare_runup(out, ax)
    lab_mean, lab_points = lab_runup(data_dir)
    runup.update({"lab_R_d": lab_mean, "lab_points": lab_points,
                  "relative_error": runup["max_R_d"] / lab_mean - 1.0})
    toe, tseries = compare_toe(out, ax)
    scored = [p["rms_over_H"] for p in profiles.values() if "rms_over_H" in p]
    res = {"folder": str(out), "d_m": ax.d, "H_m": ax.H, "T_s": ax.T, "profiles": profiles,
           "profile_rms_over_H_max": max(scored) if scored else None,
           "runup": runup, "toe": toe, "health": health(out, ax)}
    return res, (curves, rseries, tseries, ax)


def _report(res):
    h = res["health"]
    print(f"{res['folder']}: dx = d/{h['d_over_dx']:.0f}, {h['n_fluid']} fluid particles, {h['status']} at "
          f"t = {h['t_end_s']:.3f} s, {h['wall_seconds']:.0f} s on {h['n_ranks']} ranks")
    for tt, p in res["profiles"].items():
        if "rms_over_H" in p:
            print(f"  profile t/T = {tt}: RMS {100 * p['rms_over_H']:.1f} % of H over x/d = {p['x_range_d'][0]:.2f} "
                  f"to {p['x_range_d'][1]:.2f} (mean {100 * p['mean_error_over_H']:+.1f} %); highest particle: "
                  f"{100 * p['top_particle']['rms_over_H']:.1f} % "
                  f"(mean {100 * p['top_particle']['mean_error_over_H']:+.1f} %)")
        else:
            print(f"  profile t/T = {tt}: {p['missing']}")
    r = res["runup"]
    pts = ", ".join(f"H/d {p['H_d']:.3f}: {p['R_d']:.3f}" for p in r["lab_points"])
    print(f"  run-up R/d {r['max_R_d']:.3f} at t/T = {r['t_of_max_over_T']:.1f} (raw max {r['max_R_d_raw']:.3f}; "
          f"still-water reading {r['still_water_reading_d']:+.3f} taken off, {r['max_R_d_uncorrected']:.3f} with it); "
          f"lab {r['lab_R_d']:.4f} ({pts}): {100 * r['relative_error']:+.1f} %")
    t = res["toe"]
    if "missing" not in t:
        print(f"  toe: crest {t['crest_height_over_H']:.3f} H at {t['crest_time_s']:.3f} s "
              f"(theory {t['theory_crest_time_s']:.3f} s, "
              f"{t['crest_time_error_over_T']:+.2f} T); shape RMS {100 * t['shape_rms_over_H']:.1f} % of H "
              f"({100 * t['shape_rms_over_H_at_best_shift']:.1f} % shifted by {t['best_shift_s']:+.3f} s)")
    print(f"  volume {100 * h['fluid_volume_relative_change']:+.2f} %, wall crossings {h['wall_crossings']} "
          f"({h['wall_crossings_per_particle_step']:.1e}/particle-step), "
          f"clamped {h['negative_pressure_clamped_particle_steps']} "
          f"({h['clamped_share_of_particle_steps']:.1e}), largest share faster than {h['fast_speed_m_s']:.2f} m/s "
          f"{100 * h['largest_fast_share_in_a_snapshot']:.3f} % (t = {h['at_t_s']:.2f} s), fastest "
          f"{h['largest_speed_in_snapshots_m_s']:.2f} m/s")


def plot(res, extra, path):
    plt = pyplot()
    if plt is None:
        return False
    curves, (tr, rmed, rraw), toe, ax = extra
    fig = plt.figure(figsize=(12, 10))
    grid = fig.add_gridspec(3, 2)
    for k, tt in enumerate(PROFILE_TIMES):
        a = fig.add_subplot(grid[k // 2, k % 2])
        xs = np.linspace(-12, 25, 200)
        a.fill_between(xs, ax.bed(xs * ax.d) / ax.d, -1.05, color="0.85")
        if tt in curves:
            xc, eta, lab, xt, eta_top = curves[tt]
            a.plot(xt, eta_top, "C1-", lw=0.6, alpha=0.6, label="highest particle + dx/2")
            a.plot(xc, eta, "C0-", lw=1, label=f"isph_mpi, dx = d/{ax.d / ax.dx:.0f} (indicator)")
            a.plot(lab[:, 0], lab[:, 1], "k.", ms=4, label="Synolakis (1987)")
            a.set_title(f"t/T = {tt}: RMS {100 * res['profiles'][str(tt)]['rms_over_H']:.1f} % of H")
        a.set_xlim(-12, 25)
        a.set_ylim(-0.1, 0.6)
        a.set_xlabel("x/d")
        a.set_ylabel("eta/d")
        a.grid(alpha=0.3)
        if k == 0:
            a.legend(loc="upper right")
    a = fig.add_subplot(grid[2, 0])
    if toe is not None:
        t, eta, theory, sel = toe
        a.plot(t / ax.T, theory / ax.d, "k--", label=f"solitary wave, {THEORY_LABEL.get(ax.wave.theory, THEORY_LABEL['boussinesq'])}")
        a.plot(t / ax.T, eta / ax.d, "C0-", label="isph_mpi")
        a.axvspan(0, t[sel][-1] / ax.T, color="C2", alpha=0.1)
        a.set_title(f"toe x = X0: crest {res['toe']['crest_height_over_H']:.3f} H, shape RMS "
                    f"{100 * res['toe']['shape_rms_over_H']:.1f} % of H")
    a.set_xlabel("t/T")
    a.set_ylabel("eta/d")
    a.set_xlim(0, 15)
    a.legend(loc="upper right")
    a.grid(alpha=0.3)
    a = fig.add_subplot(grid[2, 1])
    a.plot(tr, rraw, "C0-", lw=0.5, alpha=0.5, label="runup.csv")
    a.plot(tr, rmed, "C0-", label="running median (5 samples)")
    r = res["runup"]
    a.axhline(r["lab_R_d"], color="k", ls="--", label=f"lab, H/d 0.29-0.31: {r['lab_R_d']:.3f}")
    a.axhspan(0.9 * r["lab_R_d"], 1.1 * r["lab_R_d"], color="k", alpha=0.08)
    a.set_title(f"run-up: largest R/d {r['max_R_d']:.3f} at t/T = {r['t_of_max_over_T']:.1f}")
    a.set_xlabel("t/T")
    a.set_ylabel("R/d")
    a.legend(loc="lower right")
    a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def main():
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", help="the output folder of a run of runs/synolakis_bp04_breaking.toml")
    p.add_argument("--data", default=str(BP04),
                   help="the folder of the BP04 laboratory data (default tests/data/nthmp_bp04_solitary_wave_simple_beach_lab)")
    p.add_argument("--json", default=None, help="the JSON to write (default OUTPUT_DIR/bp04.json)")
    p.add_argument("--png", default=None, help="the picture to write (default OUTPUT_DIR/bp04.png)")
    args = p.parse_args()
    out = run_folder(args.out, "case.toml", "summary.json", "gauges.csv", "runup.csv", "particles.pvd")
    res, extra = compare(out, args.data)
    _report(res)
    js = Path(args.json) if args.json else out / "bp04.json"
    js.write_text(json.dumps(res, indent=1) + "\n")
    png = Path(args.png) if args.png else out / "bp04.png"
    print(f"wrote {js}" + (f" and {png}" if plot(res, extra, png) else ""))


if __name__ == "__main__":
    guarded(main)
