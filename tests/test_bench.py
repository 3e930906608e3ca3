"""``python -m isph_mpi bench``: both modes write their figures with the machine they ran on
(the figures themselves are reported, never asserted: timing is not a unit test)."""
import json

import pytest

from conftest import ROOT, run_isph


@pytest.mark.serial
def test_time_to_solution(tmp_path):
    out = tmp_path / "tts.json"
    r = run_isph(["bench", "--case", ROOT / "runs" / "hydrostatic.toml", "--end-time", "0.1", "--json", out], ranks=2)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(out.read_text())
    assert d["cores"] >= 1 and d["cpu_model"]
    (res,) = d["results"]
    assert res["n_ranks"] == 2 and res["simulated_seconds"] == pytest.approx(0.1, abs=1e-9)
    assert res["steps"] > 0 and res["wall_seconds"] > 0
    assert res["wall_seconds_per_simulated_second"] == pytest.approx(res["wall_seconds"] / 0.1)
    assert {"ppe_solve", "ppe_assembly", "neighbours"} <= set(res["phase_seconds"])


@pytest.mark.serial
def test_size_sweep(tmp_path):
    out = tmp_path / "bench.json"
    r = run_isph(["bench", "--sizes", "3000", "--steps", "3", "--warmup", "1", "--json", out], ranks=2)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(out.read_text())
    (res,) = d["results"]
    assert d["cores"] >= 1 and d["cpu_model"] and res["steps"] == 3 and res["n_ranks"] == 2
    assert 2000 < res["n_particles"] < 4500  # the size asked for, within the lattice's rounding
    assert res["particle_steps_per_second"] > 0 and res["ppe_iterations_mean"] > 0
