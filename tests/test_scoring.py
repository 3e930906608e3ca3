"""The scoring in postprocess/: convergence.py (pairwise RMS differences, crests, the summary of
a killed run), on fake run folders whose answers are known exactly (no runs)."""
import json
import math
import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "postprocess"))
import convergence  # noqa: E402



def _write_gauges(path, names, t, columns):
    """gauges.csv as a run writes it (provenance comment, header), values written exactly."""
    lines = ["# fake run", ",".join(["time_s"] + [f"{n}_eta_m" for n in names])]
    lines += [",".join(repr(float(v)) for v in row) for row in np.column_stack([t, *columns])]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def _crest(t, a, t0, s):
    return a * np.exp(-((t - t0) / s) ** 2)


def _fake_run(folder, dx, dt, t_last, g3, g4, order=("g3", "g4"), summary=True, n_particles=1000):
    t = np.round(np.arange(0.0, t_last + 1e-9, dt), 6)
    cols = {"g3": g3(t), "g4": g4(t)}
    _write_gauges(folder / "gauges.csv", order, t, [cols[n] for n in order])
    if summary:
        (folder / "summary.json").write_text(json.dumps({"spacing_m": dx, "n_particles": n_particles,
                                                          "wall_seconds": 12.5, "t_end": t_last}))
    return folder


def _killed_run(folder, dx_argv, spacing_in_case=0.05):
    """What a killed run leaves: its case file, provenance (the command line) and a complete
    checkpoint, no summary.json."""
    (folder / "case.toml").write_text(f"[particles]\nspacing_m = {spacing_in_case}\n")
    (folder / "provenance.json").write_text(json.dumps({"command": ["isph_mpi/__main__.py", "case.toml",
                                                                    *dx_argv, "--quiet"]}))
    ck = folder / "checkpoints" / "step_00000100"
    ck.mkdir(parents=True)
    (ck / "rank_0000.h5").write_bytes(b"")
    (ck / "checkpoint.json").write_text(json.dumps({"format": 1, "step": 100, "n_ranks": 1, "t": 1.6,
                                                    "simulation": {"n_fluid": 3000, "n_boundary": 500}}))


@pytest.fixture
def three_runs(tmp_path):
    """dx 4, 2, 1 cm. coarse: g3 a 5 cm crest at 1 s, g4 a 4 cm crest at 1.3 s, every 0.02 s,
    and after 1.7 s (beyond t_end = 1.5 s) a 1 m bump that must not count; medium, every
    0.01 s: g3 + 2 mm, g4 x 1.1; fine, killed at 1.6 s, every 0.005 s, its columns in the other
    order: g3 + 2.5 mm, g4 x 1.1. The coarse samples are samples of the finer runs (exact)."""
    def f3(t):
        return _crest(t, 0.05, 1.0, 0.1)

    def f4(t):
        return _crest(t, 0.04, 1.3, 0.12)

    coarse = _fake_run(tmp_path / "c", 0.04, 0.02, 2.0, lambda t: f3(t) + (t > 1.7), f4, n_particles=1000)
    medium = _fake_run(tmp_path / "m", 0.02, 0.01, 2.0, lambda t: f3(t) + 0.002, lambda t: 1.1 * f4(t),
                       n_particles=4000)
    fine = _fake_run(tmp_path / "f", 0.01, 0.005, 1.6, lambda t: f3(t) + 0.0025, lambda t: 1.1 * f4(t),
                     order=("g4", "g3"), summary=False)
    return coarse, medium, fine, f4


@pytest.mark.parametrize("argv", [["--spacing", "0.01"], ["--spacing=0.01"]])
def test_convergence_table(three_runs, argv):
    """Pairwise RMS differences over 0 <= t <= 1.5 s on the coarser run's samples: g3 2 mm and
    0.5 mm exactly, g4 0.1 RMS(g4 coarse) and 0; the crests of both runs of a pair at the
    coarser samples; the killed run's spacing from its command line (either spelling of the
    option), particles from its checkpoint, t reached from its last gauge sample."""
    coarse, medium, fine, f4 = three_runs
    _killed_run(fine, argv)
    res = convergence.table([coarse, medium, fine], 1.5)
    assert res["dx_m"] == [0.04, 0.02, 0.01]
    assert res["t_reached_s"] == [2.0, 2.0, 1.6]
    assert res["wall_seconds"][:2] == [12.5, 12.5] and math.isnan(res["wall_seconds"][2])
    p0, p1 = res["pairs"]
    assert (p0["coarse"], p0["fine"]) == ({"dx_m": 0.04, "particles": 1000}, {"dx_m": 0.02, "particles": 4000})
    assert p1["fine"] == {"dx_m": 0.01, "particles": 3500}
    assert set(p0["gauges"]) == set(p1["gauges"]) == {"g3", "g4"}
    t = np.round(np.arange(0.0, 1.5 + 1e-9, 0.02), 6)
    assert p0["gauges"]["g3"]["rms_difference_m"] == pytest.approx(0.002, rel=1e-7)
    assert p0["gauges"]["g4"]["rms_difference_m"] == pytest.approx(0.1 * math.sqrt(np.mean(f4(t) ** 2)), rel=1e-7)
    assert p1["gauges"]["g3"]["rms_difference_m"] == pytest.approx(0.0005, rel=1e-7)
    assert p1["gauges"]["g4"]["rms_difference_m"] == pytest.approx(0.0, abs=1e-12)
    assert p0["gauges"]["g3"]["crest_coarse"] == pytest.approx((1.0, 0.05), rel=1e-12)
    assert p0["gauges"]["g3"]["crest_fine"] == pytest.approx((1.0, 0.052), rel=1e-12)
    assert p0["gauges"]["g4"]["crest_fine"] == pytest.approx((1.3, 0.044), rel=1e-12)
    assert p1["gauges"]["g3"]["crest_fine"] == pytest.approx((1.0, 0.0525), rel=1e-12)
