"""The scoring in postprocess/: bp11_compare.py (RMS, R^2, leading waves, best shift, the record
offset) and convergence.py (pairwise RMS differences, crests, the summary of a killed run), on
fake data and fake run folders whose answers are known exactly or in closed form (no runs)."""
import json
import math
import sys

import numpy as np
import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "postprocess"))
import bp11_compare  # noqa: E402
import convergence  # noqa: E402

from test_analysis import _overlap  # noqa: E402  (closed-form integrals of Gaussian products)

# record pulses (mm, file time s, sigma s): g1 a trough then a crest, g2 the same later
G1 = ((-4.0, 0.5, 0.1), (3.0, 1.0, 0.15))
G2 = ((-3.0, 0.9, 0.1), (2.0, 1.3, 0.15))


def _wave(pulses, t):
    return sum(a * np.exp(-((t - t0) / s) ** 2) for a, t0, s in pulses)


def _write_gauges(path, names, t, columns):
    """gauges.csv as a run writes it (provenance comment, header), values written exactly."""
    lines = ["# fake run", ",".join(["time_s"] + [f"{n}_eta_m" for n in names])]
    lines += [",".join(repr(float(v)) for v in row) for row in np.column_stack([t, *columns])]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture
def bp11_folders(tmp_path):
    """A record W*.dat (file times -2.5 .. 3 s every 0.05 s, mm, as the NTHMP file) and a model
    folder sampled every 2 ms in m: g1 the record at the published alignment (file time +
    0.064 s), g2 0.8 times the record at that alignment."""
    data = tmp_path / "data"
    data.mkdir()
    tf = np.round(np.arange(-2.5, 3.0001, 0.05), 4)
    np.savetxt(data / "W_fake.dat", np.column_stack([tf, _wave(G1, tf), _wave(G2, tf)]), fmt="%10.4f %12.8f %12.8f")
    tm = np.round(np.arange(0.0, 2.2001, 0.002), 6)
    off = bp11_compare.RECORD_OFFSET_S
    _write_gauges(tmp_path / "model" / "gauges.csv", ("g1", "g2"), tm,
                  [1e-3 * _wave(G1, tm - off), 0.8e-3 * _wave(G2, tm - off)])
    return data, tmp_path / "model", tf


def _sums(pulses, tau, dt, n):
    """Closed-form sums over samples every dt of a pulse train p: sum (p(t - tau) - p(t))^2,
    sum p^2 and sum (p - mean)^2 (the sums are the integrals / dt: smooth pulses)."""
    def overlap(tau):
        return sum(a * b * math.sqrt(math.pi) * s * r / math.sqrt(s * s + r * r)
                   * math.exp(-(ti - tj - tau) ** 2 / (s * s + r * r))
                   for a, ti, s in pulses for b, tj, r in pulses)

    total = sum(a * s * math.sqrt(math.pi) for a, _, s in pulses) / dt
    return (2 * overlap(0.0) - 2 * overlap(tau)) / dt, overlap(0.0) / dt, overlap(0.0) / dt - total * total / n


def test_overlap_helpers_agree():
    """The two closed forms (this file's and test_analysis's) are the same integrals."""
    from test_analysis import PULSES

    assert _sums(PULSES, 0.06, 1.0, 1)[0] == pytest.approx(2 * _overlap(0.0) - 2 * _overlap(0.06), rel=1e-14)


def test_bp11_scores_in_the_published_and_file_alignments(bp11_folders):
    """Published alignment (record at file time + 0.064 s): g1 scores RMS 0, R^2 1, both
    leading waves on time at the measured amplitude, best shift 0; g2 (0.8 x the record):
    RMS 0.2 RMS(record), R^2 = 1 - 0.04 sum d^2/SS_tot in closed form, trough +20 %
    (shallower), crest -20 %. File alignment (offset 0): the same model is 0.064 s late, the
    leading waves 0.064 s late, RMS and R^2 of a 0.064 s delay in closed form, best shift
    0.065 s (the 5 ms step nearest 0.064 s). Closed forms matched to 9e-9 (the record written
    with 8 decimals, as the NTHMP file has 4), bound 1e-7."""
    data, model, tf = bp11_folders
    res = bp11_compare.compare(model, data, t_end=2.0)
    assert res["record_offset_s"] == 0.064 and res["t_range_s"] == [0.0, 2.0]
    assert set(res["alignments"]) == {"file", "published"}
    assert res["gauges"] == res["alignments"]["published"]["gauges"]
    pub, raw = res["alignments"]["published"]["gauges"], res["alignments"]["file"]["gauges"]
    dt = 0.05
    n_pub = int(np.sum((tf + 0.064 >= 0.0) & (tf + 0.064 <= 2.0)))
    n_raw = int(np.sum((tf >= 0.0) & (tf <= 2.0)))
    assert (n_pub, n_raw) == (40, 41)

    g1 = pub["g1"]
    assert g1["units"] == "mm" and g1["rms"] < 1e-8 and g1["r2"] == pytest.approx(1.0, abs=1e-12)  # 8 decimals in W
    assert g1["best_shift_s"] == pytest.approx(0.0, abs=1e-9)
    for name, (a, t0, _) in (("leading_trough", G1[0]), ("leading_crest", G1[1])):
        assert g1[name]["measured"] == pytest.approx((t0 + 0.064, float(_wave(G1, t0))), abs=1e-8)
        assert g1[name]["measured"][1] == pytest.approx(a, rel=2e-5)  # the other pulse's tail: 1.1e-5
        assert g1[name]["time_error_s"] == pytest.approx(0.0, abs=1e-9)
        assert g1[name]["amplitude_error"] == pytest.approx(0.0, abs=1e-9)

    g2 = pub["g2"]
    _, sum_d2, ss_tot = _sums(G2, 0.0, dt, n_pub)
    assert g2["rms"] == pytest.approx(0.2 * math.sqrt(sum_d2 / n_pub), rel=1e-7)
    assert g2["r2"] == pytest.approx(1.0 - 0.04 * sum_d2 / ss_tot, rel=1e-7)
    assert g2["max_abs_measured"] == pytest.approx(-float(_wave(G2, 0.9)), abs=1e-8)  # 2.998: the crest's tail
    assert g2["leading_trough"]["amplitude_error"] == pytest.approx(0.2, rel=1e-7)
    assert g2["leading_crest"]["amplitude_error"] == pytest.approx(-0.2, rel=1e-7)

    g1 = raw["g1"]
    ss_res, _, ss_tot = _sums(G1, 0.064, dt, n_raw)
    print(f"file alignment g1: RMS {g1['rms']:.6f} mm (closed form {math.sqrt(ss_res / n_raw):.6f}), "
          f"R^2 {g1['r2']:.6f} ({1 - ss_res / ss_tot:.6f}), best shift {g1['best_shift_s']:.3f} s")
    assert g1["rms"] == pytest.approx(math.sqrt(ss_res / n_raw), rel=1e-7)
    assert g1["r2"] == pytest.approx(1.0 - ss_res / ss_tot, rel=1e-7)
    assert g1["best_shift_s"] == pytest.approx(0.065, abs=1e-9)
    for name in ("leading_trough", "leading_crest"):
        assert g1[name]["time_error_s"] == pytest.approx(0.064, abs=1e-9)
        assert g1[name]["amplitude_error"] == pytest.approx(0.0, abs=1e-9)


def test_bp11_given_record_offset(bp11_folders):
    """An offset that is neither 0 nor the published one is scored as ``given`` and chosen:
    with the record at file time + 0.1 s the model (at + 0.064 s) is 0.036 s early."""
    data, model, _ = bp11_folders
    res = bp11_compare.compare(model, data, t_end=2.0, record_offset=0.1)
    assert set(res["alignments"]) == {"file", "published", "given"}
    assert res["alignments"]["given"]["record_offset_s"] == 0.1
    assert res["gauges"] == res["alignments"]["given"]["gauges"]
    for g in res["gauges"].values():
        assert g["best_shift_s"] == pytest.approx(-0.035, abs=1e-9)  # the 5 ms step nearest -0.036 s
        for name in ("leading_trough", "leading_crest"):
            assert g[name]["time_error_s"] == pytest.approx(-0.036, abs=1e-9)


# ---------------------------------------------------------------------------------------------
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
