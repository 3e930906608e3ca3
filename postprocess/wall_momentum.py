"""The Buchner dam break's wall loads against the water's momentum, and against the VOF reference.

    python postprocess/wall_momentum.py OUTPUT_DIR [--window 0.5 0.75] [--vof H60]

Reads the particle snapshots of a run of ``runs/dambreak_buchner.toml`` (written every 0.01 s or
so: ``time.output_interval_s``) and, at each snapshot:

* the water's momentum ``Mx = sum m u_x`` and ``My``;
* the pressure force (N per m of width) the wall particles' own pressure gives on the left and the
  far wall, the sum of the first row's pressure times the spacing (the wall sensors' reading,
  integrated over the wall's height), and on the floor the same.

Over the window (seconds) it writes what the walls' readings account for against the momentum
the water actually gains or loses: the far wall's impulse implied by the momentum,
``int F_left dt - (Mx(t1) - Mx(t0))``, against the far wall's reading ``int F_far dt``, and the
floor's reading less the weight against ``My(t1) - My(t0)``. Where the reading is the load the
wall exerts in the run's own dynamics the two agree; where they differ, the difference is
delivered by something the pressure field does not show (the Neumann pairs' approach term, the
corrector's non-conservative part; docs/notes/wall_pressure_measurement.md). The committed VOF
reference (``postprocess/vof/data/buchner_<tag>_momentum.csv`` and ``_wall_force.csv``) gives, for
a run of that case, the same figures of the interFoam solution: its momentum at its written
times and its far wall's force over the whole height. Prints them and writes
``wall_momentum.json`` into the output folder.
"""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np

from common import ROOT, ArgumentParser, fail, guarded, load_summary, run_folder, snapshots
from isph_mpi.checks.analysis import impulse, read_series
from isph_mpi.physics.kinds import FLUID

VOF = ROOT / "postprocess" / "vof" / "data"


def read_csv(path):
    """A committed VOF CSV (``#`` lines, a header of names, numbers) as {name: column}."""
    names, a = read_series(path)
    return {n: a[:, k] for k, n in enumerate(names)}


def loads(out):
    """Per snapshot: t, Mx, My, F_left, F_far, F_floor (N/m) and the water's weight (N/m); and
    the case's name, rho0, |g| and the water column's height."""
    case = tomllib.loads((out / "case.toml").read_text())
    dx = float(load_summary(out)["spacing_m"])  # the run's own (--spacing overrides the case file's)
    walls = case.get("walls", [])
    pts = np.asarray(walls[0]["points_m"], float) if len(walls) == 1 else np.zeros((0, 2))
    if len(pts) != 4 or len(case.get("water", [])) != 1:
        fail(f"{out}: a run of {case.get('case', {}).get('name', '?')}; this reads a dam break in one open tank "
             "(one wall of 4 points, one water box), as runs/dambreak_buchner.toml is")
    x_left, x_far, y_floor = pts[:, 0].min(), pts[:, 0].max(), pts[:, 1].min()
    rho0 = float(case["fluid"]["density_kg_m3"])
    g = abs(float(case["fluid"]["gravity_m_s2"][1]))
    m = rho0 * dx * dx  # the fluid particles' mass per m of width (a lattice of dx)
    tol = 0.25 * dx  # the first row of wall particles lies dx/2 behind each wall line
    rows = []
    for t, x, d in snapshots(out):
        kind, p, v = d["kind"], d["pressure"], d["velocity"]
        fluid = kind == FLUID
        wall = ~fluid
        left = wall & (np.abs(x[:, 0] - (x_left - dx / 2)) < tol) & (x[:, 1] > y_floor)
        far = wall & (np.abs(x[:, 0] - (x_far + dx / 2)) < tol) & (x[:, 1] > y_floor)
        floor = wall & (np.abs(x[:, 1] - (y_floor - dx / 2)) < tol) & (x[:, 0] > x_left) & (x[:, 0] < x_far)
        rows.append([t, m * v[fluid, 0].sum(), m * v[fluid, 1].sum(), dx * p[left].sum(), dx * p[far].sum(),
                     dx * p[floor].sum(), m * g * fluid.sum()])
    if len(rows) < 3:
        fail(f"{out}: {len(rows)} particle snapshots; this needs a run written every 0.01 s or so")
    box = case["water"][0]["box_m"]
    return np.array(rows), case["case"]["name"], rho0, g, float(box[3]) - float(box[2])


def window(series, t0, t1):
    t = series[:, 0]
    s = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if s.sum() < 3:
        fail(f"--window {t0} {t1}: fewer than 3 snapshots inside it (the run's snapshots reach {t[-1]:.3g} s)")
    return s


def main():
    p = ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="the run's output folder (particles.pvd, case.toml)")
    p.add_argument("--window", nargs=2, type=float, default=(0.5, 0.75), metavar=("T0_S", "T1_S"),
                   help="the time window in seconds (default 0.5 0.75: the VOF fields' written times)")
    p.add_argument("--vof", default="H60", choices=("H60", "H120"),
                   help="the VOF reference to compare with (default H60)")
    args = p.parse_args()
    out = run_folder(args.out, "case.toml", "summary.json", "particles.pvd")
    series, name, rho0, g, H = loads(out)
    t0, t1 = args.window
    s = window(series, t0, t1)
    t = series[s, 0]
    i0, i1 = np.flatnonzero(s)[[0, -1]]
    dMx, dMy = (float(series[i1, k] - series[i0, k]) for k in (1, 2))
    I_left, I_far, I_floor, I_weight = (impulse(series[:, 0], series[:, k], t[0], t[-1]) for k in (3, 4, 5, 6))
    print(f"{out}: snapshots at {t[0]:.3f} ... {t[-1]:.3f} s ({s.sum()})")
    print(f"  Mx {series[i0, 1]:.1f} -> {series[i1, 1]:.1f} N s/m (change {dMx:+.1f}); My {series[i0, 2]:.1f} -> "
          f"{series[i1, 2]:.1f} (change {dMy:+.1f})")
    print(f"  left wall, reading: {I_left:.1f} N s/m")
    print(f"  far wall, reading: {I_far:.1f} N s/m; implied by the momentum (left - change of Mx): {I_left - dMx:.1f}")
    print(f"  floor, reading less the weight: {I_floor - I_weight:+.1f} N s/m; change of My: {dMy:+.1f}")
    res = {"window_s": [t0, t1], "snapshots": int(s.sum()), "dMx_Ns_m": dMx, "dMy_Ns_m": dMy,
           "left_read_Ns_m": I_left, "far_read_Ns_m": I_far, "far_from_momentum_Ns_m": I_left - dMx,
           "floor_read_less_weight_Ns_m": I_floor - I_weight}
    mom, force = VOF / f"buchner_{args.vof}_momentum.csv", VOF / f"buchner_{args.vof}_wall_force.csv"
    if name == "dambreak_buchner" and mom.is_file() and force.is_file():
        m, f = read_csv(mom), read_csv(force)
        tf = f["T"] / math.sqrt(g / H)
        far = impulse(tf, f["F_far"] * rho0 * g * H * H, t0, t1)
        res["vof"] = {"tag": args.vof, "far_Ns_m": far,
                      "Mx_Ns_m": {f"{a:g}": float(b) for a, b in zip(m["t"], m["Mx"])}}
        res["Mx_Ns_m"] = {f"{tq:g}": float(np.interp(tq, series[:, 0], series[:, 1])) for tq in m["t"]
                          if tq <= series[-1, 0] + 1e-9}
        print(f"  VOF {args.vof}: far wall {res['vof']['far_Ns_m']:.1f} N s/m over the window; Mx at its written "
              "times: " + ", ".join(f"{k} s {v:.1f}" for k, v in res["vof"]["Mx_Ns_m"].items()))
        print("  this run's Mx at those times: " + ", ".join(f"{k} s {v:.1f}" for k, v in res["Mx_Ns_m"].items()))
    (out / "wall_momentum.json").write_text(json.dumps(res, indent=1) + "\n")
    print(f"written {out / 'wall_momentum.json'}")


if __name__ == "__main__":
    guarded(main)
