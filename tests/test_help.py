"""Every command's and script's ``--help`` shows its usage, a description that ends its sentence
and a help text for every argument; ``--version`` prints the version without starting MPI."""
import argparse
import os
import re
import runpy
import subprocess
import sys
import tomllib

import pytest

from conftest import ROOT

pytestmark = pytest.mark.serial

SCRIPTS = sorted(p.name for p in (ROOT / "postprocess").glob("*.py") if p.name != "common.py")
#: sub-commands of python -m isph_mpi ([] is the run itself)
COMMANDS = [[], ["check"], ["bench"], ["validate"], ["plot"], ["keys"]]
#: words a sentence does not end with
DANGLING = {"a", "an", "the", "of", "and", "or", "to", "in", "on", "at", "by", "for", "with", "from", "as", "is",
            "its", "their", "that", "which", "than", "e.g.", "i.e."}


class _Captured(SystemExit):
    """Raised by parse_args to hand the parser over (a SystemExit: the drivers let it pass)."""

    def __init__(self, parser):
        super().__init__(0)
        self.parser = parser


@pytest.fixture
def capture(monkeypatch):
    """A function that runs a driver until it parses its arguments and returns its parser."""
    def parse_args(self, args=None, namespace=None):
        raise _Captured(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_args)
    monkeypatch.syspath_prepend(str(ROOT / "postprocess"))

    def run(fn):
        with pytest.raises(_Captured) as info:
            fn()
        return info.value.parser
    return run


def _parsers(capture, monkeypatch):
    from isph_mpi import cli
    from isph_mpi.checks import potential_flow

    found = {}
    for cmd in COMMANDS:
        found["python -m isph_mpi " + " ".join(cmd)] = capture(lambda: cli.main(cmd))
    found["python -m isph_mpi.potential_flow"] = capture(lambda: potential_flow.main([]))
    for script in SCRIPTS:
        monkeypatch.setattr(sys, "argv", [str(ROOT / "postprocess" / script)])
        found[f"postprocess/{script}"] = capture(lambda: runpy.run_path(str(ROOT / "postprocess" / script),
                                                                        run_name="__main__"))
    return found


def _ends_a_sentence(text):
    text = " ".join(text.split())
    last = text.rstrip(".)").split(" ")[-1].lower() if text else ""
    return bool(text) and text[-1] not in ",;:-(" and last not in DANGLING


def test_every_argument_has_help(capture, monkeypatch):
    problems = []
    for name, parser in _parsers(capture, monkeypatch).items():
        if not (parser.description and _ends_a_sentence(parser.description)
                and parser.description.rstrip()[-1] in ".)"):
            problems.append(f"{name}: description {parser.description!r}")
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            arg = "/".join(action.option_strings) or action.dest
            if not action.help or action.help == argparse.SUPPRESS:
                problems.append(f"{name}: {arg} has no help")
            elif not _ends_a_sentence(action.help):
                problems.append(f"{name}: {arg}'s help stops mid-sentence: {action.help!r}")
    assert not problems, "\n".join(problems)


def test_the_check_finds_an_argument_without_help():
    p = argparse.ArgumentParser(description="A parser.")
    p.add_argument("--spacing", type=float)
    p.add_argument("--out", help="the output folder of")
    missing = [a for a in p._actions if not isinstance(a, argparse._HelpAction) and not a.help]
    assert [a.dest for a in missing] == ["spacing"] and not _ends_a_sentence("the output folder of")


def _run(cmd):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *cmd], env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("cmd", [["-m", "isph_mpi", *c] for c in COMMANDS] + [["-m", "isph_mpi.potential_flow"]]
                         + [[str(ROOT / "postprocess" / s)] for s in SCRIPTS],
                         ids=lambda c: " ".join(c[1:] if c[0] == "-m" else [os.path.basename(c[0])]) or "run")
def test_help_shows_usage(cmd):
    r = _run([*cmd, "--help"])
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("usage: ") and r.stderr == "", r.stderr[-2000:]


def test_version():
    """``--version`` prints the version of pyproject.toml and the git hash, and starts no MPI."""
    from isph_mpi import __version__

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert declared == __version__
    r = _run(["-m", "isph_mpi", "--version"])
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert re.fullmatch(rf"isph_mpi {re.escape(__version__)} \(git ([0-9a-f]{{7}}(-dirty)?|unknown)\)\n", r.stdout), r.stdout
    code = ("import sys; from isph_mpi import cli; cli.main(['--version']); cli.main(['keys']); "
            "assert 'mpi4py' not in sys.modules and 'petsc4py' not in sys.modules")
    r = _run(["-c", code])
    assert r.returncode == 0, r.stderr[-2000:]
