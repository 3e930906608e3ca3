"""Heinrich (1992) run: free-surface profiles at the snapshot times, gauge and run-up series, the
wedge's motion; wave-crest speed between the gauges.

    python postprocess/heinrich_plots.py OUTPUT_DIR

Writes heinrich_profiles.png, heinrich_series.png and heinrich.json into OUTPUT_DIR and prints
the crest arrival times and speed (leading crest: first maximum above 5 mm at each gauge).
"""
import json

import numpy as np

from common import ArgumentParser, guarded, pyplot, run_folder, snapshots
from isph_mpi.checks.analysis import first_crest_above as leading_crest
from isph_mpi.checks.analysis import read_series as read_csv


def main():
    p = ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="the output folder of a run of runs/heinrich1992*.toml")
    out = run_folder(p.parse_args().out, "gauges.csv", "slide.csv", "particles.pvd")
    names, g = read_csv(out / "gauges.csv")
    xs = [3.0, 4.0, 5.0]
    crests = [leading_crest(g[:, 0], g[:, k + 1]) for k in range(len(xs))]
    res = {"crests": {n: {"t_s": c[0], "eta_m": c[1]} for n, c in zip(names[1:], crests)}}
    ok = [(x, c[0]) for x, c in zip(xs, crests) if c[0] is not None]
    if len(ok) >= 2:
        speed = np.polyfit([c for _, c in ok], [x for x, _ in ok], 1)[0]
        res["crest_speed_m_s"] = float(speed)
        res["crest_speed_over_sqrt_gh"] = float(speed / np.sqrt(9.81 * 1.0))
        print(f"leading crest speed {speed:.3f} m/s = {speed / np.sqrt(9.81):.3f} sqrt(g h)")
    for n, c in zip(names[1:], crests):
        print(f"{n}: leading crest {c[1]} m at t = {c[0]} s")
    try:
        _, r = read_csv(out / "runup.csv")
        res["max_runup_m"] = float(np.nanmax(r[:, 1])) if np.isfinite(r[:, 1]).any() else None
        print(f"largest run-up {res['max_runup_m']} m")
    except FileNotFoundError:
        r = None
    (out / "heinrich.json").write_text(json.dumps(res, indent=1) + "\n")
    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(10, 4))
    for t, x, d in snapshots(out):
        if t < 0.49 or abs(t * 2 - round(t * 2)) > 1e-6:
            continue
        fl = d["kind"] == 0
        edges = np.arange(0.0, 7.0, 0.05)
        cols = [x[fl & (x[:, 0] >= a) & (x[:, 0] < a + 0.05), 1] for a in edges]
        top = [c.max() if len(c) else np.nan for c in cols]  # (max with initial=nan is always nan)
        ax.plot(edges + 0.025, top, label=f"t = {t:.1f} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("surface (m), top particle per 5 cm")
    ax.set_ylim(-0.3, 0.3)
    ax.legend(ncol=3)
    fig.tight_layout()
    fig.savefig(out / "heinrich_profiles.png", dpi=110)
    fig, axs = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, n in enumerate(names[1:]):
        axs[0].plot(g[:, 0], g[:, k + 1], label=n)
    axs[0].set_ylabel("eta (m)")
    axs[0].legend()
    if r is not None:
        axs[1].plot(r[:, 0], r[:, 1])
        axs[1].set_ylabel("run-up (m)")
    _, sl = read_csv(out / "slide.csv")
    axs[2].plot(sl[:, 0], sl[:, 2])
    axs[2].set_ylabel("wedge speed (m/s)")
    axs[2].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out / "heinrich_series.png", dpi=110)
    print(f"written {out / 'heinrich_profiles.png'}, {out / 'heinrich_series.png'}")


if __name__ == "__main__":
    guarded(main)
