"""ParaView's own reader opens a 2-rank run: the .pvd is one time series with the right number of
steps, points and point arrays, fluid / walls / slide separate by ``kind``, and the provenance
in the field data (serial session: starts mpirun and pvpython)."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from conftest import ROOT
from test_output import FIELDS

PVPYTHON = shutil.which("pvpython")
MPIRUN = shutil.which("mpirun.mpich") or shutil.which("mpirun")


@pytest.mark.serial
@pytest.mark.skipif(PVPYTHON is None, reason="pvpython not found: Debian's python3-paraview is not installed "
                    "(tools/setup.sh installs it unless ISPH_NO_PARAVIEW=1)")
def test_pvpython_reads_the_run(tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([MPIRUN, "-n", "2", sys.executable, "-m", "isph_mpi", str(ROOT / "runs" / "heinrich1992.toml"),
                        "--out", str(out), "--spacing", "0.05", "--end-time", "0.3", "--quiet"],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    # pvpython is its own Python with its own MPI: keep the project's environment out of it
    pv_env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PMI", "MPI", "HYDRA", "VIRTUAL_ENV"))}
    r = subprocess.run([PVPYTHON, str(ROOT / "postprocess" / "paraview_parts.py"), str(out), "--json"],
                       env=pv_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    info = json.loads(r.stdout.strip().splitlines()[-1])
    assert info["n_steps"] == 4 and info["times"] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert set(info["point_arrays"]) == FIELDS
    assert info["n_points"] == summary["n_particles"]
    parts = info["parts"]
    assert parts["fluid"] == summary["n_fluid"]
    assert parts["walls"] > 0 and parts["slide"] > 0 and parts["walls"] + parts["slide"] == summary["n_boundary"]
    fd = info["field_data"]
    prov = summary["provenance"]
    assert fd["git_hash"] == prov["git_hash"] and fd["case_sha256"] == prov["case_sha256"]
    assert fd["n_ranks"] == 2 and "-ppe_ksp_type cg" in fd["petsc_options"]
    assert fd["TimeValue"] == pytest.approx(0.3)
