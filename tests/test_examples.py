"""Every case in runs/ is valid and runs a few steps, and the failure causes stop a
run with exit status 3 and one message."""
import os
import subprocess
import sys

import numpy as np
import pytest
from mpi4py import MPI

from conftest import ROOT
from isph_mpi.model.case import load_case
from isph_mpi.simulation.solver import Simulation

CASES = sorted((ROOT / "runs").glob("*.toml"))


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_case_runs_a_few_steps(path):
    comm = MPI.COMM_WORLD
    sim = Simulation(load_case(path), comm)
    sim.initialise()
    n0 = sim.global_counts()
    for _ in range(3):
        sim.step(sim.next_dt())
    assert sim.global_counts() == n0
    fin = comm.allreduce(bool(np.all(np.isfinite(sim.owned.x))), op=MPI.LAND)
    assert fin


def _run(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "isph_mpi", *args], cwd=cwd, capture_output=True, text=True,
                          env=env, timeout=300)


@pytest.mark.serial
def test_ppe_not_converging_stops_the_run(tmp_path):
    out = tmp_path / "o"
    r = _run([str(ROOT / "runs" / "dambreak.toml"), "--out", str(out), "--end-time", "0.05", "--quiet",
              "-ppe_ksp_max_it", "1", "-ppe_ksp_rtol", "1e-14"], tmp_path)
    assert r.returncode == 3, r.stderr
    assert "PPE did not converge" in r.stderr and "Traceback" not in r.stderr
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failure"]["cause"] == "ppe"
    assert (out / "particles.pvd").exists()  # the partial output is readable


@pytest.mark.serial
def test_particle_leaving_the_domain_stops_the_run(tmp_path):
    """A floor without end walls: the water runs off its left end and falls out of the domain."""
    text = (ROOT / "runs" / "dambreak.toml").read_text()
    for old, new in [("points_m = [[0.0, 2.0], [0.0, 0.0], [0.584, 0.0], [0.584, 2.0]]",
                      "points_m = [[0.0, 0.0], [0.584, 0.0]]"),
                     ("box_m = [-0.05, 0.634, -0.05, 2.6]", "box_m = [-0.05, 0.634, -0.1, 0.5]")]:
        assert old in text, old
        text = text.replace(old, new)
    case = tmp_path / "no_end_walls.toml"
    case.write_text(text)
    out = tmp_path / "o"
    r = _run([str(case), "--out", str(out), "--end-time", "0.25", "--quiet"], tmp_path)
    assert r.returncode == 3, r.stderr[-2000:]
    assert "left domain.box_m" in r.stderr and "Traceback" not in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.startswith("isph_mpi: error")]) == 1
    # the last good checkpoint is kept, before the failure, and it restarts
    from isph_mpi.io.checkpoint import find_checkpoint, read_marker

    import json

    t_fail = json.loads((out / "summary.json").read_text())["t_end"]
    t_ckpt = read_marker(find_checkpoint(out))["t"]
    assert 0 < t_ckpt < t_fail
    r = _run([str(case), "--out", str(out), "--end-time", "0.25", "--quiet", "--restart", "latest"], tmp_path)
    assert r.returncode == 3 and "left domain.box_m" in r.stderr, r.stderr[-2000:]


@pytest.mark.serial
def test_time_step_collapse_stops_the_run(tmp_path):
    text = (ROOT / "runs" / "dambreak.toml").read_text()
    text = text.replace("dt_max_s = 0.002", "dt_max_s = 0.002\ndt_min_s = 0.0019")
    case = tmp_path / "floor.toml"
    case.write_text(text)
    r = _run([str(case), "--out", str(tmp_path / "o"), "--end-time", "0.1", "--quiet"], tmp_path)
    assert r.returncode == 3, r.stderr
    assert "fell below time.dt_min_s" in r.stderr


@pytest.mark.serial
@pytest.mark.parametrize("name", ["heinrich1992", "dambreak_buchner"])
def test_check_plot_draws_the_case(tmp_path, name):
    """``check CASE --plot FILE.png`` writes a picture of the initial particles and the geometry
    (the Heinrich wedge, walls, gauges and beach; the Buchner tank's pressure probe); a name
    that is not a .png is refused in one line."""
    from conftest import run_isph
    from test_paraview import check_png

    png = tmp_path / f"{name}.png"
    r = run_isph(["check", ROOT / "runs" / f"{name}.toml", "--plot", png], cwd=tmp_path, timeout=300)
    assert r.returncode == 0 and "valid" in r.stdout and f"wrote {png}" in r.stdout, r.stderr[-2000:]
    img = check_png(png)
    assert img.shape[1] == 1800  # 12 in at 150 dpi
    r = run_isph(["check", ROOT / "runs" / f"{name}.toml", "--plot", tmp_path / "case.pdf"], cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "--plot" in r.stderr, r.stderr
