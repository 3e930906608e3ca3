"""Bad input is refused before any allocation: one line naming the key, exit status 2, nothing written."""
import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT

BASE = (ROOT / "runs" / "dambreak.toml").read_text()


def _edit(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


# (id, case text, a key or object the message must name)
BAD = [
    ("unknown_key", _edit("cfl = 0.2", "cfl = 0.2\ncfll = 0.3"), "time.cfll"),
    ("unknown_section", BASE + "\n[solverr]\nx = 1\n", "solverr"),
    ("missing_required", _edit("spacing_m = 0.00365          # a/40", ""), "particles.spacing_m"),
    ("missing_section", re.sub(r"\[domain\]\nbox_m = .*\n", "", BASE), "domain"),
    ("wrong_type_string", _edit("end_s = 1.5", 'end_s = "1.5"'), "time.end_s"),
    ("wrong_type_bool", _edit("h_factor = 1.3", "h_factor = true"), "particles.h_factor"),
    ("negative_spacing", _edit("spacing_m = 0.00365", "spacing_m = -0.00365"), "particles.spacing_m"),
    ("zero_depth", _edit("box_m = [0.0, 0.146, 0.0, 0.292]", "box_m = [0.0, 0.146, 0.0, 0.0]"), "water[0].box_m"),
    ("end_before_start", _edit("end_s = 1.5", "end_s = 1.5\nstart_s = 2.0"), "time.end_s"),
    ("negative_density", _edit("density_kg_m3 = 1000.0", "density_kg_m3 = -1000.0"), "fluid.density_kg_m3"),
    ("bad_kernel", _edit('kernel = "cubic_spline"', 'kernel = "gaussian"'), "particles.kernel"),
    ("bad_source", _edit("[domain]", '[solver]\nppe_source = "magic"\n\n[domain]'), "solver.ppe_source"),
    ("water_outside_domain", _edit("box_m = [0.0, 0.146, 0.0, 0.292]", "box_m = [0.0, 0.146, 0.0, 1.9]"), "water"),
    ("not_toml", "this is [not toml", "not valid TOML"),
    ("output_time_after_end", _edit("output_interval_s = 0.02", "output_interval_s = 0.02\noutput_times_s = [0.5]"),
     "time.output_times_s"),
    ("huge_spacing", _edit("spacing_m = 0.00365", "spacing_m = 0.5"), "particles.spacing_m"),
    ("cfl_out_of_range", _edit("cfl = 0.2", "cfl = 2.0"), "time.cfl"),
    ("wall_point_not_pair", _edit("[0.0, 1.0], [0.0, 0.0]", "[0.0, 1.0], [0.0]"), "walls[0].points_m"),
]

SLIDE_BASE = (ROOT / "runs" / "heinrich1992.toml").read_text()


def _slide_edit(old, new):
    assert old in SLIDE_BASE, old
    return SLIDE_BASE.replace(old, new, 1)


# the same on the Heinrich case: slide, gauges, motion table, checkpoints
BAD += [
    ("gauge_outside_flume", _slide_edit("g5 = 5.0 }", "g5 = 9.0 }"), "gauges.x_m.g5"),
    ("spacing_too_coarse_for_slide", _slide_edit("spacing_m = 0.02", "spacing_m = 0.12"), "particles.spacing_m"),
    ("missing_motion_table", _slide_edit('motion = "free"', 'motion = "table"\ntable_file = "no_such_motion.dat"'),
     "table_file"),
    ("slide_outside_domain", _slide_edit("polygon_m = [[1.01, -0.01]", "polygon_m = [[1.01, 5.0]"), "polygon_m"),
    ("bad_slide_fill", _slide_edit("stop_distance_m = 0.693", 'stop_distance_m = 0.693\nfill = "random"'), "fill"),
    ("probe_outside_domain", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [7.5, -0.5] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_inside_wall", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [7.05, -0.5] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_inside_slide", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [1.45, -0.1] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_not_a_point", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = 7.0 }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("checkpoint_keep_zero", _slide_edit("[gauges]", "[checkpoint]\nkeep = 0\n\n[gauges]"), "checkpoint.keep"),
]


def _run(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "isph_mpi", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=120)


@pytest.mark.serial
@pytest.mark.parametrize("name,text,key", BAD, ids=[b[0] for b in BAD])
def test_bad_case_refused(tmp_path, name, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    r = _run([str(path), "--out", str(out)], tmp_path)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr  # one line, no traceback
    assert key in lines[0], lines[0]
    assert "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.serial
def test_missing_case_file(tmp_path):
    r = _run([str(tmp_path / "nope.toml")], tmp_path)
    assert r.returncode == 2 and "not found" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.serial
def test_existing_output_is_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("earlier results")
    r = _run([str(ROOT / "runs" / "dambreak.toml"), "--out", str(out)], tmp_path)
    assert r.returncode == 2 and "--force" in r.stderr
    assert (out / "summary.json").read_text() == "earlier results"


@pytest.mark.serial
def test_bad_override_refused(tmp_path):
    r = _run([str(ROOT / "runs" / "dambreak.toml"), "--out", str(tmp_path / "o"), "--spacing", "-1"], tmp_path)
    assert r.returncode == 2 and "--spacing" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
