"""``python -m isph_mpi validate [--quick | --full] [--out DIR] [--report FILE] [--ranks N] [--only ITEM ...
[--merge WHY]] [--render JSON]``

Runs the validation cases, post-processes each with its script in ``postprocess/``, and writes
one report: ``docs/validation.md`` (``--full``: ``docs/validation_full.md``; a summary, a table
per case with every figure beside its reference and its target, the PNGs copied into
``docs/validation/`` with a caption each) and its JSON record ``docs/validation.json`` (every
row, run and caption). The report is rendered from the record alone (:func:`render_report`), so
``--render docs/validation.json`` rewrites it without running anything. ``--only ITEM ... --merge
WHY`` runs those items again and puts them into the existing record (the others kept, the re-run
and its reason noted under the report's heading).

* ``--quick`` (default): coarse spacings, about 8 minutes on 2 cores, and the BP04 breaking
  wave at d/10 (``--only bp04``: 2-7 minutes);
* ``--full``: the spacings the README quotes (Heinrich 2 and 1 cm, Zhou & Teng 4 mm, the dam
  breaks at H/60, BP04 at d/40 and d/50), an hour or more.

Each case runs as ``mpirun -n RANKS python -m isph_mpi CASE --spacing DX --end-time T`` in its
own output folder under ``--out`` (default ``output/validation``). The dam-break pressure items
(Buchner, Lobovsky) run three samples of their case, the lattice as built and
``--realisation 1`` and ``2``, and score each probe figure on the mean of the three, showing
each sample beside it: their impact peaks are chaotic. A run that goes unstable is a
result, not an error: its row says where it stopped, and its partial series are still scored.
The targets are the ones the project holds itself to (the issues' "must show"), each band beside
its reference in one table, ``TARGETS``, which the report prints at its end; a figure with no
band is reported only. No case runs with the speed cap or the push-out (the cases in
``runs/`` have neither); the negative-pressure clamp is on where a case keeps the default (all
but Zhou & Teng), and every table counts the particle-steps it clamped, beside the counters of
what the other valves would hide (``wall_crossings``, fast particle-steps).

The measurements at other spacings and settings behind each case's targets are recorded per
case: docs/notes/validation_koshizuka_oka.md, docs/notes/validation_dambreak_1x2m.md,
docs/notes/validation_dambreak_pressure.md (Buchner, Lobovsky), docs/notes/validation_heinrich.md,
docs/notes/validation_zhou_teng.md and docs/notes/validation_bp04.md.

Exit status 0 when every target is met, 1 when a figure misses its target or an item could not
be run (the report is written either way), 2 for a bad option. This command starts ``mpirun``
itself, so it must not run under ``mpirun``.
"""
from __future__ import annotations

import datetime
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cmdline import OneLineParser
from .analysis import read_series
from ..io.output import read_snapshots
from ..physics.kinds import FLUID
from ..physics.neighbours import query_neighbour_lists
from ..model.case import load_case
from ..host import git_hash, machine

ROOT = Path(__file__).resolve().parents[2]  # the checkout: isph_mpi/checks/validate.py
POST = ROOT / "postprocess"
RUNS = ROOT / "runs"
G = 9.81


@dataclass
class Row:
    quantity: str
    model: str
    reference: str = ""
    target: str = ""
    ok: bool | None = None  # None: reported, no target
    key: str | None = None  # its TARGETS key (REACHED for the end time); None: reported, no target

    def as_dict(self):
        return {k: getattr(self, k) for k in ("quantity", "model", "reference", "target", "ok", "key")}


@dataclass
class Item:
    name: str
    title: str
    rows: list = field(default_factory=list)
    figures: list = field(default_factory=list)  # (PNG path, caption)
    runs: list = field(default_factory=list)  # (label, summary dict)
    label: str = ""  # the case's short name in the report's summary
    spacing: str = ""  # the spacing of its runs, as the summary shows it
    no_plot: str = ""  # why the item has no plot, if it has none


@dataclass(frozen=True)
class Target:
    """A figure's reference and the band it must stay in (``test`` None: reported only)."""

    reference: str
    band: str = ""
    test: object = None  # value -> bool
    per_row: bool = False  # each row shows the measured value it is compared with; reference names its source


def _within(ref, rel):
    return lambda v: abs(v - ref) <= rel * abs(ref)


def _near(ref, d):
    return lambda v: abs(v - ref) <= d


# PySPH 1.0b2 on the same case at dx = 2 cm (its dam_break_2d example: Wendland quintic, h = 1.3 dx,
# c0 = 10 sqrt(2 g H), alpha = 0.1, the fixed step 0.125 h/c0, as its adaptive step blew up at the
# impact), run on the development machine: the largest count of fluid particles faster than
# 8.9 m/s in the 0.05 s snapshots after the impact, when, and the fastest particle
PYSPH_2CM = "PySPH at dx = 2 cm: WCSPH 62 (t = 0.80 s), up to 11.6 m/s; EDAC 99 (0.80 s), up to 13.2 m/s"
VOF_DATA = ROOT / "postprocess" / "vof" / "data"


def vof_fast_reference(folder=VOF_DATA, t_s=0.80):
    """The VOF reference of the 1 m x 2 m jet, from the committed interFoam solutions
    (``postprocess/vof/data/column_1x2m_<N>cm_fast_water.csv``, made by postprocess/vof/run.sh):
    the area of the water faster than 2 sqrt(g H) at ``t_s`` in particles of the cell's size
    squared, and its fastest water, for each cell size there is."""
    parts = []
    for path in sorted(Path(folder).glob("column_1x2m_*cm_fast_water.csv"), reverse=True):
        cell = float(re.search(r"_(\d+(?:\.\d+)?)cm_", path.name).group(1)) / 100.0
        names, rows = read_series(path)
        row = dict(zip(names, rows[np.argmin(np.abs(rows[:, names.index("t_s")] - t_s))]))
        parts.append(f"the water of {row['fast_area_m2'] / cell ** 2:.0f} ({100 * cell:g} cm cells) "
                     f"at {row['t_s']:.2f} s, up to {row['max_fast_speed_m_s']:.1f} m/s")
    return "VOF (interFoam, postprocess/vof/data): " + ("; ".join(parts) if parts else "no data committed")


VOF_FAST = vof_fast_reference()

#: Every band the validation holds, beside its reference: the one table the items score against
#: and the report prints (the issues' "must show"; the README's figures come from the report).
TARGETS = {
    "run.volume": Target("0", "within +- 0.5 %", lambda v: abs(v) < 0.005),
    "run.wall_crossings": Target("0", "<= 1e-5", lambda v: v <= 1e-5),
    "still_tank.pressure_rms_pa": Target("0", "< 1 Pa (1 % of rho g dx/2)", lambda v: v < 1.0),
    "still_tank.speed_m_s": Target("0", "< 1e-3", lambda v: v < 1e-3),
    "still_tank.wall_pressure_rms": Target("0", "< 1 % of rho g H", lambda v: v < 0.01),
    "front_1x2m.front_m": Target("1.62-1.64 (DualSPHysics, PySPH SISPH, SPlisHSPlasH)", "1.63 +- 2 %",
                                 _within(1.63, 0.02)),
    "front_1x2m.fast_after_impact": Target(f"{PYSPH_2CM}; {VOF_FAST}", "<= 20", lambda n: n <= 20),
    "koshizuka_oka.front_vs_mps": Target("MPS 1996", "<= 10 %", lambda e: e <= 0.10),
    "koshizuka_oka.front_vs_martin_moyce": Target("peers run 16-18 % ahead of Martin & Moyce"),
    "buchner.p_02H_plateau": Target("0.687 (Buchner 2002)", "+- 10 %", _within(0.687, 0.10)),
    "buchner.p_02H_plateau_after_impact": Target("0.687 (Buchner 2002)", "reported", None),
    "buchner.p_02H_impact_time": Target("2.590 (the measured curve)", "+- 0.1", _near(2.59, 0.1)),
    "buchner.p_02H_second_peak": Target("0.880 at T = 5.83 (Buchner 2002)"),
    "lobovsky.p1_first_rise": Target("2.430 (Lobovsky et al. 2014)", "+- 0.05", _near(2.43, 0.05)),
    "lobovsky.p1_peak": Target("2.840 (Lobovsky et al. 2014)", "+- 25 %", _within(2.84, 0.25)),
    "lobovsky.p3_peak": Target("1.520 (Lobovsky et al. 2014)"),
    # the probes read as wall sensors (sensors.csv: the first row of wall particles over the
    # case's probes.patch_m, box-filtered over 0.01 in T where the row says so)
    "buchner.p_02H_sensor_first_max": Target("0.69 at T = 2.74 (the measured curve)", "+- 15 %", _within(0.69, 0.15)),
    "buchner.p_02H_sensor_mean_3_5": Target("0.55 (the measured curve)", "+- 15 %", _within(0.55, 0.15)),
    "buchner.p_02H_sensor_impact_time": Target("2.590 (the measured curve)", "+- 0.1", _near(2.59, 0.1)),
    "buchner.far_wall_impulse_momentum": Target("125.8 (interFoam at H/60, its far wall's pressure over "
                                                "0.5-0.75 s; postprocess/vof/data)"),
    "lobovsky.p1_sensor_peak": Target("2.840 (Lobovsky et al. 2014)", "+- 25 %", _within(2.84, 0.25)),
    "lobovsky.p1_sensor_impulse": Target("1.07 (the measured curve)", "0.9-1.5", lambda v: 0.9 <= v <= 1.5),
    "lobovsky.p1_sensor_first_rise": Target("2.430 (Lobovsky et al. 2014)", "+- 0.05", _near(2.43, 0.05)),
    "lobovsky.p3_sensor_peak": Target("1.520 (Lobovsky et al. 2014)"),
    "heinrich.stop_time_s": Target("about 1 (expected for the free wedge)", "0.9-1.1", lambda t: 0.9 <= t <= 1.1),
    "heinrich.crest_speed": Target("1 (long wave)", "+- 10 %", _within(1.0, 0.10)),
    "heinrich.convergence_rms_mm": Target("0", "< 5", lambda r: r < 5.0),
    "zhou_teng.rms_over_max": Target("the record", "<= 20 %", lambda r: r <= 0.20, per_row=True),
    "zhou_teng.g2_r2": Target("0.931 (the paper's best model)", ">= 0.93", lambda r: r >= 0.93),
    "bp04.profile_rms_over_H": Target("Synolakis (1987) profiles", "<= 15 %", lambda r: r <= 0.15),
    "bp04.max_runup_R_d": Target("0.547: the lab's points at H/d 0.29-0.31", "+- 10 %", _within(0.5465, 0.10),
                                 per_row=True),
    "bp04.runup_convergence": Target("0", "within 5 %", lambda r: abs(r) <= 0.05),
    "bp04.fast_share": Target("", "<= 0.1 %", lambda f: f <= 0.001),
    "zhou_teng.leading_wave": Target("the record", "+- 20 %, +- 0.1 s",
                                     lambda mt: abs(mt[0] - mt[2]) <= 0.2 * abs(mt[2]) and abs(mt[1] - mt[3]) <= 0.1,
                                     per_row=True),
}

#: the key of every run's "simulated time reached" row: a precondition of its figures, not a score
REACHED = "run.end_time"


@dataclass(frozen=True)
class OwnFigure:
    """A figure of a quick-spacing row as a run at the case's own spacing gave it: ``row`` is a
    part of the row's quantity that names it alone, ``met`` whether it is within the row's band
    (None: not known from the source)."""

    row: str
    spacing: str
    value: str
    met: bool | None


#: Figures at the cases' own spacings beside the ``--quick`` rows, from the full-spacing runs the
#: README reports (its Validation section at README_AT); a quick-spacing miss whose figure here
#: is met is marked in the report as the quick spacing's. The quick report carries them in its
#: JSON record; a ``--full`` report has its own figures and none of these.
README_AT = "3773977"
AT_OWN_SPACING = {
    "front_1x2m": (f"README.md at {README_AT}, Validation: the jet after the 1 m x 2 m impact (dx = 1 cm, 2 ranks)",
                   (OwnFigure("most fluid particles faster", "dx = 1 cm", "422 (t = 0.80 s; 414 on 1 rank)", False),)),
    "lobovsky": (f"README.md at {README_AT}, Validation: dam-break probes at other settings, Lobovsky at the "
                 "case's H/60 (one start); the sensor rows: docs/validation_full.md (H/60, three starts, 2 ranks)",
                 (OwnFigure("p1 first rise", "H/dx = 60", "2.42 (one start)", True),
                  OwnFigure("p1 impact peak", "H/dx = 60", "10.1 (a spike at T = 2.84; one start)", False),
                  OwnFigure("p1 as a sensor (the wall particles' pressure over the case's probes.patch_m, sampled "
                            "every probes.interval_s, box-filtered over 0.01 in T): impact peak", "H/dx = 60",
                            "2.828 (3.085, 3.123, 2.276); one start at CFL 0.1 / 0.2: 4.29 / 3.43", True),
                  OwnFigure("probes.interval_s): impulse", "H/dx = 60", "1.010 (0.967, 1.106, 0.957); one start at CFL 0.1 / 0.2: 0.980 / 1.047", True),
                  OwnFigure("probes.interval_s): first rise", "H/dx = 60", "2.480 (2.489, 2.478, 2.473)", True),
                  OwnFigure("fluid volume change", "H/dx = 60", "-1.1 %", False))),
    "buchner": (f"README.md at {README_AT}, Validation: dam-break probes at other settings, Buchner at H/60 "
                "(two starts); the sensor rows: docs/validation_full.md (H/60, three starts, 2 ranks) and "
                "docs/notes/wall_pressure_measurement.md (H/120, three starts, 1 rank)",
                (OwnFigure("p_02H first-impact plateau", "H/dx = 60", "0.17, 0.23 (two starts)", False),
                 OwnFigure("p_02H impact time", "H/dx = 60", "2.83, 2.75 (two starts)", False),
                 OwnFigure("p_02H plateau after the run's own impact", "H/dx = 60", "0.19 (one start)", None),
                 OwnFigure("box-filtered over 0.01 in T): first maximum", "H/dx = 60",
                           "0.375 (0.353, 0.412, 0.359); H/120 (1 rank): 0.440", False),
                 OwnFigure("probes.interval_s): time mean", "H/dx = 60", "0.449 (0.450, 0.451, 0.446); H/120 (1 rank): 0.498, within the band", False),
                 OwnFigure("probes.interval_s): impact time", "H/dx = 60", "2.800 (2.840, 2.750, 2.808); H/120 (1 rank): 2.760",
                           False))),
    "heinrich": (f"README.md at {README_AT}, Validation: Heinrich at 1 cm (53,725 fluid particles, to 3 s, "
                 "12 minutes on 2 cores)",
                 (OwnFigure("g3: RMS difference", "2 cm against 1 cm", "9.1", False),
                  OwnFigure("g4: RMS difference", "2 cm against 1 cm", "4.0", True),
                  OwnFigure("g5: RMS difference", "2 cm against 1 cm", "3.2", True),
                  OwnFigure("fluid volume change", "dx = 1 cm", "+0.10 % (4 drops)", True),
                  OwnFigure("wall crossings", "dx = 1 cm", "1.0e-05 (1,312), at the band's edge as printed", None))),
    "zhou_teng": (f"README.md at {README_AT}, Validation: Zhou & Teng Case A at its own spacing, dx = 4 mm "
                  "(54,142 fluid particles, 4.0 minutes on 2 cores), the paper's alignment, 0-2 s",
                  (OwnFigure("isph_mpi, g1: RMS", "dx = 4 mm", "27 %", False),
                   OwnFigure("isph_mpi, g1: R^2", "dx = 4 mm", "0.41", None),
                   OwnFigure("isph_mpi, g1: leading trough", "dx = 4 mm", "17 % too deep (its time not in the source)",
                             None),
                   OwnFigure("isph_mpi, g1: leading crest", "dx = 4 mm", "26 % low", False),
                   OwnFigure("isph_mpi, g2: RMS", "dx = 4 mm", "11 %", True),
                   OwnFigure("isph_mpi, g2: R^2", "dx = 4 mm", "0.935", True),
                   OwnFigure("isph_mpi, g2: leading trough", "dx = 4 mm", "-13 % (its time not in the source)", None),
                   OwnFigure("isph_mpi, g2: leading crest", "dx = 4 mm", "+3 % (its time not in the source)", None),
                   OwnFigure("fluid volume change", "dx = 4 mm", "+0.12 %", True),
                   OwnFigure("wall crossings", "dx = 4 mm", "4.6e-05 (3,045)", False))),
    "bp04": (f"README.md at {README_AT}, Validation: the BP04 table, column d/50 (77,819 fluid particles, "
             "2,980 s on 2 cores)",
             (OwnFigure("profile t/T = 15", "dx = d/50", "13.4 %", True),
              OwnFigure("profile t/T = 20", "dx = d/50", "12.1 %", True),
              OwnFigure("profile t/T = 25", "dx = d/50", "6.6 %", True),
              OwnFigure("profile t/T = 30", "dx = d/50", "5.2 %", True),
              OwnFigure("largest run-up", "dx = d/50", "0.537 (43.4)", True),
              OwnFigure("crest height at the toe", "dx = d/50", "1.028", None),
              OwnFigure("crest time at the toe", "dx = d/50", "+0.11", None),
              OwnFigure("wave shape at the toe", "dx = d/50", "3.3 %", None),
              OwnFigure("most fluid faster", "dx = d/50", "0", True),
              OwnFigure("fluid volume change", "dx = d/50", "+0.25 %", True),
              OwnFigure("wall crossings", "dx = d/50", "1.8e-07", True))),
}


def scored(key, quantity, value, shown, reference=None):
    """A row scored against ``TARGETS[key]``; a missing or non-finite value misses its band."""
    t = TARGETS[key]
    ok = None
    if t.test is not None:
        finite = value is not None and all(math.isfinite(x) for x in np.atleast_1d(np.asarray(value, float)))
        ok = bool(finite and t.test(value))
    return Row(quantity, shown, t.reference if reference is None else reference, t.band, ok, key)


class Validation:
    def __init__(self, out, ranks, mode, log):
        self.out, self.ranks, self.mode, self.log = out, ranks, mode, log
        self.mpirun = shutil.which("mpirun.mpich") or shutil.which("mpirun")

    def run(self, case, label, spacing, end_s, extra=()):
        """One case run (or its earlier output when --reuse finds it complete); its summary."""
        folder = self.out / label
        cmd = [self.mpirun, "-n", str(self.ranks), sys.executable, "-m", "isph_mpi", str(case), "--out", str(folder),
               "--force", "--quiet", "--spacing", f"{spacing:.6g}", "--end-time", f"{end_s:.6g}", *extra]
        t0 = time.time()
        self.log(f"[validate] {label}: {' '.join(cmd[3:])}")
        env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        summary = {}
        if (folder / "summary.json").is_file():
            summary = json.loads((folder / "summary.json").read_text())
        if proc.returncode not in (0, 3) or not summary:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise RuntimeError(f"{label}: exit {proc.returncode}: {tail[0]}")
        self.log(f"[validate] {label}: {summary['status']} at t = {summary['t_end']:.4g} s "
                 f"in {time.time() - t0:.0f} s")
        return folder, summary

    def post(self, script, *args):
        cmd = [sys.executable, str(POST / script), *map(str, args)]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
            raise RuntimeError(f"{script}: exit {proc.returncode}: {tail[0]}")
        return proc.stdout


# --- helpers for rows -------------------------------------------------------------------------
def _num(v, fmt="{:.3g}"):
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def health_rows(summary, end_s):
    """Rows every run gets: how far it got, volume, crossings, fast and clamped particle-steps."""
    steps = max(summary.get("fluid_particle_steps", 0), 1)
    cross = summary["wall_crossings"] / steps
    vol = summary["fluid_volume_relative_change"]
    reached = summary["status"] == "completed" and summary["t_end"] >= end_s * (1 - 1e-5)
    why = summary.get("failure") or {}
    why = why.get("message", str(why)).split(" at step")[0] if isinstance(why, dict) else str(why)
    rows = [
        Row("simulated time reached (s)", f"{summary['t_end']:.4g}" + ("" if reached else f" (stopped: {why})"), "",
            f"{end_s:.4g}", reached, REACHED),
        scored("run.volume", "fluid volume change", vol,
               f"{100 * vol:+.2f} %" + (f" ({summary['spray_particles']} drops)" if summary.get("spray_particles")
                                          else "")),
        scored("run.wall_crossings", "wall crossings per fluid particle-step", cross,
               f"{cross:.1e} ({summary['wall_crossings']})"),
        Row(f"fluid particle-steps faster than {summary['fast_speed_m_s']:.2f} m/s",
            f"{summary['fast_particle_steps']}", "", ""),
        Row("negative pressures clamped (particle-steps)", f"{summary['negative_pressure_clamped_particle_steps']}",
            "", ""),
    ]
    if summary.get("collision_particle_steps"):
        rows.append(Row("particle-steps changed by the collision model (solver.collision_distance)",
                        str(summary["collision_particle_steps"]), "", ""))
        if "collision_energy_removed_J_per_m" in summary:
            rows.append(Row("kinetic energy the collision model removed (J per m of width)",
                            f"{summary['collision_energy_removed_J_per_m']:.4g}", "", ""))
    if summary.get("no_penetration_particle_steps"):
        rows.append(Row("particle-steps changed by the kinematic wall condition (solver.wall_no_penetration)",
                        str(summary["no_penetration_particle_steps"]), "", ""))
    for key, name in (("speed_limited_particle_steps", "speed-limited particle-steps (safety valve)"),
                      ("pushed_out_of_walls_and_slides", "particles pushed out of walls (safety valve)")):
        if summary.get(key):
            rows.append(Row(name, str(summary[key]), "0", "0", False))
    return rows




# --- the cases --------------------------------------------------------------------------------
def still_tank(v: Validation):
    it = Item("still_tank", "Still tank: 1 m of water at rest for 2 s (runs/hydrostatic.toml)")
    dx = 0.02
    folder, s = v.run(RUNS / "hydrostatic.toml", "hydrostatic", dx, 2.0)
    t, x, d = list(read_snapshots(folder))[-1]
    fl = d["kind"] == FLUID
    err = d["pressure"][fl] - 1000.0 * G * (1.0 - x[fl, 1])
    rms = float(np.sqrt(np.mean(err ** 2)))
    umax = float(np.hypot(*d["velocity"][fl, :2].T).max())
    # the boundary particles below the water with fluid within 2h (the deepest wall layer has none)
    xb, xf = np.ascontiguousarray(x[~fl, :2]), np.ascontiguousarray(x[fl, :2])
    h = load_case(folder / "case.toml").h_factor * dx
    ptr, _ = query_neighbour_lists(xb, xf, len(xf), 2.0 * h)
    wet = (np.diff(ptr) > 0) & (xb[:, 1] < 1.0)
    wall_err = (d["pressure"][~fl] - 1000.0 * G * (1.0 - xb[:, 1]))[wet] / (1000.0 * G * 1.0)
    wall_rms = float(np.sqrt(np.mean(wall_err ** 2)))
    it.rows += [scored("still_tank.pressure_rms_pa", f"RMS of p - rho g (H - y) at t = {t:g} s (Pa)", rms,
                       f"{rms:.2f}"),
                scored("still_tank.speed_m_s", "largest speed at the end (m/s)", umax, f"{umax:.1e}"),
                scored("still_tank.wall_pressure_rms", f"boundary particles below the water with fluid within 2h "
                       f"({int(wet.sum())}): RMS of p - rho g (H - y) at t = {t:g} s, of rho g H", wall_rms,
                       f"{100 * wall_rms:.2f} %")]
    it.rows += health_rows(s, 2.0)
    it.runs.append((f"dx = {dx:g} m", s))
    it.label, it.spacing = "Still tank", f"dx = {100 * dx:g} cm"
    it.no_plot = "the record holds the end state's pressure error and speed, not a series to plot."
    return it




def front_1x2m(v: Validation):
    it = Item("front_1x2m", "Dam break, 1 m x 2 m column in a 4 m tank (runs/dambreak_1x2m.toml): the surge "
              "front, then the far-wall impact at 0.65 s")
    dx = 0.02 if v.mode == "quick" else 0.01
    end = 1.0
    folder, s = v.run(RUNS / "dambreak_1x2m.toml", "dambreak_1x2m", dx, end)
    front, n_fast, t_fast, u_max = None, 0, None, 0.0
    ritter = 2.0 * math.sqrt(G * 2.0)
    for t, x, d in read_snapshots(folder):
        fl = d["kind"] == FLUID
        if abs(t - 0.25) < 1e-6:
            front = float(x[fl, 0].max() + 0.5 * dx)
        if t > 0.65 + 1e-9:
            speed = np.hypot(*d["velocity"][fl, :2].T)
            u_max = max(u_max, float(speed.max()))
            if int(np.sum(speed > ritter)) > n_fast or t_fast is None:
                n_fast, t_fast = int(np.sum(speed > ritter)), t
    it.rows.append(scored("front_1x2m.front_m", "front at t = 0.25 s (m)", front, _num(front, "{:.3f}")))
    it.rows.append(scored("front_1x2m.fast_after_impact", f"most fluid particles faster than 2 sqrt(g H) = "
                          f"{ritter:.2f} m/s in a snapshot after the impact (0.65 s)", n_fast,
                          f"{n_fast} (t = {_num(t_fast, '{:.2f}')} s), up to {u_max:.1f} m/s"))
    it.rows += health_rows(s, end)
    it.runs.append((f"dx = {dx:g} m", s))
    it.label, it.spacing = "Dam break 1 m x 2 m", f"dx = {100 * dx:g} cm"
    it.no_plot = ("the record holds the front at 0.25 s and the largest count of fast particles, not their "
                  "series; the snapshots stay in the run's folder.")
    return it


def koshizuka_oka(v: Validation):
    it = Item("koshizuka_oka", "Dam break through the far-wall impact: Koshizuka & Oka (runs/dambreak.toml)")
    a = 0.146
    dx = a / 20 if v.mode == "quick" else a / 40
    folder, s = v.run(RUNS / "dambreak.toml", "dambreak", dx, 1.5)
    v.post("dambreak_front.py", folder)
    rows = json.loads((folder / "front.json").read_text())
    errs = [abs(r["Z"] - r["mps"]) / r["mps"] for r in rows if r["T"] <= 2.5]
    mm = [(r["Z"] - r["martin_moyce"]) / r["martin_moyce"] for r in rows if r["martin_moyce"] and r["T"] <= 2.5]
    it.rows += [scored("koshizuka_oka.front_vs_mps", "front x/a, largest error against Koshizuka & Oka's MPS, "
                       "T <= 2.5", max(errs), f"{100 * max(errs):.1f} %"),
                scored("koshizuka_oka.front_vs_martin_moyce", "front x/a against Martin & Moyce, T <= 2.5 (mean)",
                       float(np.mean(mm)), f"{100 * np.mean(mm):+.1f} %")]
    it.rows += health_rows(s, 1.5)
    it.runs.append((f"dx = a/{a / dx:.0f}", s))
    it.label, it.spacing = "Koshizuka & Oka dam break", f"dx = a/{a / dx:.0f}"
    it.figures.append((folder / "front.png", f"The surge front x/a against t (2g/a)^1/2 at {it.spacing} (line), "
                       "beside Martin & Moyce's (1952) measurements (circles) and Koshizuka & Oka's (1996) MPS "
                       "computation (squares); the rows score the front for T <= 2.5."))
    return it


#: how the sensor rows read the wall (the case's ``probes.patch_m`` and ``probes.interval_s``)
SENSOR = "the wall particles' pressure over the case's probes.patch_m, sampled every probes.interval_s"

#: samples of each dam-break pressure run: the lattice as built and REALISATIONS - 1 runs from
#: it displaced by 1e-6 dx (``--realisation``; the impact peaks are chaotic)
REALISATIONS = 3


def _momentum_rows(v, name, folder):
    """The Buchner far wall's load as the water's momentum gives it over the first impact,
    0.5-0.75 s (``postprocess/wall_momentum.py`` on the unperturbed sample's snapshots: the left
    wall's read impulse, a smooth load, less the change of Mx), beside interFoam's. The wall
    particles' own reading of the same impulse needs snapshots every 0.01 s (the far wall's load
    swings between snapshots), so it is in docs/notes/wall_pressure_measurement.md, not here."""
    v.post("wall_momentum.py", folder)
    m = json.loads((folder / "wall_momentum.json").read_text())
    every = f"snapshots every {(m['window_s'][1] - m['window_s'][0]) / (m['snapshots'] - 1):.2g} s"
    return [scored(f"{name}.far_wall_impulse_momentum", "far wall's impulse over 0.5 <= t <= 0.75 s that the water's "
                   "momentum implies (the left wall's read impulse less the change of Mx), N s per m; the unperturbed "
                   f"sample, {every}", m["far_from_momentum_Ns_m"], f"{m['far_from_momentum_Ns_m']:.1f}")]


def _pressure_item(v, name, title, case, H, quick_div, measures, label, probes, measured, extra_rows=None):
    """A dam-break probe item: each measure is the mean over :data:`REALISATIONS` samples of the
    run, scored on that mean, with every sample shown; the health rows and the plot are those
    of the unperturbed sample."""
    it = Item(name, title, label=label)
    dx = H / (quick_div if v.mode == "quick" else 60)
    end = 8.0 * math.sqrt(H / G)
    results, first = [], None
    for k in range(REALISATIONS):
        run_label = name if k == 0 else f"{name}_r{k}"
        folder, s = v.run(RUNS / case, run_label, dx, end, extra=("--realisation", str(k)) if k else ())
        v.post("dambreak_pressure.py", folder)
        results.append(json.loads((folder / "pressure.json").read_text()))
        it.runs.append((f"H/dx = {H / dx:.0f}" + (f", realisation {k}" if k else ""), s))
        first = first or (folder, s)
    for probe, key, what, *source in measures:
        # source: "probes" (the point probes, pressure.csv) unless the measure names the sensor
        # series ("sensors", "sensors_filtered": sensors.csv as written or box-filtered)
        source = source[0] if source else "probes"
        samples = [r[source][probe][key]["model"] for r in results]
        values = [e[0] if isinstance(e, list) else e for e in samples]
        mean = float(np.mean(values))
        shown = ", ".join(_num(x, "{:.3f}") + (f" at T = {e[1]:.2f}" if isinstance(e, list) else "")
                          for x, e in zip(values, samples))
        tag = "" if source == "probes" else "_sensor"
        it.rows.append(scored(f"{name}.{probe}{tag}_{key}", f"{probe} {what}: mean of {len(values)} samples",
                              mean, f"{_num(mean, '{:.3f}')} ({shown})"))
    if extra_rows is not None:
        it.rows += extra_rows(v, name, first[0])
    it.rows += health_rows(first[1], end)
    it.spacing = f"H/dx = {H / dx:.0f}, {REALISATIONS} samples"
    it.figures.append((first[0] / "pressure.png", f"Wall pressure p/(rho g H) against t (g/H)^1/2 at {probes}, "
                       f"H/dx = {H / dx:.0f}, the unperturbed sample (line), beside the measured curve "
                       f"(circles, {measured}); the rows score the mean of the "
                       f"{REALISATIONS} samples."))
    return it


def buchner(v: Validation):
    return _pressure_item(v, "buchner", "Dam-break wall pressure: Buchner (2002), probe at 0.2 H "
                          "(runs/dambreak_buchner.toml), P = p/(rho g H), T = t (g/H)^1/2",
                          "dambreak_buchner.toml", 0.6, 30,
                          [("p_02H", "plateau", "first-impact plateau, mean over 2.70 <= T <= 2.85"),
                           ("p_02H", "impact_time", "impact time (P first above 0.35), T"),
                           ("p_02H", "second_peak", "second peak, 5 <= T <= 7"),
                           ("p_02H", "plateau_after_impact",
                            "plateau after the run's own impact, mean over 0.11-0.26 after it"),
                           ("p_02H", "first_max", f"as a sensor ({SENSOR}, box-filtered over 0.01 in T): first "
                            "maximum, 2.5 <= T <= 3.2", "sensors_filtered"),
                           ("p_02H", "mean_3_5", f"as a sensor ({SENSOR}): time mean, 3 <= T <= 5", "sensors"),
                           ("p_02H", "impact_time", f"as a sensor ({SENSOR}): impact time (P first above 0.35), T",
                            "sensors")],
                          "Buchner dam break", "the probe 0.2 H above the floor", "Buchner 2002", _momentum_rows)


def lobovsky(v: Validation):
    return _pressure_item(v, "lobovsky", "Dam-break wall pressure: Lobovsky et al. (2014), sensors p1 (z = 3 mm) "
                          "and p3 (30 mm) (runs/dambreak_lobovsky.toml)", "dambreak_lobovsky.toml", 0.3, 30,
                          [("p1", "first_rise", "first rise (P first above 0.5), T"),
                           ("p1", "peak", "impact peak, 2.3 <= T <= 3.2"),
                           ("p3", "peak", "impact peak, 2.3 <= T <= 3.2"),
                           ("p1", "peak", f"as a sensor ({SENSOR}, box-filtered over 0.01 in T): impact peak, "
                            "2.3 <= T <= 3.2", "sensors_filtered"),
                           ("p1", "impulse", f"as a sensor ({SENSOR}): impulse, the integral of P over "
                            "2.3 <= T <= 3.2", "sensors"),
                           ("p1", "first_rise", f"as a sensor ({SENSOR}): first rise (P first above 0.5), T",
                            "sensors"),
                           ("p3", "peak", f"as a sensor ({SENSOR}, box-filtered over 0.01 in T): impact peak, "
                            "2.3 <= T <= 3.2", "sensors_filtered")],
                          "Lobovsky dam break", "the sensors p1, p3 and p4 (z = 3, 30 and 80 mm)",
                          "Lobovsky et al. 2014")


def heinrich(v: Validation):
    it = Item("heinrich", "Heinrich (1992) free wedge: gauges at x = 3, 4, 5 m, run-up, convergence "
              "(runs/heinrich1992.toml)")
    spacings = (0.04, 0.02) if v.mode == "quick" else (0.02, 0.01)
    folders = []
    for dx in spacings:
        folder, s = v.run(RUNS / "heinrich1992.toml", f"heinrich_{100 * dx:g}cm", dx, 3.0)
        folders.append(folder)
        it.runs.append((f"dx = {100 * dx:g} cm", s))
    fine, s = folders[-1], it.runs[-1][1]
    v.post("heinrich_plots.py", fine)
    res = json.loads((fine / "heinrich.json").read_text())
    sl = s["slides"][0]
    it.rows.append(scored("heinrich.stop_time_s", "wedge stop time (s)", sl["stop_time_s"],
                          _num(sl["stop_time_s"], "{:.3f}")))
    it.rows.append(Row("wedge peak speed (m/s)", f"{sl['peak_speed_m_s']:.3f}", "", ""))
    for g, c in res["crests"].items():
        it.rows.append(Row(f"leading crest at {g.removesuffix('_eta_m')} (cm, s)",
                           f"{_num(100 * c['eta_m'] if c['eta_m'] is not None else None, '{:.2f}')} at "
                           f"{_num(c['t_s'], '{:.2f}')}", "", ""))
    sp = res.get("crest_speed_over_sqrt_gh")
    it.rows.append(scored("heinrich.crest_speed", "leading-crest speed / sqrt(g h), x = 3 to 5 m", sp,
                          _num(sp, "{:.3f}")))
    it.rows.append(Row("largest run-up on the 15 deg beach (m)", _num(res.get("max_runup_m"), "{:.3f}"), "", ""))
    conv = fine / "convergence.json"
    v.post("convergence.py", *folders, "--t-end", "3.0", "--json", conv)
    pair = json.loads(conv.read_text())["pairs"][-1]
    for g, c in pair["gauges"].items():
        r = c["rms_difference_m"]
        it.rows.append(scored("heinrich.convergence_rms_mm", f"{g}: RMS difference {100 * spacings[0]:g} cm against "
                              f"{100 * spacings[1]:g} cm (mm), 0-3 s", 1000 * r, f"{1000 * r:.1f}"))
    it.rows += health_rows(s, 3.0)
    coarse_cm, fine_cm = (f"{100 * dx:g} cm" for dx in spacings)
    it.label, it.spacing = "Heinrich free wedge", f"dx = {coarse_cm} and {fine_cm}"
    no_data = "No measured series of this case is in the repository; its references are the wedge's stop and " \
              "the long-wave speed (rows above)."
    it.figures += [(fine / "heinrich_series.png", f"At dx = {fine_cm}, against t: the surface elevation at the "
                    "gauges x = 3, 4 and 5 m (top), the run-up on the 15 deg beach (middle) and the wedge's speed "
                    f"(bottom). {no_data}"),
                   (fine / "heinrich_profiles.png", f"The free surface (the top particle per 5 cm) at the snapshot "
                    f"times, dx = {fine_cm}. {no_data}"),
                   (fine / "convergence.png", f"The gauge series at x = 3, 4 and 5 m at dx = {coarse_cm} and "
                    f"{fine_cm}, 0-3 s: the convergence rows above (RMS difference, target < 5 mm).")]
    return it


def zhou_teng(v: Validation):
    it = Item("zhou_teng", "Zhou & Teng (2010) Case A, NTHMP BP11: gauges g1, g2 against the record at file "
              "time + 0.064 s, the paper's alignment (runs/zhou_teng_2010_case_a.toml)")
    dx = 0.007 if v.mode == "quick" else 0.004  # 0.007: the coarsest the 19 mm slide allows
    folder, s = v.run(RUNS / "zhou_teng_2010_case_a.toml", "zhou_teng", dx, 2.0)
    ref = v.out / "zhou_teng_potential_flow"
    proc = subprocess.run([sys.executable, "-m", "isph_mpi.potential_flow", str(RUNS / "zhou_teng_2010_case_a.toml"),
                           "--out", str(ref)], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"potential_flow: exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
    v.post("bp11_compare.py", folder, "--reference", ref)
    res = json.loads((folder / "bp11.json").read_text())
    for who, block in (("isph_mpi", res["gauges"]), ("linear potential flow", res["reference"]["gauges"])):
        for g, c in block.items():
            ours = who == "isph_mpi"  # the potential flow is reported beside, not scored
            rms_row = scored("zhou_teng.rms_over_max", f"{who}, {g}: RMS / largest measured abs(eta), 0-2 s",
                             c["rms_over_max"], f"{100 * c['rms_over_max']:.0f} %",
                             reference=f"largest abs(eta) = {c['max_abs_measured']:.2f} mm")
            it.rows.append(rms_row if ours else Row(rms_row.quantity, rms_row.model, rms_row.reference))
            if ours and g == "g2":  # the paper scores g2 by R^2 (Table 3)
                it.rows.append(scored("zhou_teng.g2_r2", f"{who}, {g}: R^2, 0-2 s", c["r2"], f"{c['r2']:.3f}"))
            else:
                it.rows.append(Row(f"{who}, {g}: R^2, 0-2 s", f"{c['r2']:.3f}",
                                   TARGETS["zhou_teng.g2_r2"].reference if g == "g2" else ""))
            for lead in ("leading_trough", "leading_crest"):
                w = c[lead]
                if not w or w.get("model") is None:
                    continue
                (tm, m), (te, e) = w["model"], w["measured"]  # (t, eta)
                label = f"{who}, {g}: {lead.replace('_', ' ')} (mm at s)"
                if who == "isph_mpi":
                    it.rows.append(scored("zhou_teng.leading_wave", label, (m, tm, e, te), f"{m:.2f} at {tm:.2f}",
                                          reference=f"{e:.2f} at {te:.2f}"))
                else:
                    it.rows.append(Row(label, f"{m:.2f} at {tm:.2f}", f"{e:.2f} at {te:.2f}"))
    it.rows += health_rows(s, 2.0)
    it.runs.append((f"dx = {1000 * dx:g} mm", s))
    it.label, it.spacing = "Zhou & Teng Case A", f"dx = {1000 * dx:g} mm"
    it.figures.append((folder / "bp11_gauges.png", f"The surface elevation at g1 (top) and g2 (middle) at "
                       f"{it.spacing} (line) against the record at file time + 0.064 s (dots, Zhou & Teng 2010, "
                       "NTHMP BP11) and the linear potential flow from the same inputs (dashed); bottom, the "
                       "slide's displacement as prescribed against the measured."))
    return it


def bp04(v: Validation):
    """Synolakis (1987), NTHMP BP04: profiles at t/T = 15-30, the largest run-up, the wave at the
    toe; --quick at d/10, --full at d/40 and d/50 with the run-up's convergence (about 15 and
    40 minutes on 2 cores; at the case's d/20 the run-up is still 21 % short, README)."""
    it = Item("bp04", "Breaking solitary wave on a 1:19.85 beach, H/d = 0.3: Synolakis (1987), NTHMP BP04 "
              "(runs/synolakis_bp04_breaking.toml)")
    d = 0.15
    end = 45 * math.sqrt(d / G)
    divs = (10,) if v.mode == "quick" else (40, 50)
    results = []
    for div in divs:
        folder, s = v.run(RUNS / "synolakis_bp04_breaking.toml", f"bp04_d{div}", d / div, end)
        v.post("bp04_compare.py", folder)
        results.append((div, json.loads((folder / "bp04.json").read_text()), folder))
        it.runs.append((f"dx = d/{div}", s))
    div, res, folder = results[-1]
    for tt, p in res["profiles"].items():
        rms_h = p.get("rms_over_H")
        it.rows.append(scored("bp04.profile_rms_over_H", f"d/{div}: profile t/T = {tt}, RMS of eta / H over x/d = "
                              + (f"{p['x_range_d'][0]:.1f} to {p['x_range_d'][1]:.1f}" if rms_h is not None else "-"),
                              rms_h, _num(None if rms_h is None else 100 * rms_h, "{:.1f} %")))
    for dv, r, _ in results:
        ru = r["runup"]
        pts = ", ".join(f"{p['R_d']:.3f} (H/d {p['H_d']:.3f})" for p in ru["lab_points"])
        it.rows.append(scored("bp04.max_runup_R_d", f"d/{dv}: largest run-up R/d (at t/T)", ru["max_R_d"],
                              f"{ru['max_R_d']:.3f} ({ru['t_of_max_over_T']:.1f})",
                              reference=f"{ru['lab_R_d']:.3f}: mean of {pts}"))
    if len(results) > 1:
        a, b = results[0][1]["runup"]["max_R_d"], results[1][1]["runup"]["max_R_d"]
        it.rows.append(scored("bp04.runup_convergence", f"run-up R/d, d/{results[0][0]} against d/{results[1][0]}",
                              a / b - 1, f"{100 * (a / b - 1):+.1f} %"))
    toe = res["toe"]
    if "missing" not in toe:
        it.rows += [Row(f"d/{div}: crest height at the toe x = X0 / H", f"{toe['crest_height_over_H']:.3f}",
                        "1 (solitary wave)", ""),
                    Row(f"d/{div}: crest time at the toe - theory (T)", f"{toe['crest_time_error_over_T']:+.2f}",
                        f"{toe['theory_crest_time_s']:.3f} s, {toe.get('theory', 'c = sqrt(g (d + H))')}", ""),
                    Row(f"d/{div}: wave shape at the toe, RMS / H", f"{100 * toe['shape_rms_over_H']:.1f} %", "0", "")]
    h = res["health"]
    it.rows.append(scored("bp04.fast_share", f"d/{div}: most fluid faster than 2 sqrt(g (d + H)) = "
                          f"{h['fast_speed_m_s']:.2f} m/s in a snapshot", h["largest_fast_share_in_a_snapshot"],
                          f"{100 * h['largest_fast_share_in_a_snapshot']:.3f} % (t = {h['at_t_s']:.2f} s)"))
    it.rows += health_rows(it.runs[-1][1], end)
    it.label, it.spacing = "Synolakis BP04", "dx = " + " and ".join(f"d/{dv}" for dv in divs)
    it.figures.append((folder / "bp04.png", f"At dx = d/{div}: the surface at t/T = 15, 20, 25 and 30 (line: the "
                       "indicator's surface; thin: the highest particle + dx/2) against Synolakis's (1987) "
                       "profiles (dots); the wave at the toe against the solitary wave (dashed); the run-up R/d "
                       f"against the laboratory's {res['runup']['lab_R_d']:.3f} (dashed, band +- 10 %)."))
    return it


ITEMS = {"still_tank": still_tank, "front_1x2m": front_1x2m, "koshizuka_oka": koshizuka_oka, "buchner": buchner,
         "lobovsky": lobovsky, "heinrich": heinrich, "zhou_teng": zhou_teng, "bp04": bp04}


# --- the report -------------------------------------------------------------------------------
def _machine():
    m = machine()
    return f"{m['cores']} cores, {m['cpu_model']}"


def targets_record():
    """``TARGETS`` as the JSON record holds it: key -> reference and band."""
    return {k: {"reference": t.reference, "band": t.band} for k, t in TARGETS.items()}


def own_spacing_record(name):
    """The :data:`AT_OWN_SPACING` entry of an item as the quick record holds it (None: it has none)."""
    if name not in AT_OWN_SPACING:
        return None
    source, figures = AT_OWN_SPACING[name]
    return {"source": source, "figures": [{"row": f.row, "spacing": f.spacing, "value": f.value, "met": f.met}
                                          for f in figures]}


def _entries(items, report, mode):
    """The record's entry of each item (its title, runs, rows and figures), its PNGs copied
    beside ``report``."""
    fig_dir = report.parent / report.stem
    fig_dir.mkdir(parents=True, exist_ok=True)
    entries = {}
    for it in items:
        figures = []
        for png, caption in it.figures:
            if Path(png).is_file():
                dest = fig_dir / f"{it.name}_{Path(png).name}"
                shutil.copyfile(png, dest)
                figures.append({"file": f"{fig_dir.name}/{dest.name}", "caption": caption})
        no_plot = it.no_plot or ("" if figures else "the post-processing wrote no PNG (matplotlib missing?).")
        entry = {"title": it.title, "label": it.label or it.name, "spacing": it.spacing,
                 "runs": [{"label": label, **{k: s[k] for k in ("n_fluid", "n_boundary", "steps", "wall_seconds")}}
                          for label, s in it.runs],
                 "rows": [r.as_dict() for r in it.rows], "figures": figures, "no_plot": no_plot}
        if mode == "quick" and own_spacing_record(it.name):
            entry["at_own_spacing"] = own_spacing_record(it.name)
        entries[it.name] = entry
    return entries


def _write(record, report):
    report.with_suffix(".json").write_text(json.dumps(record, indent=1) + "\n")
    report.write_text(render_report(record))


def write_report(items, failures, report, mode, ranks, wall, git=None):
    """Copy each item's PNGs beside ``report``, write the JSON record (``report`` with ``.json``)
    and the report rendered from that record alone (:func:`render_report`)."""
    from .. import __version__

    record = {"format": RECORD_FORMAT, "mode": mode, "ranks": ranks, "machine": _machine(), "git": git or git_hash(),
              "date": datetime.date.today().isoformat(), "version": __version__, "wall_seconds": wall,
              "items": _entries(items, report, mode)}
    record["failures"] = dict(failures)
    record["targets"] = targets_record()
    _write(record, report)


def merge_record(record, entries, failures, wall, git, why):
    """``record`` (a report's JSON record) with the items of ``entries`` put in place of its own
    (new ones appended), the failures of the re-run items replaced, the targets as the code holds
    them now, and the re-run noted in ``reruns`` (its items, code, date, minutes and reason), which
    the report prints under its heading."""
    out = dict(record, items=dict(record["items"]), failures=dict(record.get("failures", {})))
    for name, entry in entries.items():
        out["items"][name] = entry
    for name in entries.keys() | dict(failures).keys():
        out["failures"].pop(name, None)
    out["failures"].update(dict(failures))
    out["targets"] = targets_record()
    names = list(entries) + [n for n, _ in failures if n not in entries]
    out["reruns"] = list(record.get("reruns", [])) + [
        {"items": names, "git": git, "date": datetime.date.today().isoformat(), "wall_seconds": wall, "why": why}]
    return out


def _record_to_merge(p, args):
    """The record ``--merge`` puts its items into (``--report``'s JSON), checked before any run:
    it must exist, be a record of this layout, and be of the same mode and rank count."""
    source = Path(args.report).with_suffix(".json")
    try:
        record = json.loads(source.read_text())
    except OSError as e:
        p.error(f"--merge: the record {source} cannot be read ({e.strerror}); run the whole report first, or give "
                "--report the report whose record it is")
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        p.error(f"--merge: the record {source} is not JSON ({e})")
    mode = "full" if args.full else "quick"
    if not isinstance(record, dict) or record.get("format") != RECORD_FORMAT:
        p.error(f"--merge: {source} is not a validation record of format {RECORD_FORMAT} (as validate writes it)")
    if record.get("mode") != mode or record.get("ranks") != args.ranks:
        p.error(f"--merge: {source} is a {record.get('mode')} record on {record.get('ranks')} ranks; give the same "
                f"(--{record.get('mode')} --ranks {record.get('ranks')})")
    return record


#: the JSON record's layout: 2 added each row's TARGETS key, the runs, the figures with their
#: captions, the summary's labels and the figures at the cases' own spacings
RECORD_FORMAT = 2


def _own_figure(entry, row):
    """The figure at the case's own spacing beside a row (its quantity names it), or None."""
    found = [f for f in (entry.get("at_own_spacing") or {}).get("figures", []) if f["row"] in row["quantity"]]
    return found[0] if found else None


def _scored(row):
    """A row counted in "met of scored": it has a verdict and is not the end-time precondition."""
    return row["ok"] is not None and row.get("key") != REACHED


def _duration(seconds):
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


def render_report(record):
    """The markdown report from the JSON record alone (what :func:`write_report` writes and
    ``validate --render`` rewrites): a summary table, a section per item with its runs, its rows,
    the figures at the case's own spacing beside the quick rows, and its captioned plots; the
    targets at the end."""
    quick = record["mode"] == "quick"
    items = record["items"]
    lines = [f"# Validation report ({record['mode']})", "",
             f"Written by `python -m isph_mpi validate --{record['mode']}` on {record['date']}: isph_mpi "
             f"{record['version']}, git {record['git']}, {record['ranks']} MPI ranks, {record['machine']}; "
             f"{record['wall_seconds'] / 60:.0f} minutes in all. No run has the speed cap or the push-out on; the "
             "negative-pressure clamp acts where a case keeps it, and each table counts its particle-steps.", ""]
    for rerun in record.get("reruns", []):
        # items run again later (``--only``) and merged into this record: their own code and date
        lines += [f"Re-run with `--only {' '.join(rerun['items'])}` on {rerun['date']} at git {rerun['git']} "
                  f"({rerun['wall_seconds'] / 60:.0f} minutes): {rerun['why']}", ""]

    # the summary
    n_met = n_scored = n_reached = n_quick = n_miss = 0
    table = ["| case | spacing | end time reached | targets met | "
             + ("misses met at the full spacing | " if quick else "") + "run time |",
             "|---|---|---|---|" + ("---|" if quick else "") + "---|"]
    for entry in items.values():
        rows = entry["rows"]
        scored_rows = [r for r in rows if _scored(r)]
        met = sum(r["ok"] is True for r in scored_rows)
        misses = [r for r in scored_rows if r["ok"] is False]
        reached = [r for r in rows if r.get("key") == REACHED]
        ok_end = all(r["ok"] for r in reached)
        end = "yes" if ok_end else "**no**: " + ", ".join(
            "t = {0} s of {2} s {1}".format(*r["model"].partition(" ")[::2], r["target"]).strip()
            for r in reached if not r["ok"])
        n_met, n_scored, n_reached = n_met + met, n_scored + len(scored_rows), n_reached + ok_end
        cell = ""
        if quick:
            own = [_own_figure(entry, r) for r in misses]
            k = sum(bool(f and f["met"]) for f in own)
            n_quick, n_miss = n_quick + k, n_miss + len(misses)
            spacings = sorted({f["spacing"] for f in own if f and f["met"]})
            cell = ("-" if not misses else f"{k} of {len(misses)}" + (f" ({', '.join(spacings)})" if k else "")) + " | "
        seconds = sum(run["wall_seconds"] for run in entry["runs"])
        table.append(f"| {entry['label']} | {entry['spacing']} | {end} | {met} of {len(scored_rows)} | {cell}"
                     f"{_duration(seconds)} |")
    # the record's own time, or its runs' where items run later (``--only``) were merged into it
    runs_seconds = sum(run["wall_seconds"] for entry in items.values() for run in entry["runs"])
    table.append(f"| all | | {n_reached} of {len(items)} | {n_met} of {n_scored} | "
                 + (f"{n_quick} of {n_miss} | " if quick else "")
                 + f"{max(record['wall_seconds'], runs_seconds) / 60:.0f} min |")
    lines += ["## Summary", "",
              f"Targets met: {n_met} of {n_scored} scored figures. Reaching the simulated end time is the "
              "precondition of a case's figures, not one of them: it is counted apart "
              f"({n_reached} of {len(items)} cases reached it).", ""]
    if quick:
        lines += [f"These are the quick spacings, coarser than the cases' own. Of the {n_miss} misses, {n_quick} "
                  "are met at the full spacing (the one `validate --full` runs the case at) in a run reported "
                  "elsewhere: their rows say *quick spacing*. Where such a figure is known it stands beside the "
                  "quick row, with its spacing and its source; it is not a figure of this record's runs.", ""]
    lines += table + [""]

    # the items
    mark = {True: "yes", False: "**no**", None: ""}
    for name, entry in items.items():
        lines += [f"## {entry['title']}", ""]
        runs = "; ".join(f"{run['label']}: {run['n_fluid']:,} fluid + {run['n_boundary']:,} boundary particles, "
                         f"{run['steps']} steps, {run['wall_seconds']:.0f} s" for run in entry["runs"])
        lines += [f"Runs: {runs}.", ""]
        own = quick and entry.get("at_own_spacing")
        lines += ["| quantity | isph_mpi | reference | target | met |" + (" at the full spacing |" if own else ""),
                  "|---|---|---|---|---|" + ("---|" if own else "")]
        for r in entry["rows"]:
            f = _own_figure(entry, r) if own else None
            if r.get("key") == REACHED:
                verdict = "reached (precondition)" if r["ok"] else "**not reached** (precondition)"
            elif r["ok"] is False and f and f["met"]:
                verdict = "**no** (quick spacing)"
            else:
                verdict = mark[r["ok"]]
            line = f"| {r['quantity']} | {r['model']} | {r['reference']} | {r['target']} | {verdict} |"
            if own:
                line += (f" {f['spacing']}: {f['value']}" + {True: "; met", False: "; missed", None: ""}[f["met"]]
                         + " |") if f else " |"
            lines.append(line)
        lines.append("")
        if own:
            lines += [f"The column at the full spacing: figures of a run at that spacing, not of this record's runs; "
                      f"source: {own['source']}.", ""]
        for fig in entry["figures"]:
            lines += [f"![{name} {Path(fig['file']).stem.removeprefix(name + '_')}]({fig['file']})", "",
                      f"*{fig['caption']}*", ""]
        if not entry["figures"]:
            lines += [f"No plot: {entry['no_plot']}", ""]
    for name, msg in record["failures"].items():
        lines += [f"## {name}: not validated", "", f"The command failed: {msg}", ""]
    for name, why in record.get("not_run", {}).items():  # items a partial run (--only) left out, and why
        lines += [f"## {name}: not run in this record", "", why, ""]
    lines += ["## The targets", "", "Every band above, as the code holds it (`TARGETS` in "
              "`isph_mpi/checks/validate.py`); a figure with no band is reported only.", "",
              "| key | reference | band |", "|---|---|---|"]
    lines += [f"| `{k}` | {t['reference']} | {t['band'] or '(reported)'} |" for k, t in record["targets"].items()]
    lines.append("")
    return "\n".join(lines)


def render_main(p, args):
    """``validate --render JSON [--report MD]``: the report rewritten from its record, no run."""
    if args.quick or args.full or args.only:
        p.error("--render rewrites a report from its JSON record and runs nothing: give it without "
                "--quick, --full or --only")
    source = Path(args.render)
    try:
        record = json.loads(source.read_text())
    except OSError as e:
        p.error(f"--render {source}: cannot be read ({e.strerror})")
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        p.error(f"--render {source}: not JSON ({e})")
    if not isinstance(record, dict) or record.get("format") != RECORD_FORMAT:
        p.error(f"--render {source}: not a validation record of format {RECORD_FORMAT} (as validate writes it)")
    report = Path(args.report) if args.report else source.with_suffix(".md")
    try:
        text = render_report(record)
    except (KeyError, TypeError, ValueError) as e:
        p.error(f"--render {source}: the record lacks or mistypes {e}")
    if report.is_dir():
        p.error(f"--report {report}: is a folder; name a file")
    try:
        report.write_text(text)
    except OSError as e:
        p.error(f"--report {report}: cannot be written ({e.strerror})")
    missing = [f["file"] for it in record["items"].values() for f in it["figures"]
               if not (report.parent / f["file"]).is_file()]
    print(f"[validate] wrote {report} from {source}"
          + (f"; plots missing beside it: {', '.join(missing)}" if missing else ""))
    return 0


def main(argv):
    """``python -m isph_mpi validate`` (module docstring) with the arguments ``argv`` after
    ``validate``: runs the items (each case under its own ``mpirun``), scores them against
    :data:`TARGETS` and writes the report with its JSON record and figures (``--render``: the
    report from a record, :func:`render_main`). Returns the exit status: 0 when every target is
    met and every item ran, 1 otherwise."""
    p = OneLineParser(prog="python -m isph_mpi validate",
                      description="Run the validation cases, score each against its experiment or reference, and "
                                  "write the report (docs/validation.md and docs/validation.json, the pictures in "
                                  "docs/validation/). It starts mpirun itself: do not run it under mpirun.")
    p.label = "isph_mpi validate"
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="coarse spacings, about 8 minutes on 2 cores (default)")
    g.add_argument("--full", action="store_true", help="the spacings the README quotes (an hour or more)")
    p.add_argument("--out", default="output/validation", help="folder for the runs (default output/validation)")
    p.add_argument("--report", default=None,
                   help="the report to write (default docs/validation.md, with --full docs/validation_full.md; "
                        "its JSON record and its PNGs go beside it)")
    p.add_argument("--ranks", type=int, default=min(2, os.cpu_count() or 1), help="MPI ranks per run (default 2)")
    p.add_argument("--only", nargs="+", choices=sorted(ITEMS), help="run only these items")
    p.add_argument("--merge", metavar="WHY", default=None,
                   help="with --only: put the re-run items into the existing record of --report (the other items "
                        "kept as they were) and note the re-run there, with this reason")
    p.add_argument("--render", metavar="JSON", default=None,
                   help="run nothing: rewrite the report from this JSON record (e.g. docs/validation.json) into "
                        "--report, by default the record's name with .md")
    args = p.parse_args(argv)
    if args.render is not None:
        return render_main(p, args)
    if args.report is None:
        args.report = str(ROOT / "docs" / ("validation_full.md" if args.full else "validation.md"))
    merge_into = None
    if args.merge is not None:
        if not args.only:
            p.error("--merge puts re-run items into an existing report: name them with --only")
        if not args.merge.strip():
            p.error("--merge: give the reason of the re-run (it is printed in the report)")
        merge_into = _record_to_merge(p, args)
    if int(os.environ.get("PMI_SIZE", os.environ.get("OMPI_COMM_WORLD_SIZE", "1"))) > 1:
        p.error("validate starts mpirun itself: run it as 'python -m isph_mpi validate', not under mpirun")
    if not 1 <= args.ranks <= (os.cpu_count() or 1):
        p.error(f"--ranks {args.ranks}: between 1 and the {os.cpu_count()} cores of this machine")
    if not (shutil.which("mpirun.mpich") or shutil.which("mpirun")):
        p.error("no mpirun on PATH: run tools/setup.sh (it installs MPICH)")
    if not POST.is_dir():
        p.error(f"the post-processing scripts are not at {POST}: run validate from a source checkout")
    out, report = Path(args.out), Path(args.report)
    for path, key in ((out, "--out"), (report.parent, "--report")):
        if path.exists() and not path.is_dir():
            p.error(f"{key} {path}: is a file; name a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            p.error(f"{key} {path}: cannot be created ({e.strerror})")
    mode = "full" if args.full else "quick"
    v = Validation(out, args.ranks, mode, lambda m: print(m, flush=True))
    t0 = time.time()
    git = git_hash()  # the code the runs use (the report is written at the end)
    items, failures = [], []
    for name in args.only or ITEMS:
        try:
            items.append(ITEMS[name](v))
        except RuntimeError as e:
            failures.append((name, str(e)))
            print(f"[validate] {name}: failed: {e}", flush=True)
    n_no = sum(r.ok is False for it in items for r in it.rows)  # misses and ends not reached
    if merge_into is not None:
        merged = merge_record(merge_into, _entries(items, report, mode), failures, time.time() - t0, git,
                              args.merge.strip())
        _write(merged, report)
        total = sum(r["ok"] is False for e in merged["items"].values() for r in e["rows"])
        print(f"[validate] merged {', '.join(args.only)} into {report} ({n_no} of their targets not met, {total} in "
              f"the report; {len(failures)} items failed)")
    else:
        write_report(items, failures, report, mode, args.ranks, time.time() - t0, git)
        print(f"[validate] wrote {report} ({n_no} targets not met, {len(failures)} items failed)")
    return 1 if failures or n_no else 0
