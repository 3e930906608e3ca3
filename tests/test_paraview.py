"""ParaView's own reader opens a 2-rank run: the .pvd is one time series with the right number of
steps, points and point arrays, fluid / walls / slide separate by ``kind``, the provenance in
the field data, and ``--png`` renders the last step off-screen (serial session: starts mpirun
and pvpython)."""
import json

import numpy as np
import pytest

from conftest import ROOT, needs_pvpython, run_script
from isph_mpi.model.case import load_case
from test_output import FIELDS


def check_png(path, size=None):
    """``path`` is a PNG (signature, header) that shows something: returns its pixels (h, w, c)."""
    import matplotlib.image

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", path
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if size:
        assert (width, height) == tuple(size)
    img = matplotlib.image.imread(path)
    assert img.shape[:2] == (height, width)
    rgb = np.round(img[..., :3] * 255).astype(int).reshape(-1, 3)
    assert len(np.unique(rgb, axis=0)) > 20, f"{path}: (almost) one colour"
    return img


@pytest.mark.serial
@needs_pvpython
def test_pvpython_reads_the_run_and_draws_it(heinrich_run, tmp_path):
    out = heinrich_run
    summary = json.loads((out / "summary.json").read_text())
    png = tmp_path / "parts.png"
    r = run_script("paraview_parts.py", [out, "--json", "--png", png])
    assert r.returncode == 0, r.stderr[-3000:]
    info = json.loads(r.stdout.strip().splitlines()[-1])
    case = load_case(ROOT / "runs" / "heinrich1992.toml").with_overrides(end_s=summary["t_end"])
    assert info["times"] == pytest.approx(case.snapshot_times())
    assert set(info["point_arrays"]) == FIELDS
    assert info["n_points"] == summary["n_particles"]
    parts = info["parts"]
    assert parts["fluid"] == summary["n_fluid"]
    assert parts["walls"] > 0 and parts["slide"] > 0 and parts["walls"] + parts["slide"] == summary["n_boundary"]
    fd = info["field_data"]
    prov = summary["provenance"]
    assert fd["git_hash"] == prov["git_hash"] and fd["case_sha256"] == prov["case_sha256"]
    assert fd["n_ranks"] == 2 and "-ppe_ksp_type cg" in fd["petsc_options"]
    assert fd["TimeValue"] == pytest.approx(summary["t_end"])
    img = check_png(png, size=(1600, 600))
    # the fluid is drawn in the colour map (blue to red), the walls grey, on ParaView's background
    rgb = img[..., :3].reshape(-1, 3)
    coloured = np.abs(rgb[:, 2] - rgb[:, 0]) > 0.25
    assert coloured.sum() > 2000, coloured.sum()
