"""The run-cost estimate of ``check`` (isph_mpi.model.cost): the step range brackets the steps a
run takes, the time comes from the bench file, and without one the line says so."""
import json

import pytest

from isph_mpi.model.case import load_case
from isph_mpi.model.cost import describe, particle_step_cost, step_range
from helpers import ROOT

RUNS = ROOT / "runs"

pytestmark = pytest.mark.serial


def test_the_step_range_brackets_the_runs_steps():
    # runs measured on this code: Heinrich at 2 cm took 110 steps to 0.5 s, Koshizuka & Oka at
    # a/40 1,186 steps to 0.4 s (docs/notes/time_step.md has the CFL the cases use)
    hein = load_case(RUNS / "heinrich1992.toml").with_overrides(end_s=0.5)
    ko = load_case(RUNS / "dambreak.toml").with_overrides(end_s=0.4)
    for case, steps in ((hein, 110), (ko, 1186)):
        fewest, most = step_range(case)
        assert fewest <= steps <= most, (case.name, fewest, steps, most)
    assert step_range(hein)[0] == 100  # 0.5 s at the 5 ms cap


def test_the_time_comes_from_the_bench_file(tmp_path):
    (tmp_path / "bench_2ranks.json").write_text(json.dumps({"cores": 2, "cpu_model": "test", "results": [
        {"n_particles": 20000, "cost_per_particle_step_us": 2.0},
        {"n_particles": 100000, "cost_per_particle_step_us": 3.0}]}))
    cost, basis = particle_step_cost(2, 30000, tmp_path)
    assert cost == pytest.approx(2e-6) and "20,000" in basis
    case = load_case(RUNS / "hydrostatic.toml")  # 2 s at the 10 ms cap: at least 200 steps
    line = describe(case, 1000, 2, tmp_path)
    assert line.startswith("200-") and "about 0 s" in line
    assert "run python -m isph_mpi bench" in describe(case, 1000, 3, tmp_path)
