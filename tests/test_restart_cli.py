"""The command line's restart (serial session: starts ``mpirun -n 2`` subprocesses).

A 2-rank run killed with SIGKILL mid-way is continued with ``--restart latest`` and finishes;
its gauges.csv and slide.csv then equal those of the same run left alone, line for line, with
no gap and no repeat. Bad ``--restart`` requests are refused with exit status 2.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT

MPIRUN = shutil.which("mpirun.mpich") or shutil.which("mpirun")
END = "0.6"


def _cmd(case, out, *extra, ranks=2, end=END):
    py = [sys.executable, "-m", "isph_mpi", str(case), "--out", str(out), "--spacing", "0.04", "--end-time", end,
          "--quiet", "--no-vtk", *extra]
    return [MPIRUN, "-n", str(ranks), *py] if ranks > 1 else py


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")


@pytest.fixture
def wedge_case(tmp_path):
    text = (ROOT / "runs" / "heinrich1992.toml").read_text()
    assert "[checkpoint]" not in text
    path = tmp_path / "wedge.toml"
    path.write_text(text + "\n[checkpoint]\ninterval_s = 0.1\nkeep = 2\n")
    return path


def _markers(out):
    found = []
    for m in (out / "checkpoints").glob("step_*/checkpoint.json"):
        try:
            found.append(json.loads(m.read_text())["t"])
        except (OSError, ValueError):
            pass
    return sorted(found)


@pytest.mark.serial
def test_sigkill_then_restart_latest_finishes_without_gaps(tmp_path, wedge_case):
    straight = tmp_path / "straight"
    r = subprocess.run(_cmd(wedge_case, straight), env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]

    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cmd(wedge_case, killed), env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if killed.is_dir() and any(t >= 0.2 for t in _markers(killed)):
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # mpirun and both ranks, no chance to clean up
    proc.wait(timeout=60)
    assert not (killed / "summary.json").exists()
    t_ckpt = max(_markers(killed))
    assert 0.2 <= t_ckpt < float(END)

    # the case file is a different one: refused
    other = tmp_path / "other.toml"
    other.write_text(wedge_case.read_text().replace("interval_s = 0.1", "interval_s = 0.2"))
    r = subprocess.run(_cmd(other, killed, "--restart", "latest"), env=_env(), capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "differs" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]

    r = subprocess.run(_cmd(wedge_case, killed, "--restart", "latest"), env=_env(), capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((killed / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["t_end"] == pytest.approx(float(END))
    assert summary["particles_conserved"] and summary["restarted_from"]
    assert summary["provenance"]["previous_segments"][0]["from_step"] == 0
    for name in ("gauges.csv", "slide.csv", "runup.csv"):
        assert (killed / name).read_text() == (straight / name).read_text(), name
    t = np.loadtxt(killed / "gauges.csv", delimiter=",", comments="#", skiprows=2)[:, 0]
    assert np.allclose(np.diff(t), 0.01, atol=1e-9)  # every sample once, none missing
    assert t[-1] == pytest.approx(float(END))


@pytest.mark.serial
def test_bad_restart_requests_are_refused(tmp_path, wedge_case):
    out = tmp_path / "none"
    r = subprocess.run(_cmd(wedge_case, out, "--restart", "latest", ranks=1), env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and "no complete checkpoint" in r.stderr and "Traceback" not in r.stderr, r.stderr
    done = tmp_path / "done"
    r = subprocess.run(_cmd(wedge_case, done, ranks=1), env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(_cmd(wedge_case, done, "--restart", "latest", ranks=1), env=_env(), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and "--end-time" in r.stderr, r.stderr
    # a finished run is extended with --end-time, from its last checkpoint, on another rank count
    r = subprocess.run(_cmd(wedge_case, done, "--restart", "latest", ranks=2, end="0.7"), env=_env(),
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    t = np.loadtxt(done / "gauges.csv", delimiter=",", comments="#", skiprows=2)[:, 0]
    assert t[-1] == pytest.approx(0.7) and np.allclose(np.diff(t), 0.01, atol=1e-9)
    assert json.loads((done / "summary.json").read_text())["n_ranks"] == 2
