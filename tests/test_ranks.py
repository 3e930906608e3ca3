"""More ranks than the suite's two: the dam break on 3 ranks (oversubscribed on a 2-core machine)
agrees with 1 rank."""
import json

import pytest

from conftest import ROOT, run_mpi_script


@pytest.mark.serial
@pytest.mark.oversubscribed
def test_three_ranks_agree_with_one():
    """Without shifting and with the PPE solved to rtol 1e-12, the dam break (dx = a/20) to 0.1 s on 3 ranks
    (three slabs, two of them with halos on both sides) ends where the 1-rank run does: the same
    particles, the same steps, positions within 1e-12 m (2.8e-14 m measured: the sums run in
    another order)."""
    r = run_mpi_script(ROOT / "tests" / "rank_agreement.py", ["0.1"], ranks=3)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["ranks"] == 3 and res["same_particles"]
    assert min(res["owned_per_rank"]) > 0, res  # every rank holds a slab
    assert res["steps"][0] == res["steps"][1]
    assert res["max_position_difference_m"] < 1e-12, res  # measured 2.8e-14 m
