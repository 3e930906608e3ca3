"""Dam-break surge front against Martin & Moyce (1952) and the MPS computation of Koshizuka & Oka (1996).

    python postprocess/dambreak_front.py OUTPUT_DIR [--png front.png]

Prints T = t sqrt(2g/a), Z = x_front/a (front = rightmost fluid particle + dx/2, measured from
the column's back face) with the reference values and relative errors, writes ``front.json``
(and a PNG with matplotlib) into the output folder. The column width a is the run's own (its
first water box in case.toml): a = 0.146 m for Koshizuka & Oka (runs/dambreak.toml), 1 m for the
peer codes' case (runs/dambreak_1x2m.toml). Both references are for a column twice as tall as it
is wide (Martin & Moyce's n^2 = 2), so a run of another shape is refused.
"""
import json
from pathlib import Path

import numpy as np

from common import DATA, ArgumentParser, fail, guarded, load_summary, pyplot, run_folder, snapshots

from isph_mpi.model.case import CaseError, load_case

G = 9.81


def column(out):
    """``(x0, a)``: the back face and the width of the run's water column (its first water box),
    after checking that the column is twice as tall as it is wide."""
    try:
        water = load_case(Path(out) / "case.toml").water  # the run's own copy, validated as a run reads it
    except CaseError as exc:
        fail(str(exc))
    if not water:
        fail(f"{out}/case.toml: no water box; give the output folder of a dam-break run")
    x0, x1, y0, y1 = water[0].box_m
    a, hgt = x1 - x0, y1 - y0
    if not abs(hgt / a - 2.0) < 1e-6:
        fail(f"{out}: the water column is {a:g} m wide and {hgt:g} m tall; the references (Martin & Moyce "
             "n^2 = 2, Koshizuka & Oka) are for a column twice as tall as it is wide")
    return x0, a


def main():
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir", help="the output folder of a dam-break run (runs/dambreak.toml or "
                                    "runs/dambreak_1x2m.toml)")
    ap.add_argument("--png", default=None, metavar="FILE",
                    help="the picture to write (default front.png in the output folder)")
    args = ap.parse_args()
    out = run_folder(args.out_dir, "summary.json", "particles.pvd", "case.toml")
    dx = load_summary(out)["spacing_m"]
    x0, A = column(out)
    ref = DATA / "dam_break_2d_3d_reference"
    mm = np.loadtxt(ref / "martin_moyce_1952_n2eq2_a2.25in.txt")
    mps = np.loadtxt(ref / "koshizuka_oka_1996_mps_computed.txt")
    rows = []
    for t, x, d in snapshots(args.out_dir):
        fl = d["kind"] == 0
        T = t * np.sqrt(2 * G / A)
        Z = (x[fl, 0].max() + 0.5 * dx - x0) / A
        r_mm = float(np.interp(T, mm[:, 0], mm[:, 1])) if mm[0, 0] <= T <= mm[-1, 0] else None
        r_mps = float(np.interp(T, mps[:, 0], mps[:, 1]))
        rows.append({"t": t, "T": T, "Z": Z, "front_m": Z * A + x0, "martin_moyce": r_mm, "mps": r_mps})
        e1 = f"{100 * (Z - r_mm) / r_mm:+6.1f} %" if r_mm else "      -"
        print(f"T = {T:5.3f}  Z = {Z:5.3f}  Martin&Moyce {r_mm or float('nan'):5.3f} ({e1})  "
              f"MPS {r_mps:5.3f} ({100 * (Z - r_mps) / r_mps:+6.1f} %)")
    Path(args.out_dir, "front.json").write_text(json.dumps(rows, indent=1) + "\n")
    png = args.png or str(Path(args.out_dir) / "front.png")
    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot([r["T"] for r in rows], [r["Z"] for r in rows], "k-", label="isph_mpi")
    ax.plot(mm[:, 0], mm[:, 1], "o", mfc="none", label="Martin & Moyce 1952")
    ax.plot(mps[:, 0], mps[:, 1], "s", mfc="none", label="Koshizuka & Oka 1996 (MPS)")
    ax.set_xlabel("t (2g/a)^1/2")
    ax.set_ylabel("x_front / a")
    ax.set_xlim(0, 3.5)
    ax.set_ylim(1, 4.5)
    ax.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"written {png}")


if __name__ == "__main__":
    guarded(main)
