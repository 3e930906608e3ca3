"""docs/case_reference.md is what ``python -m isph_mpi keys`` writes from the schema, and it lists
every key the schema accepts; its examples are one valid case."""
import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT
from isph_mpi.model import reference
from isph_mpi.model.case import Key, parse_case

pytestmark = pytest.mark.serial

DOC = ROOT / "docs" / "case_reference.md"
FIX = "regenerate it: python -m isph_mpi keys --out docs/case_reference.md"


def _keys(argv, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "isph_mpi", "keys", *argv], env=env, capture_output=True,
                          text=True, timeout=120, **kw)


def _missing(text, sections):
    """The ``section.key`` of ``sections`` that have no row in their section of ``text``."""
    parts = re.split(r"^## `\[{1,2}([a-z_]+)\]{1,2}`$", text, flags=re.M)
    found = {parts[i]: parts[i + 1] for i in range(1, len(parts) - 1, 2)}
    return [f"{name}.{key}" for name, spec in sections.items() for key in spec
            if not re.search(rf"^\| `{key}` \|", found.get(name, ""), flags=re.M)]


def test_committed_reference_is_what_keys_writes(tmp_path):
    """The command's stdout and its --out file are the text of the committed file."""
    r = _keys([])
    assert r.returncode == 0 and r.stderr == "", r.stderr
    committed = DOC.read_text(encoding="utf-8")
    assert r.stdout == committed, f"docs/case_reference.md differs from the schema; {FIX}"
    out = tmp_path / "ref.md"
    r = _keys(["--out", out])
    assert r.returncode == 0 and out.read_text(encoding="utf-8") == committed, r.stderr


def test_every_schema_key_is_in_the_reference():
    missing = _missing(DOC.read_text(encoding="utf-8"), reference.sections())
    assert not missing, f"keys in the schema but not in docs/case_reference.md: {missing}; {FIX}"


def test_a_key_added_to_the_schema_is_found_missing():
    """The check above fails when the schema gains a key the file does not list."""
    sections = reference.sections()
    grown = {**sections, "time": {**sections["time"], "pause_s": Key(float, 0.0, None, "a time in s", "A pause.")}}
    assert _missing(DOC.read_text(encoding="utf-8"), grown) == ["time.pause_s"]


def test_every_key_has_a_sentence_and_every_check_says_what_it_allows():
    for name, spec in reference.sections().items():
        assert reference.SECTION_DOCS[name].endswith("."), name
        for key, k in spec.items():
            assert k.doc and k.doc[0].isupper() and k.doc.endswith("."), f"{name}.{key}: {k.doc!r}"
            assert k.check is None or getattr(k.check, "allowed", ""), f"{name}.{key}: a check without .allowed"


def test_fluid_side_is_explained():
    text = DOC.read_text(encoding="utf-8")
    row = next(line for line in text.splitlines() if line.startswith("| `fluid_side` |"))
    assert "first point to its last" in row and '"left"' in row
    assert "**Walls and `fluid_side`.**" in text


def test_examples_are_one_valid_case():
    """Each section's example uses that section's keys only, and together they make a case that
    parses (a wedge in a 1 m deep flume)."""
    assert set(reference.EXAMPLES) == set(reference.ORDER)
    case = parse_case("\n\n".join(reference.EXAMPLES[name] for name in reference.ORDER), ROOT / "case.toml")
    assert case.name == "my_slide" and len(case.slides) == 1 and case.initial_wave is not None
    assert [g.name for g in case.gauges] == ["g3", "g4", "g5"]


def test_keys_refuses_a_folder(tmp_path):
    r = _keys(["--out", tmp_path])
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "--out" in r.stderr and "is a folder" in r.stderr, r.stderr
