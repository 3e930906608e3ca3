"""Every script in postprocess/ runs on a small run and writes its JSON and PNG files with what
they should hold (serial session: the runs start mpirun; paraview_parts.py is in
test_paraview.py). The runs are coarse and short, so the figures are loose: they say the
scripts measure the right things, not how good the model is (the validation tests do)."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import DATA, ROOT, run_isph, run_script
from isph_mpi.checks.analysis import read_series
from isph_mpi.model.case import load_case
from test_paraview import check_png

SQRT_GH = math.sqrt(9.81 * 1.0)  # the Heinrich flume is 1 m deep


def _run(tmp_path, case, *args, ranks=2):
    out = tmp_path / Path(case).stem
    r = run_isph([ROOT / "runs" / case if isinstance(case, str) else case, "--out", out, "--quiet", *args],
                 ranks=ranks)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _script(script, *args):
    r = run_script(script, args)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "matplotlib not installed" not in r.stdout
    return r.stdout


@pytest.mark.serial
def test_heinrich_plots(heinrich_run):
    out = heinrich_run
    _script("heinrich_plots.py", out)
    res = json.loads((out / "heinrich.json").read_text())
    crests = res["crests"]
    assert list(crests) == [f"{g.name}_eta_m" for g in load_case(ROOT / "runs" / "heinrich1992.toml").gauges]
    g3, g4 = list(crests.values())[:2]  # x = 3 m: the leading crest passes at about 1 s, 4-7 cm high
    assert 0.7 < g3["t_s"] < 1.3 and 0.02 < g3["eta_m"] < 0.12
    assert g3["t_s"] < g4["t_s"] <= 1.5 and 0 < g4["eta_m"] < g3["eta_m"]  # x = 4 m: later and lower
    assert 0.7 < res["crest_speed_over_sqrt_gh"] < 1.2
    assert res["crest_speed_m_s"] == pytest.approx(res["crest_speed_over_sqrt_gh"] * SQRT_GH)
    assert res["max_runup_m"] is None or 0.0 <= res["max_runup_m"] < 0.5
    check_png(out / "heinrich_profiles.png")
    check_png(out / "heinrich_series.png")


@pytest.mark.serial
def test_convergence(heinrich_run, tmp_path):
    coarse = _run(tmp_path, "heinrich1992.toml", "--spacing", "0.07", "--end-time", "1.5", "--no-vtk")
    table = tmp_path / "convergence.json"
    _script("convergence.py", coarse, heinrich_run, "--t-end", "1.5", "--json", table)
    res = json.loads(table.read_text())
    assert res["dx_m"] == [0.07, 0.05] and res["t_reached_s"] == [1.5, 1.5]
    (pair,) = res["pairs"]
    assert pair["coarse"]["dx_m"] == 0.07 and pair["fine"]["dx_m"] == 0.05
    assert pair["fine"]["particles"] > pair["coarse"]["particles"]
    assert len(pair["gauges"]) == 3
    for g in pair["gauges"].values():
        assert 0.0 < g["rms_difference_m"] < 0.02  # the same wave at two spacings, not the same numbers
    first = next(iter(pair["gauges"].values()))["crest_fine"]
    assert first is not None and 0.7 < first[0] < 1.3 and 0.02 < first[1] < 0.12
    check_png(table.with_suffix(".png"))


@pytest.mark.serial
def test_dambreak_front_reads_the_runs_column(tmp_path):
    """The 1 m x 2 m column (the peer codes' case): x/a and T from the run's own width a = 1 m, not
    Koshizuka & Oka's 0.146 m; a column not twice as tall as wide is refused in one line."""
    out = _run(tmp_path, "dambreak_1x2m.toml", "--spacing", "0.025", "--end-time", "0.25")
    _script("dambreak_front.py", out)
    rows = json.loads((out / "front.json").read_text())
    assert rows[0]["Z"] == pytest.approx(1.0, abs=1e-9) and rows[0]["front_m"] == pytest.approx(1.0, abs=1e-9)
    last = rows[-1]
    assert last["T"] == pytest.approx(0.25 * math.sqrt(2 * 9.81 / 1.0))
    assert last["front_m"] == pytest.approx(last["Z"] * 1.0)
    assert 1.3 < last["front_m"] < 1.8  # the peers give 1.62-1.64 m at 0.25 s; a coarse run, loosely
    assert abs(last["Z"] - last["mps"]) < 0.25 * last["mps"]
    case = out / "case.toml"
    case.write_text(case.read_text().replace("[0.0, 1.0, 0.0, 2.0]", "[0.0, 1.0, 0.0, 1.0]"))
    (out / "front.json").unlink()
    r = run_script("dambreak_front.py", [out])
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "twice as tall as it is wide" in lines[0], r.stderr
    assert not (out / "front.json").exists()


@pytest.mark.serial
def test_dambreak_front(tmp_path):
    a = 0.146
    out = _run(tmp_path, "dambreak.toml", "--spacing", str(a / 20), "--end-time", "0.25")
    _script("dambreak_front.py", out)
    rows = json.loads((out / "front.json").read_text())
    T = np.array([r["T"] for r in rows])
    Z = np.array([r["Z"] for r in rows])
    assert len(rows) >= 10 and np.all(np.diff(T) > 0)
    assert Z[0] == pytest.approx(1.0, abs=1e-9)  # the column's face at rest (last particle + dx/2)
    assert np.all(np.diff(Z) >= -1e-9) and Z[-1] > 2.0  # the surge runs out
    last = rows[-1]  # T = 2.9 at 0.25 s: near Martin & Moyce and the MPS front (within a coarse run's 25 %)
    assert last["T"] == pytest.approx(0.25 * math.sqrt(2 * 9.81 / a))
    assert abs(last["Z"] - last["mps"]) < 0.25 * last["mps"]
    check_png(out / "front.png")


@pytest.mark.serial
def test_bp11_compare(tmp_path):
    """On the flume cut at x = 1.6 m, a third of the water: no wave gets there and back to the
    gauges (x = 0.62 and 1.13 m) by 0.3 s. Scored in the published alignment (the record at file
    time + 0.064 s) and in the file's own clock, the run and the potential-flow reference alike."""
    t_end = 0.3  # the measured leading trough over the slide (g1): -3.9 mm at file time 0.30 s
    text = (ROOT / "runs" / "zhou_teng_2010_case_a.toml").read_text()
    for old, new in (("[1.98495, -0.35], [3.5, -0.35], [3.5, 0.2]]", "[1.6, -0.28213], [1.6, 0.2]]"),
                     ("box_m = [0.0, 3.5, -0.35, 0.0]", "box_m = [0.0, 1.6, -0.35, 0.0]")):
        assert old in text
        text = text.replace(old, new)
    case = tmp_path / "zhou_teng_short.toml"
    case.write_text(text)
    out = _run(tmp_path, case, "--spacing", "0.007", "--end-time", str(t_end))
    ref = tmp_path / "potential_flow"
    r = subprocess.run([sys.executable, "-m", "isph_mpi.checks.potential_flow", case, "--out", ref, "--end-time", str(t_end)],
                       env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    _script("bp11_compare.py", out, "--t-end", str(t_end), "--reference", ref)
    res = json.loads((out / "bp11.json").read_text())
    assert res["t_range_s"] == [0.0, t_end] and set(res["gauges"]) == {"g1", "g2"}
    assert res["record_offset_s"] == 0.064
    for model in (res, res["reference"]):
        al = model["alignments"]
        assert set(al) == {"file", "published"}
        assert al["file"]["record_offset_s"] == 0.0 and al["published"]["record_offset_s"] == 0.064
        assert model["gauges"] == al["published"]["gauges"]  # the default: the published alignment
        for a in al.values():
            for g in a["gauges"].values():
                assert g["r2"] <= 1.0 and math.isfinite(g["r2"])
    w = np.loadtxt(DATA / "nthmp_bp11_zhou_teng_2010_2d_rigid_submarine_slide" / "Case_A" / "W080518_05B.dat")
    for name, off in (("file", 0.0), ("published", 0.064)):  # the record shifted later by the offset
        window = (w[:, 0] + off >= 0.0) & (w[:, 0] + off <= t_end + 1e-9)
        assert res["alignments"][name]["gauges"]["g1"]["max_abs_measured"] == pytest.approx(
            np.max(np.abs(w[window, 1])), rel=1e-12)
    g1 = res["alignments"]["file"]["gauges"]["g1"]
    assert g1["units"] == "mm" and g1["max_abs_measured"] == pytest.approx(3.9, abs=0.3)
    assert 0.0 < g1["rms"] < 1.5 and g1["rms_over_max"] == pytest.approx(g1["rms"] / g1["max_abs_measured"])
    trough = g1["leading_trough"]
    assert trough["measured"][1] == pytest.approx(-3.9, abs=0.3)
    assert trough["model"] is not None and -8.0 < trough["model"][1] < -1.5  # the water over the slide drops
    assert g1["r2"] > 0.0  # the drop over the slide, in the file's clock too
    assert abs(res["gauges"]["g2"]["rms"]) < 3.0
    piv = res["piv"]
    assert piv["x_m"] == pytest.approx(0.915, abs=0.001) and piv["n_snapshots"] == round(t_end / 0.05) + 1
    assert len(piv["rows"]) == 10 and {r["component"] for r in piv["rows"]} == {"u", "v"}
    for r in piv["rows"]:  # velocities of cm/s, as measured
        assert 0.0 < r["rms_m_s"] < 0.05 and 0.005 < r["max_abs_measured_m_s"] < 0.2
    check_png(out / "bp11_gauges.png")
    check_png(out / "bp11_piv.png")


@pytest.mark.serial
def test_dambreak_pressure(tmp_path):
    """The Buchner case at H/dx = 20 to t sqrt(g/H) = 3.2: the probe is dry (0) until the surge
    arrives, rises at about the measured time (2.6 in t sqrt(g/H); coarse, so within 0.3) to an
    impact of the order of rho g H, and the script measures the plateau on the model and on the
    digitized experiment alike (at this spacing the sheet that runs up the wall past the probe
    is one or two particles thick, so the model's plateau is not a validation figure)."""
    H = 0.6
    out = _run(tmp_path, "dambreak_buchner.toml", "--spacing", str(H / 20), "--end-time",
               str(3.2 / math.sqrt(9.81 / H)), "--no-vtk")
    _script("dambreak_pressure.py", out)
    res = json.loads((out / "pressure.json").read_text())
    assert res["experiment"] == "buchner" and res["H_over_dx"] == pytest.approx(20.0)
    probe = res["probes"]["p_02H"]
    assert probe["impact_time"]["experiment_curve"] == pytest.approx(2.59, abs=0.05)
    assert abs(probe["impact_time"]["model"] - 2.6) < 0.3
    assert probe["plateau"]["experiment_curve"] == pytest.approx(0.657, abs=0.02)
    assert 0.0 <= probe["plateau"]["model"] < 1.5
    # the window after the experiment's own impact (2.59) is the fixed one, 2.70-2.85
    assert probe["plateau_after_impact"]["experiment_curve"] == pytest.approx(
        probe["plateau"]["experiment_curve"], abs=0.03)
    assert 0.0 <= probe["plateau_after_impact"]["model"] < 1.5
    names, rows = read_series(out / "pressure.csv")
    assert names == ["time_s", "p_02H_Pa"]
    T = rows[:, 0] * math.sqrt(9.81 / H)
    P = rows[:, 1] / (1000.0 * 9.81 * H)
    assert np.all(P[T < 2.0] == 0.0)  # dry before the surge arrives
    assert 0.2 < P[(T > 2.4) & (T < 3.2)].max() < 20.0  # the impact, of the order of rho g H
    assert np.all(P >= 0.0)
    check_png(out / "pressure.png")


SCRIPTS = ("bp04_compare.py", "bp11_compare.py", "convergence.py", "dambreak_front.py", "dambreak_pressure.py",
           "heinrich_plots.py")


@pytest.mark.serial
@pytest.mark.parametrize("script", SCRIPTS)
def test_bad_folder_gives_one_line(tmp_path, script):
    """A folder that is no run, a run that has not finished and an unknown option: one line that
    names the folder or option and what to do, exit status 2, no traceback, nothing written."""
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "provenance.json").write_text("{}\n")
    (unfinished / "run.log").write_text("")
    (unfinished / "case.toml").write_text((ROOT / "runs" / "hydrostatic.toml").read_text())
    (unfinished / "gauges.csv").write_text("# isph_mpi\ntime_s,toe_eta_m\n0.0,0.0\n")
    cases = {"no such folder": ([tmp_path / "missing"], "no such folder"),
             "not a run": ([tmp_path], "not an isph_mpi output folder"),
             "unfinished": ([unfinished], "" if script in ("bp11_compare.py", "convergence.py", "heinrich_plots.py")
                            else "the run has not finished"),
             "unknown option": ([tmp_path, "--no-such-option"], "--no-such-option")}
    for label, (args, says) in cases.items():
        before = sorted(p.name for p in tmp_path.rglob("*"))
        r = run_script(script, args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2, (label, r.stderr[-2000:])
        assert len(lines) == 1 and lines[0].startswith(f"{script}: error: ") and says in lines[0], (label, lines)
        assert sorted(p.name for p in tmp_path.rglob("*")) == before, label


@pytest.mark.serial
def test_wall_momentum_buchner(tmp_path):
    """Buchner at H/30 on 2 ranks to the first impact, snapshots every 0.01 s: the water's
    x-momentum is interFoam's within 3 % at 0.25, 0.5 and 0.75 s, and the far wall's impulse that
    it implies over 0.5-0.75 s within 10 % of interFoam's wall (125.8 N s/m; measured 123.5).
    The wall particles' own reading is lower (90.9; docs/notes/wall_pressure_measurement.md): the
    JSON keeps both, and a window without snapshots is refused in one line."""
    case = tmp_path / "buchner.toml"
    case.write_text((ROOT / "runs" / "dambreak_buchner.toml").read_text()
                    .replace("output_interval_s = 0.05", "output_interval_s = 0.01"))
    out = _run(tmp_path, case, "--spacing", "0.02", "--end-time", "0.76")
    _script("wall_momentum.py", out)
    res = json.loads((out / "wall_momentum.json").read_text())
    for t in ("0.25", "0.5", "0.75"):
        assert res["Mx_Ns_m"][t] == pytest.approx(res["vof"]["Mx_Ns_m"][t], rel=0.03)
    assert res["far_from_momentum_Ns_m"] == pytest.approx(res["left_read_Ns_m"] - res["dMx_Ns_m"])
    assert res["far_from_momentum_Ns_m"] == pytest.approx(res["vof"]["far_Ns_m"], rel=0.10)
    assert res["far_read_Ns_m"] > 0.6 * res["far_from_momentum_Ns_m"]  # 74 % at this spacing, 54 % at H/60
    r = run_script("wall_momentum.py", [out, "--window", "1.0", "1.2"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--window" in r.stderr, r.stderr
