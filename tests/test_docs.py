"""The documents name only what the repository holds, and the README stays short.

Walked: ``README.md``, ``docs/*.md``, ``docs/notes/*.md``, the comments of ``runs/*.toml`` and
``tests/data/README.md``. What counts as a name of the repository's own (each must exist):

* a path that starts with one of the repository's folders, ``isph_mpi/``, ``docs/``, ``runs/``,
  ``tests/``, ``postprocess/``, ``tools/``, ``bench_results/`` or ``.ci/``, written anywhere in
  the text (backticked or not); a ``*`` in it is a glob that must match at least one file;
* a module path relative to the package, ``physics/ppe.py`` and the like (the docs' shorthand for
  ``isph_mpi/physics/ppe.py``);
* a bare file name ending in ``.py``, ``.md`` or ``.sh`` (``solver.py``, ``DESIGN.md``): some file
  of the repository must have that name;
* the target of a relative Markdown link ``[text](target)``, from the linking file's folder;
* in ``tests/data/README.md``, a backticked folder (``name/``) or glob (``nthmp_bp04_*``): a
  folder of ``tests/data/`` or of one of its data sets.

Not checked, by rule: what a run writes. Those paths start with ``output/`` or with a capitalised
placeholder (``OUT/``, ``DIR/``, ``RUN_A``), or are bare names of other kinds (``summary.json``,
``gauges.csv``, ``case.toml``, ``particles.pvd``); a path that runs on into a placeholder
(``docs/notes/<topic>.md``, ``...``) is a pattern, not a name.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.serial

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = ("isph_mpi", "docs", "runs", "tests", "postprocess", "tools", "bench_results", ".ci")
PACKAGE_PARTS = ("physics", "parallel", "io", "model", "simulation", "checks")
README_MAX_LINES = 200

_EDGE = r"(?<![\w./~\-])"  # not inside a longer path, a URL or a dotted name
_PATH = re.compile(_EDGE + r"((?:%s)/[\w.*/\-]*)" % "|".join(re.escape(f) for f in FOLDERS))
_MODULE = re.compile(_EDGE + r"((?:%s)/[\w/]+\.py)\b" % "|".join(PACKAGE_PARTS))
_BARE = re.compile(_EDGE + r"([\w\-]+\.(?:py|md|sh))\b(?![/\w])")
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_DATA_NAME = re.compile(r"`([\w.\-]+/|[\w.\-]*\*[\w.*\-]*/?)`")
DATA = ROOT / "tests" / "data"
_PLACEHOLDER_NEXT = ("<", "{", "[", "...")
_SKIP_DIRS = {".git", ".venv", "output", "__pycache__", ".pytest_cache"}


def _repo_file_names():
    """The name of every file and folder of the checkout (not the environment, git or run output)."""
    names = set()
    for folder, subfolders, files in os.walk(ROOT):
        subfolders[:] = [d for d in subfolders if d not in _SKIP_DIRS]
        names.update(subfolders)
        names.update(files)
    return names


def documents():
    """(path, text) of every walked document; for a case file, its comments only."""
    docs = [ROOT / "README.md", ROOT / "tests" / "data" / "README.md"]
    docs += sorted((ROOT / "docs").glob("*.md")) + sorted((ROOT / "docs" / "notes").glob("*.md"))
    out = [(p, p.read_text(encoding="utf-8")) for p in docs if p.exists()]
    for case in sorted((ROOT / "runs").glob("*.toml")):
        comments = [line[line.index("#") + 1:] for line in case.read_text(encoding="utf-8").splitlines()
                    if "#" in line]
        out.append((case, "\n".join(comments)))
    return out


def _exists(rel):
    rel = rel.rstrip("/")
    if "*" in rel:
        return any(ROOT.glob(rel))
    return (ROOT / rel).exists()


def names_in(path, text, file_names):
    """The repository names in ``text`` (of the document at ``path``) that do not exist, as
    ``(line number, name)``."""
    missing = []

    def miss(number, name):
        if (number, name) not in missing:
            missing.append((number, name))

    for number, line in enumerate(text.splitlines(), start=1):
        for m in _PATH.finditer(line):
            name = m.group(1).rstrip(".,:;")
            after = line[m.end():]
            if after.startswith(_PLACEHOLDER_NEXT) or name.endswith("_"):
                continue
            if not _exists(name):
                miss(number, name)
        for m in _MODULE.finditer(line):
            if not (ROOT / "isph_mpi" / m.group(1)).exists():
                miss(number, m.group(1))
        for m in _BARE.finditer(line):
            if m.group(1) not in file_names:
                miss(number, m.group(1))
        if path == DATA / "README.md":
            for m in _DATA_NAME.finditer(line):
                name = m.group(1).rstrip("/")
                if not (any(DATA.glob(name)) or any(DATA.glob("*/" + name))):
                    miss(number, m.group(1))
        if path.suffix == ".md":
            for m in _LINK.finditer(line):
                target = m.group(1).split("#", 1)[0]
                if not target or re.match(r"^[a-z]+:", target):
                    continue
                if not (path.parent / target).exists():
                    miss(number, target)
    return missing


def test_documents_name_only_files_that_exist():
    file_names = _repo_file_names()
    problems = []
    for path, text in documents():
        for number, name in names_in(path, text, file_names):
            problems.append(f"{path.relative_to(ROOT)}:{number}: {name}")
    assert not problems, "documents name files that are not in the repository:\n" + "\n".join(problems)


def test_the_checker_finds_a_missing_name():
    file_names = _repo_file_names()
    text = ("See docs/method.md, `isph_mpi/solver.py`, DESIGN.md section 2, physics/ppe.py,\n"
            "tests/data/nthmp_bp01_*, [the report](validation_old.md) and output/run/summary.json.")
    found = [name for _, name in names_in(ROOT / "docs" / "x.md", text, file_names)]
    assert found == ["isph_mpi/solver.py", "DESIGN.md", "tests/data/nthmp_bp01_*", "validation_old.md"]
    data = "| `nthmp_bp04_*` | `Case_A/` | `sloshing_reference/` | `nthmp_bp03_*` |"
    found = [name for _, name in names_in(DATA / "README.md", data, file_names)]
    assert found == ["sloshing_reference/", "nthmp_bp03_*"]


def test_readme_is_at_most_200_lines():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"


def test_every_note_is_linked_from_the_code_it_concerns():
    """docs/notes/ holds the measurement records; each is named by a docstring or comment of the
    package or a case file's header, so that a reader of the code finds it."""
    sources = [p.read_text(encoding="utf-8") for p in (ROOT / "isph_mpi").rglob("*.py")]
    sources += [p.read_text(encoding="utf-8") for p in (ROOT / "runs").rglob("*.toml")]
    unlinked = [note.name for note in sorted((ROOT / "docs" / "notes").glob("*.md"))
                if not any(f"docs/notes/{note.name}" in text for text in sources)]
    assert not unlinked, f"notes no code or case file links: {unlinked}"


def test_no_docstring_or_comment_narrates_what_was_tried():
    """A docstring says what the code computes; the record of what was tried lives in docs/notes/."""
    words = re.compile(r"\b(tried|withdrawn|not kept|predates?|measured once|the version before)\b", re.I)
    hits = [f"{p.relative_to(ROOT)}:{n}" for p in (ROOT / "isph_mpi").rglob("*.py")
            for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if words.search(line)]
    assert not hits, f"history in the code: {hits}"
