"""Turn an interFoam case of make_case.py into the committed VOF reference data (CSV).

    python postprocess/vof/analyse.py CASE_DIR [--out postprocess/vof/data] [--tag NAME]

Reads the case's ``case.json`` (make_case.py), its probes (``postProcessing/<name>/<start>/``:
every start-time folder, so a run continued from a written time is read whole, see
read_probe_series) and, for the column, the ASCII fields it wrote (a small reader below:
``internalField`` of a volScalarField / volVectorField, uniform or nonuniform, uncompressed).
The cells of a one-block blockMesh are numbered x fastest, then y, so their centres follow from
case.json.

* ``buchner``: ``<tag>_p02H.csv``, P = p/(rho g H) at each probe height of the case file (0.2 H:
  linear in y between the two wall cells' centres around it) against T = t sqrt(g/H), as the
  time-weighted mean over bins 0.005 wide in T; ``<tag>_profiles.csv``, the far-wall profile
  P against y/H at T = 2.6, 2.83 and 3.5 (linear in time between the steps around each);
  ``<tag>_summary.csv``, the measures of postprocess/dambreak_pressure.py taken of the series
  at every time step (not of the binned one); ``<tag>_wall_force.csv``, the far wall's pressure
  force over its whole height against T (binned as the series); ``<tag>_momentum.csv``, the
  water's momentum and the side walls' pressure forces at each written time (the fields).
* ``column_1x2m``: ``<tag>_front.csv``, the front (the furthest alpha.water = 0.5 crossing along
  the floor's row of cells) every 0.005 s until it reaches the far wall; ``<tag>_fast_water.csv``,
  at t = 0.70, 0.75, ..., 1.10 s (those written), the area of the cells with alpha.water > 0.5
  faster than 2 sqrt(g H) = 8.86 m/s (H = 2 m; the validation's "8.9 m/s"), their count, the
  fastest one's speed and the highest such cell, and the highest water.

Each CSV starts with ``#`` lines: solver and version, cell size, the commands that made it,
interFoam's run time, and the columns with units.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from isph_mpi.checks.analysis import box_filter, time_mean  # noqa: E402

DATA_DIR = Path(__file__).resolve().parent / "data"
PROFILE_T = (2.6, 2.83, 3.5)
FAST_T = tuple(round(0.70 + 0.05 * k, 2) for k in range(9))
BIN_T = 0.005
FRONT_DT = 0.005


# ----- readers ---------------------------------------------------------------------------------

def read_probes(path):
    """An OpenFOAM probes file of a scalar field: (times, values[n_times, n_probes], locations)."""
    locs = []
    with open(path) as f:
        for line in f:
            m = re.match(r"#\s*Probe\s+\d+\s+\(([^)]*)\)", line)
            if m:
                locs.append([float(v) for v in m.group(1).split()])
            elif not line.startswith("#"):
                break
    a = np.loadtxt(path, comments="#", ndmin=2)
    # a restarted run repeats times: keep the last of each
    t = a[:, 0]
    keep = np.r_[t[1:] > t[:-1], True] if len(t) > 1 else np.ones(1, bool)
    keep = np.flatnonzero(keep)
    _, first = np.unique(t[keep][::-1], return_index=True)
    idx = np.sort(keep[::-1][first])
    return a[idx, 0], a[idx, 1:], np.array(locs)


def read_probe_series(case, name, field):
    """The probes of ``field`` in ``postProcessing/<name>/<start>/`` over every start-time folder.

    A run continued from a written time (startFrom latestTime) writes its probes to a folder
    named after its start time. The folders are read in time order; each later one replaces the
    earlier ones' samples from its start time on (an earlier sample at the start time itself is
    kept when the later folder does not repeat it). Returns read_probes' (times, values,
    locations), the locations of the first folder.
    """
    dirs = sorted(time_dirs(Path(case) / "postProcessing" / name).items())
    if not dirs:
        raise FileNotFoundError(f"{case}: no postProcessing/{name}/<time>/ folders")
    t, v, locs = read_probes(dirs[0][1] / field)
    for start, d in dirs[1:]:
        tn, vn, ln = read_probes(d / field)
        if ln.shape != locs.shape or not np.allclose(ln, locs):
            raise ValueError(f"{d / field}: probe locations differ from {dirs[0][1] / field}")
        if len(tn) == 0:
            continue
        eps = 1e-9 * max(1.0, abs(start))
        keep = (t <= start + eps) & (t < tn[0] - eps)
        t, v = np.r_[t[keep], tn], np.vstack([v[keep], vn])
    return t, v, locs


def read_field(path, n_cells):
    """The internalField of an ASCII OpenFOAM volScalarField or volVectorField: (n,) or (n, 3)."""
    text = Path(path).read_text()
    m = re.search(r"internalField\s+(uniform|nonuniform)\s*", text)
    if m is None:
        raise ValueError(f"{path}: no internalField")
    rest = text[m.end():]
    if m.group(1) == "uniform":
        v = rest[:rest.index(";")].strip()
        if v.startswith("("):
            return np.tile([float(x) for x in v.strip("()").split()], (n_cells, 1))
        return np.full(n_cells, float(v))
    m2 = re.match(r"List<(scalar|vector)>\s*(\d+)\s*\(", rest)
    if m2 is None:
        raise ValueError(f"{path}: not an ASCII List<scalar|vector> (write ASCII, uncompressed)")
    kind, n = m2.group(1), int(m2.group(2))
    body = rest[m2.end():]
    end = body.index("\n)")
    vals = np.array(body[:end].replace("(", " ").replace(")", " ").split(), dtype=float)
    if kind == "vector":
        vals = vals.reshape(n, 3)
    if len(vals) != n or n != n_cells:
        raise ValueError(f"{path}: {len(vals)} values, {n} declared, {n_cells} cells")
    return vals


def time_dirs(case):
    out = {}
    for d in Path(case).iterdir():
        if d.is_dir():
            try:
                out[float(d.name)] = d
            except ValueError:
                pass
    return out


def _log_info(log):
    text = log.read_text(errors="replace")
    clock = re.findall(r"ClockTime = ([\d.]+) s", text)
    times = np.array([float(v) for v in re.findall(r"^Time = ([\d.eE+-]+)", text, re.M)])
    start = re.search(r"^Create mesh for time = ([\d.eE+-]+)", text, re.M)
    return {"clock_s": float(clock[-1]) if clock else float("nan"), "times": times,
            "start_s": float(start.group(1)) if start else 0.0}


def run_info(case):
    """interFoam's wall-clock time (s), its time steps and its end time, from log.interFoam.

    A run continued from a written time logs to log.interFoam.restart: then the steps are those of
    log.interFoam up to the restart's start time and the restart's, the wall clock both runs' sum
    (the first run's steps past the restart's start, whose samples the restart replaced, included),
    and ``parts`` says what each run did.
    """
    logs = [Path(case) / n for n in ("log.interFoam", "log.interFoam.restart")]
    parts = [_log_info(log) for log in logs if log.exists()]
    if not parts:
        return {}
    steps = 0
    for k, part in enumerate(parts):
        t = part["times"]
        if k + 1 < len(parts):  # the later run replaces this one's steps after its start
            t = t[t <= parts[k + 1]["start_s"] + 1e-9]
        steps += len(t)
    info = {"clock_s": sum(part["clock_s"] for part in parts), "steps": steps,
            "end_s": float(parts[-1]["times"][-1]) if len(parts[-1]["times"]) else float("nan")}
    if len(parts) > 1:
        info["parts"] = [{"start_s": part["start_s"], "end_s": float(part["times"][-1]) if len(part["times"]) else float("nan"),
                          "steps": len(part["times"]), "clock_s": part["clock_s"]} for part in parts]
    return info


def header(geo, info, argv, what, columns):
    cmd = geo.get("run_command", "postprocess/vof/run.sh ...")
    lines = [
        what,
        "solver: interFoam, OpenFOAM v1912 (Debian), serial; VOF water-air, laminar, surface tension "
        f"{geo['sigma_N_m']} N/m, no-slip walls, open top, released at once (no gate), the damBreak "
        f"tutorial's schemes, maxCo = maxAlphaCo = {geo['max_co']}",
        f"water {geo['rho_water']:g} kg/m^3, nu {geo['nu_water']:g} m^2/s; air {geo['rho_air']:g} kg/m^3, "
        f"nu {geo['nu_air']:g} m^2/s; g {geo['g_m_s2']} m/s^2; H = {geo['H_m']} m (the column's height)",
        f"box {geo['length_m']:.6g} m x {geo['height_m']:.6g} m, column {geo['column_m'][0]:.6g} m x "
        f"{geo['column_m'][1]:.6g} m, {geo['nx']} x {geo['ny']} uniform cells of {geo['dx_m']:.6g} x "
        f"{geo['dy_m']:.6g} m (H/{geo['cells_per_H']:.4g}); geometry from {geo['case_file']}",
        f"made by: {cmd} (= {geo.get('command', 'make_case.py')}; blockMesh; setFields; interFoam; "
        f"python postprocess/vof/analyse.py CASE_DIR), here python postprocess/vof/analyse.py {' '.join(map(str, argv))}",
    ]
    if info:
        line = (f"interFoam: {info['steps']} time steps to t = {info['end_s']:.4g} s, "
                f"{info['clock_s']:.0f} s wall clock on 1 core of a 2-core machine")
        if "parts" in info:
            first, *rest = info["parts"]
            line += (f" (run to t = {first['end_s']:.4g} s in {first['steps']} steps and {first['clock_s']:.0f} s, then "
                     + ", then ".join(f"continued from its fields at t = {r['start_s']:.4g} s (startFrom latestTime; "
                                      f"log.interFoam.restart) to t = {r['end_s']:.4g} s in {r['steps']} steps and "
                                      f"{r['clock_s']:.0f} s" for r in rest)
                     + "; the probes after each restart's start are the restart's)")
        lines.append(line)
    lines += ["columns: " + "; ".join(columns)]
    return "".join(f"# {s}\n" for s in lines)


def write_csv(path, head, names, rows, fmt):
    with open(path, "w") as f:
        f.write(head)
        f.write(",".join(names) + "\n")
        for r in rows:
            f.write(",".join(fm % v for fm, v in zip(fmt, r)) + "\n")
    print(f"wrote {path}")


# ----- Buchner -----------------------------------------------------------------------------------

def interp_y(locs_y, values, y):
    """values[..., n_probes] at height y, linear between the cell centres around it."""
    return np.array([np.interp(y, locs_y, row) for row in np.atleast_2d(values)])


def binned(T, P, width, T_end):
    """The time-weighted mean of P over bins [k w, (k+1) w) of T: (bin centres, means)."""
    edges = np.arange(0.0, T_end + 0.5 * width, width)
    edges = edges[edges <= T[-1] + 1e-12]
    return 0.5 * (edges[1:] + edges[:-1]), np.array([time_mean(T, P, a, b) for a, b in zip(edges[:-1], edges[1:])])


def measures(T, P, alpha_wall):
    def tmean(a, b):  # NaN unless the run covers the whole window
        return time_mean(T, P, a, b) if T[0] <= a and T[-1] >= b else float("nan")

    first = np.flatnonzero(P > 0.35)
    t035 = float(T[first[0]]) if len(first) else float("nan")
    Pf = box_filter(T, P, 0.01)
    sel = (T >= 2.5) & (T <= 3.2)
    k = int(np.argmax(np.where(sel, Pf, -np.inf)))
    sel2 = (T >= 5.0) & (T <= 7.0)
    k2 = int(np.argmax(np.where(sel2, P, -np.inf))) if sel2.any() else None
    wet = np.flatnonzero(alpha_wall.max(axis=1) > 0.5)
    out = [
        ("first_max_box0.01", float(Pf[k]) if T[-1] >= 3.2 else float("nan"), "P", "largest P over 2.5 <= T <= 3.2 of P box-filtered over 0.01 in T"),
        ("first_max_box0.01_T", float(T[k]), "T", "its time"),
        ("mean_3_5", tmean(3.0, 5.0), "P", "time-weighted mean of P over 3 <= T <= 5"),
        ("first_above_0.35", t035, "T", "first T with P > 0.35"),
        ("mean_2.70_2.85", tmean(2.70, 2.85), "P", "time-weighted mean over 2.70 <= T <= 2.85"),
        ("mean_3.0_3.5", tmean(3.0, 3.5), "P", "time-weighted mean over 3.0 <= T <= 3.5"),
        ("plateau_after_impact", tmean(t035 + 0.11, t035 + 0.26) if np.isfinite(t035) else float("nan"),
         "P", "time-weighted mean over 0.11-0.26 after the first T with P > 0.35"),
        ("end_T", float(T[-1]), "T", "the run's end (a mean whose window it does not reach is nan)"),
        ("water_at_wall_T", float(T[wet[0]]) if len(wet) else float("nan"), "T",
         "first T with alpha.water > 0.5 in a cell on the far wall"),
    ]
    if k2 is not None and T[-1] >= 7.0:
        out += [("second_peak", float(P[k2]), "P", "largest P over 5 <= T <= 7 (unfiltered)"),
                ("second_peak_T", float(T[k2]), "T", "its time")]
    return out


def analyse_buchner(case, geo, tag, out, argv, info):
    H, g = geo["H_m"], geo["g_m_s2"]
    scale_t = math.sqrt(g / H)
    pg = geo["rho_water"] * g * H
    t, p, locs = read_probe_series(case, "wallProbes", "p")
    ta, alpha, _ = read_probe_series(case, "wallProbes", "alpha.water")
    n = min(len(t), len(ta))
    t, p, alpha = t[:n], p[:n], alpha[:n]
    y = locs[:, 1]
    T = t * scale_t
    P = p / pg
    heights = geo["probe_heights_m"]
    series = {}
    for name, yp in heights.items():
        j = np.searchsorted(y, yp)
        j = min(max(j, 1), len(y) - 1)
        w = (yp - y[j - 1]) / (y[j] - y[j - 1])
        series[name] = ((1 - w) * P[:, j - 1] + w * P[:, j], (1 - w) * alpha[:, j - 1] + w * alpha[:, j])
    cell = f"H/{geo['cells_per_H']:.4g}"

    # series, binned
    names, cols, fmts, colsdoc = ["T"], [], ["%.4f"], ["T = t sqrt(g/H) (-), the bin's centre"]
    for name, (Pn, an) in series.items():
        Tb, Pb = binned(T, Pn, BIN_T, T[-1])
        _, ab = binned(T, an, BIN_T, T[-1])
        cols += [Pb, ab]
        names += [f"P_{name[2:]}", f"alpha_{name[2:]}"]
        fmts += ["%.5f", "%.4f"]
        colsdoc += [f"P = p/(rho_water g H) at the far wall, y = {heights[name]} m = {heights[name] / H:.3g} H "
                    "(static pressure p, not p_rgh; a half cell off the wall; mean over the bin) (-)",
                    "alpha.water there (mean over the bin) (-)"]
    head = header(geo, info, argv, f"VOF reference, Buchner dam break at {cell}: far-wall pressure against time, "
                  f"time-weighted means over bins {BIN_T} wide in T", colsdoc)
    rows = np.column_stack([Tb] + cols)
    write_csv(out / f"{tag}_p02H.csv", head, names, rows, fmts)

    # profiles
    prof, colsdoc, names = [y / H], ["y/H, the wall cells' centres (-)"], ["y_over_H"]
    for Tq in PROFILE_T:
        if Tq > T[-1]:
            continue
        prof.append(np.array([np.interp(Tq, T, P[:, j]) for j in range(len(y))]))
        prof.append(np.array([np.interp(Tq, T, alpha[:, j]) for j in range(len(y))]))
        names += [f"P_T{Tq:g}", f"alpha_T{Tq:g}"]
        colsdoc += [f"P = p/(rho_water g H) at T = {Tq:g} (static p, a half cell off the far wall) (-)",
                    f"alpha.water there at T = {Tq:g} (-)"]
    head = header(geo, info, argv, f"VOF reference, Buchner dam break at {cell}: far-wall pressure profiles "
                  "(linear in time between the two steps around each T)", colsdoc)
    write_csv(out / f"{tag}_profiles.csv", head, names, np.column_stack(prof), ["%.5f"] + ["%.5f", "%.4f"] * (len(prof) // 2))

    # the far wall's force, and the water's momentum at the written times (docs/notes/wall_pressure_measurement.md)
    rgh2 = pg * H
    Tb, Fb = binned(T, p.sum(axis=1) * geo["dy_m"] / rgh2, BIN_T, T[-1])
    head = header(geo, info, argv, f"VOF reference, Buchner dam break at {cell}: the far wall's pressure force "
                  f"against time, time-weighted means over bins {BIN_T} wide in T",
                  ["T = t sqrt(g/H) (-), the bin's centre",
                   "F_far = sum of the wall cells' static p times their height, over the whole wall, "
                   "/ (rho_water g H^2) (-; per unit width)"])
    write_csv(out / f"{tag}_wall_force.csv", head, ["T", "F_far"], np.column_stack([Tb, Fb]), ["%.4f", "%.5f"])
    nx, ny, dx, dy = geo["nx"], geo["ny"], geo["dx_m"], geo["dy_m"]
    rows = []
    for tw, d in sorted(time_dirs(case).items()):
        if tw <= 0 or not (d / "U").exists() or not (d / "p").exists():
            continue
        a = read_field(d / "alpha.water", nx * ny).reshape(ny, nx)
        u = read_field(d / "U", nx * ny).reshape(ny, nx, 3)
        pf = read_field(d / "p", nx * ny).reshape(ny, nx)
        m = geo["rho_water"] * a * dx * dy
        rows.append([tw, tw * scale_t, (m * u[:, :, 0]).sum(), (m * u[:, :, 1]).sum(), pf[:, 0].sum() * dy,
                     pf[:, -1].sum() * dy])
    head = header(geo, info, argv, f"VOF reference, Buchner dam break at {cell}: the water's momentum and the "
                  "walls' pressure forces at the times interFoam wrote its fields",
                  ["t (s)", "T = t sqrt(g/H) (-)", "Mx = sum rho_water alpha u_x dx dy (N s/m)",
                   "My, the same of u_y (N s/m)", "F_left = sum of the first column of cells' p times dy (N/m)",
                   "F_far = the same of the last column (N/m)"])
    write_csv(out / f"{tag}_momentum.csv", head, ["t", "T", "Mx", "My", "F_left", "F_far"], np.array(rows),
              ["%.4f", "%.4f", "%.3f", "%.3f", "%.2f", "%.2f"])

    # summary
    P02, _ = series["p_02H"]
    meas = measures(T, P02, alpha)
    head = header(geo, info, argv, f"VOF reference, Buchner dam break at {cell}: measures of P at 0.2 H, "
                  "taken of the series at every time step (postprocess/dambreak_pressure.py's measures)",
                  ["measure", "value", "unit (P = p/(rho g H), T = t sqrt(g/H))", "definition"])
    with open(out / f"{tag}_summary.csv", "w") as f:
        f.write(head + "measure,value,unit,definition\n")
        for name, v, unit, d in meas:
            f.write(f"{name},{v:.4f},{unit},{d.replace(',', ';')}\n")
    print(f"wrote {out / f'{tag}_summary.csv'}")
    for name, v, unit, _ in meas:
        print(f"  {name} = {v:.4f} {unit}")


# ----- the 1 m x 2 m column ------------------------------------------------------------------------

def front_of(x, alpha_row):
    """The furthest x where the floor row's alpha.water crosses 0.5 (linear between cells)."""
    wet = np.flatnonzero(alpha_row > 0.5)
    if len(wet) == 0:
        return float("nan")
    i = wet[-1]
    if i == len(x) - 1:
        return float(x[-1])
    a0, a1 = alpha_row[i], alpha_row[i + 1]
    return float(x[i] + (a0 - 0.5) / (a0 - a1) * (x[i + 1] - x[i]))


def analyse_column(case, geo, tag, out, argv, info):
    t, alpha, locs = read_probe_series(case, "floorProbes", "alpha.water")
    x = locs[:, 0]
    front = np.array([front_of(x, row) for row in alpha])
    L = geo["length_m"]
    reach = np.flatnonzero(front >= x[-1])
    t_end = t[reach[0]] if len(reach) else t[-1]
    tq = np.arange(0.0, t_end + 1e-9, FRONT_DT)
    fq = np.interp(tq, t, front)
    fq[0] = geo["column_m"][0]
    cell = f"{geo['dx_m'] * 100:.3g} cm"
    head = header(geo, info, argv, f"VOF reference, 1 m x 2 m dam break at {cell} cells: the surge front against time, "
                  f"every {FRONT_DT} s (linear between time steps) until it reaches the far wall at x = {L:g} m",
                  ["t (s)", "front_m: x of the furthest alpha.water = 0.5 crossing along the floor's row of cells, "
                   "linear between the cells' centres (m; the column's face starts at 1 m)"])
    write_csv(out / f"{tag}_front.csv", head, ["t_s", "front_m"], np.column_stack([tq, fq]), ["%.3f", "%.4f"])
    print(f"  front at 0.25 s: {np.interp(0.25, t, front):.4f} m")

    nx, ny, dx, dy = geo["nx"], geo["ny"], geo["dx_m"], geo["dy_m"]
    n = nx * ny
    yc = (np.arange(n) // nx + 0.5) * dy
    v_fast = 2.0 * math.sqrt(geo["g_m_s2"] * geo["H_m"])
    dirs = time_dirs(case)
    rows = []
    for tf in FAST_T:
        match = [d for tt, d in dirs.items() if abs(tt - tf) < 1e-6]
        if not match:
            continue
        a = read_field(match[0] / "alpha.water", n)
        U = read_field(match[0] / "U", n)
        speed = np.hypot(U[:, 0], U[:, 1])
        water = a > 0.5
        fast = water & (speed > v_fast)
        rows.append((tf, fast.sum() * dx * dy, int(fast.sum()), speed[water].max(),
                     speed[fast].max() if fast.any() else float("nan"),
                     yc[fast].max() if fast.any() else float("nan"), yc[water].max()))
        print(f"  t = {tf:.2f} s: fast area {rows[-1][1]:.4f} m^2 ({rows[-1][2]} cells), fastest {rows[-1][3]:.2f} m/s")
    head = header(geo, info, argv, f"VOF reference, 1 m x 2 m dam break at {cell} cells: the water faster than "
                  f"2 sqrt(g H) = {v_fast:.3f} m/s (H = 2 m, Ritter's front speed) in the written fields",
                  ["t (s)", f"fast_area_m2: the area of the cells with alpha.water > 0.5 and |U| > {v_fast:.3f} m/s (m^2)",
                   "fast_cells: their count", "max_speed_m_s: the fastest cell with alpha.water > 0.5 (m/s)",
                   "max_fast_speed_m_s: the fastest of the fast cells (the same; NaN if none) (m/s)",
                   "fast_top_m: the highest fast cell's centre (m)",
                   "water_top_m: the highest cell centre with alpha.water > 0.5 (m)"])
    write_csv(out / f"{tag}_fast_water.csv", head,
              ["t_s", "fast_area_m2", "fast_cells", "max_speed_m_s", "max_fast_speed_m_s", "fast_top_m", "water_top_m"],
              rows, ["%.2f", "%.5f", "%d", "%.3f", "%.3f", "%.3f", "%.3f"])


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("case", type=Path, help="the OpenFOAM case folder (written by make_case.py and run)")
    ap.add_argument("--out", type=Path, default=DATA_DIR, help="where the CSV files go (default postprocess/vof/data)")
    ap.add_argument("--tag", default=None, help="the files' name prefix (default: buchner_H<N> or "
                    "column_1x2m_<cell>cm, from case.json)")
    args = ap.parse_args(argv)
    geo = json.loads((args.case / "case.json").read_text())
    info = run_info(args.case)
    if geo["case"] == "buchner":
        tag = args.tag or f"buchner_H{geo['cells_per_H']:.0f}"
    else:
        tag = args.tag or f"column_1x2m_{geo['cell_m_requested'] * 100:g}cm"
    args.out.mkdir(parents=True, exist_ok=True)
    (analyse_buchner if geo["case"] == "buchner" else analyse_column)(args.case, geo, tag, args.out, argv, info)


if __name__ == "__main__":
    main()
