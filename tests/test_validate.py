"""``python -m isph_mpi validate``: its bad inputs, and one item run end to end into a report."""
import json

import pytest

from conftest import run_isph


@pytest.mark.serial
@pytest.mark.parametrize("args, key", [
    (["--ranks", "99"], "--ranks"),
    (["--quick", "--full"], "--full"),
    (["--only", "no_such_item"], "--only"),
])
def test_bad_options(tmp_path, args, key):
    r = run_isph(["validate", *args, "--out", tmp_path / "runs", "--report", tmp_path / "v.md"])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], r.stderr
    assert not (tmp_path / "v.md").exists()


@pytest.mark.serial
def test_out_is_a_file(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("results\n")
    r = run_isph(["validate", "--only", "still_tank", "--out", f, "--report", tmp_path / "v.md"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--out" in r.stderr, r.stderr
    assert f.read_text() == "results\n"


@pytest.mark.serial
def test_still_tank_report(tmp_path):
    """The still-tank item on 2 ranks: the report holds its table, the JSON its figures, and the
    figures are the physics (hydrostatic to a pascal, at rest, no volume change)."""
    report = tmp_path / "docs" / "validation.md"
    r = run_isph(["validate", "--quick", "--only", "still_tank", "--ranks", "2", "--out", tmp_path / "runs",
                  "--report", report], timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    text = report.read_text()
    assert "# Validation report (quick)" in text and "| quantity | isph_mpi | reference | target | met |" in text
    rows = json.loads(report.with_suffix(".json").read_text())["items"]["still_tank"]["rows"]

    def row(prefix):
        (found,) = [r for r in rows if r["quantity"].startswith(prefix)]
        return found

    rms = row("RMS of p - rho g (H - y)")
    assert rms["ok"] is True and float(rms["model"]) < 1.0, rms
    assert row("largest speed at the end")["ok"] is True
    assert row("fluid volume change")["ok"] is True
    assert all(row["ok"] is not False for row in rows), rows
