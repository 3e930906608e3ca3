"""The committed validation reports (docs/validation.md, and docs/validation_full.md once a
``validate --full`` run has written it) against the code and the cases: their reference and band
columns are ``TARGETS``, every case file they name is in runs/, every plot they show is beside
them, and each report is what the renderer makes from its JSON record. Each check is also shown
to catch a tampered copy. Reads files only: no run."""
import copy
import json
import re
from pathlib import Path

import pytest

from isph_mpi.checks import validate

pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
REPORTS = ["validation.md", "validation_full.md"]


def committed(name):
    """``(markdown, record)`` of a committed report; skips the full one until it is committed."""
    md = DOCS / name
    if not md.is_file():
        pytest.skip(f"docs/{name} is not committed (validate --full takes hours on 2 cores)")
    return md.read_text(), json.loads(md.with_suffix(".json").read_text())


def sections(md):
    """``{section title: [table rows as lists of cells]}`` of a report's markdown."""
    out, title = {}, None
    for line in md.splitlines():
        if line.startswith("## "):
            title = line[3:]
            out[title] = []
        elif title and line.startswith("| ") and not line.startswith("|---"):
            out[title].append([c.strip() for c in line.strip()[1:-1].split(" | ")])
    return out


def target_mismatches(md, record):
    """Where the report's reference and band columns are not ``TARGETS``: the targets table at
    its end, and every scored row of every case (a row with ``per_row`` shows the measured value
    it is compared with, so only its band is checked there)."""
    bad = []
    tables = sections(md)
    shown = {r[0].strip("`"): (r[1], r[2]) for r in tables.get("The targets", [])[1:]}
    want = {k: (t.reference, t.band or "(reported)") for k, t in validate.TARGETS.items()}
    bad += [f"targets table, {k}: {shown.get(k)} against {want.get(k)}"
            for k in sorted(set(shown) | set(want)) if shown.get(k) != want.get(k)]
    if record["targets"] != validate.targets_record():
        bad.append("the JSON record's targets are not TARGETS")
    for name, item in record["items"].items():
        rows = tables.get(item["title"])
        if rows is None:
            bad.append(f"{name}: no section '{item['title']}'")
            continue
        body = rows[1:]  # below the header
        if [r[0] for r in body] != [r["quantity"] for r in item["rows"]]:
            bad.append(f"{name}: the report's rows are not the record's")
            continue
        for cells, row in zip(body, item["rows"]):
            key = row.get("key")
            if key is None:
                if row["ok"] is not None and "safety valve" not in row["quantity"]:
                    bad.append(f"{name}, {row['quantity']}: scored without a TARGETS key")
                continue
            if key == validate.REACHED:
                continue
            t = validate.TARGETS.get(key)
            if t is None:
                bad.append(f"{name}, {row['quantity']}: key {key} is not in TARGETS")
                continue
            if cells[3] != t.band:
                bad.append(f"{name}, {row['quantity']}: band '{cells[3]}' against TARGETS '{t.band}'")
            if not t.per_row and cells[2] != t.reference:
                bad.append(f"{name}, {row['quantity']}: reference '{cells[2]}' against TARGETS '{t.reference}'")
            if t.per_row and not cells[2]:
                bad.append(f"{name}, {row['quantity']}: no reference")
    return bad


def missing_files(md, report_dir):
    """Case files the report names that are not in runs/, and plots it shows that are not beside it."""
    cases = sorted(set(re.findall(r"runs/([\w.-]+\.toml)", md)))
    bad = [f"runs/{c}" for c in cases if not (ROOT / "runs" / c).is_file()]
    bad += [f for f in re.findall(r"!\[[^]]*\]\(([^)]+)\)", md) if not (report_dir / f).is_file()]
    return bad


def own_spacing_mismatches(record):
    """Where a quick record's figures at the full spacing are not :data:`validate.AT_OWN_SPACING`,
    or one of them does not name exactly one row."""
    bad = []
    for name, item in record["items"].items():
        got = item.get("at_own_spacing")
        want = validate.own_spacing_record(name) if record["mode"] == "quick" else None
        if got != want:
            bad.append(f"{name}: at_own_spacing {got} against the code's {want}")
        for f in (got or {}).get("figures", []):
            n = sum(f["row"] in r["quantity"] for r in item["rows"])
            if n != 1:
                bad.append(f"{name}: '{f['row']}' names {n} rows")
    return bad


@pytest.mark.parametrize("name", REPORTS)
def test_reference_and_band_columns_are_the_targets(name):
    md, record = committed(name)
    assert target_mismatches(md, record) == []


@pytest.mark.parametrize("name", REPORTS)
def test_named_cases_and_plots_exist(name):
    md, record = committed(name)
    assert re.findall(r"runs/[\w.-]+\.toml", md), "the report names no case file"
    assert missing_files(md, DOCS) == []
    assert own_spacing_mismatches(record) == []


@pytest.mark.parametrize("name", REPORTS)
def test_report_is_rendered_from_its_record(name):
    md, record = committed(name)
    assert record["format"] == validate.RECORD_FORMAT
    assert md == validate.render_report(record), f"docs/{name} differs from its JSON: python -m isph_mpi " \
        f"validate --render docs/{Path(name).with_suffix('.json')}"


def test_report_has_a_summary_captions_and_a_precondition():
    """The quick report: a summary first, the end time counted apart from the scored figures,
    a caption under every plot, and a section without a plot says so."""
    md, record = committed("validation.md")
    assert md.index("## Summary") < min(md.index(f"## {it['title']}") for it in record["items"].values())
    rows = [r for it in record["items"].values() for r in it["rows"]]
    scored = [r for r in rows if r["ok"] is not None and r["key"] != validate.REACHED]
    n_scored, n_met = len(scored), sum(r["ok"] is True for r in scored)
    assert n_scored < sum(r["ok"] is not None for r in rows)  # the end times are not among them
    assert f"Targets met: {n_met} of {n_scored} scored figures." in md
    assert "reached (precondition)" in md
    lines = md.splitlines()
    plots = [i for i, line in enumerate(lines) if line.startswith("![")]
    assert plots and all(lines[i + 2].startswith("*") and lines[i + 2].endswith("*") for i in plots)
    for it in record["items"].values():
        if not it["figures"]:
            assert f"No plot: {it['no_plot']}" in md


def test_checks_catch_a_tampered_copy(tmp_path):
    """Each check fails on a copy with a changed band, a changed reference, a case file that is not
    in runs/, a plot that is missing, a changed figure at the full spacing, or a hand-edited report."""
    md, record = committed("validation.md")
    assert target_mismatches(md.replace("| <= 1e-5 |", "| <= 1e-4 |", 1), record)
    assert target_mismatches(md.replace("| MPS 1996 |", "| MPS |", 1), record)
    assert target_mismatches(md.replace("| `bp04.fast_share` |  | <= 0.1 % |", "| `bp04.fast_share` |  | <= 1 % |"),
                             record)
    assert missing_files(md.replace("runs/hydrostatic.toml", "runs/no_such_case.toml"), DOCS)
    assert missing_files(md, tmp_path)  # the plots are not beside a report in another folder
    changed = copy.deepcopy(record)
    changed["items"]["bp04"]["at_own_spacing"]["figures"][0]["value"] = "9.9 %"
    assert own_spacing_mismatches(changed)
    changed = copy.deepcopy(record)
    changed["items"]["still_tank"]["rows"][0]["model"] = "0.25"
    assert validate.render_report(changed) != md


def test_render_command_rewrites_the_report(tmp_path):
    """``validate --render JSON --report MD`` writes what the renderer makes and runs nothing;
    a file that is not a record is one line and exit 2."""
    from conftest import run_isph

    md, _ = committed("validation.md")
    out = tmp_path / "v.md"
    r = run_isph(["validate", "--render", DOCS / "validation.json", "--report", out])
    assert r.returncode == 0, r.stdout + r.stderr
    assert out.read_text() == md
    bad = tmp_path / "bad.json"
    bad.write_text("{\"mode\": \"quick\"}\n")
    r = run_isph(["validate", "--render", bad, "--report", tmp_path / "w.md"])
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--render" in r.stderr, r.stderr
    assert not (tmp_path / "w.md").exists()


def test_merge_puts_rerun_items_into_the_record_and_notes_them(tmp_path):
    """``validate --quick --only still_tank --merge WHY``: the still tank is run again and put
    into the record of ``--report`` in place of its own; every other item, the date and the wall
    time stay as they were; the re-run (its items, code, reason) is noted and printed under the
    heading, and the report is its record's rendering. Without --only, with a record of the
    other mode, or with no record: one line, exit 2, nothing run or written."""
    from conftest import run_isph

    md, record = committed("validation.md")
    report = tmp_path / "validation.md"
    report.with_suffix(".json").write_text(json.dumps(record))
    r = run_isph(["validate", "--quick", "--only", "still_tank", "--merge", "a test of the merge", "--report", report,
                  "--out", tmp_path / "runs"])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    merged = json.loads(report.with_suffix(".json").read_text())
    assert list(merged["items"]) == list(record["items"])
    for name in record["items"]:
        if name != "still_tank":
            assert merged["items"][name] == record["items"][name], name
    assert [r_["quantity"] for r_ in merged["items"]["still_tank"]["rows"]] == \
        [r_["quantity"] for r_ in record["items"]["still_tank"]["rows"]]
    assert merged["date"] == record["date"] and merged["wall_seconds"] == record["wall_seconds"]
    last = merged["reruns"][-1]
    assert last["items"] == ["still_tank"] and last["why"] == "a test of the merge"
    assert merged["reruns"][:-1] == record.get("reruns", [])
    text = report.read_text()
    assert text == validate.render_report(merged) and "Re-run with `--only still_tank`" in text
    assert all((tmp_path / f["file"]).is_file() for f in merged["items"]["still_tank"]["figures"])
    before = report.read_text()
    for args in (["--merge", "why"], ["--full", "--only", "still_tank", "--merge", "why"],
                 ["--only", "still_tank", "--merge", "why", "--report", tmp_path / "none" / "v.md"]):
        r = run_isph(["validate", *args] + ([] if "--report" in args else ["--report", report]))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--merge" in r.stderr, r.stderr
    assert report.read_text() == before and not (tmp_path / "none").exists()
