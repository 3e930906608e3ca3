"""docs/tutorial.md cannot go stale: its commands (the ```sh blocks, in order) run here at a coarse
spacing on a copy of runs/tutorial/, and its case-file excerpts (the ```toml blocks) are what
runs/tutorial/tutorial.toml says. The tutorial's case is built from a bed profile of at least
100 points and a slide outline, both read from files."""
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib

import pytest

from conftest import MPIRUN, ROOT
from isph_mpi.model.case import load_case
from test_plot import check_png

pytestmark = pytest.mark.serial

TUTORIAL = ROOT / "docs" / "tutorial.md"
CASE_DIR = ROOT / "runs" / "tutorial"
CASE = CASE_DIR / "tutorial.toml"
#: the test's spacing (m) and end time (s): coarse, and long enough for the tutorial's --times
SPACING, END_TIME = 0.05, 1.0


def _blocks(language):
    """The contents of the tutorial's fenced blocks of ``language``, in order."""
    return re.findall(rf"^```{language}\n(.*?)^```", TUTORIAL.read_text(), flags=re.S | re.M)


def _commands():
    return [line.strip() for block in _blocks("sh") for line in block.splitlines()
            if line.strip() and not line.strip().startswith("#")]


def _with_option(args, option, value):
    """``args`` with ``option value`` set (replaced where it is given)."""
    args = list(args)
    if option in args:
        args[args.index(option) + 1] = str(value)
    else:
        args += [option, str(value)]
    return args


def _as_test(command):
    """A tutorial command as the test runs it: this Python and MPICH's mpirun, the case at
    :data:`SPACING`, a run to :data:`END_TIME`."""
    args = shlex.split(command)
    args = [sys.executable if a == "python" else a for a in args]
    if args[0] == "mpirun":
        args[0] = MPIRUN
    i = args.index("isph_mpi") + 1  # after "-m isph_mpi"
    sub = args[i]
    if sub == "check":
        args = _with_option(args, "--spacing", SPACING)
    elif sub.endswith(".toml"):  # a run
        args = _with_option(_with_option(args, "--spacing", SPACING), "--end-time", END_TIME)
        if "--quiet" not in args:
            args.append("--quiet")
    return args


def test_tutorial_case_is_built_from_files():
    case = load_case(CASE)
    raw = tomllib.loads(CASE.read_text())
    (bed,) = [w for w in raw["walls"] if "points_file" in w]
    rows = [ln for ln in (CASE_DIR / bed["points_file"]).read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]
    assert len(rows) >= 100
    (wall,) = case.walls
    assert len(wall.points_m) == len(rows)
    (slide,) = raw["slides"]
    assert "polygon_file" in slide and "polygon_m" not in slide
    outline = [ln for ln in (CASE_DIR / slide["polygon_file"]).read_text().splitlines()
               if ln.strip() and not ln.startswith("#")]
    assert len(case.slides[0].polygon_m) == len(outline) >= 3
    assert case.gauges and case.probes and case.runup_beach_m and case.water[0].box_m[3] == 0.0


def test_tutorial_excerpts_are_the_case_file():
    """Each ```toml excerpt of the tutorial is found, key for key, in the case file."""
    case = tomllib.loads(CASE.read_text())
    blocks = _blocks("toml")
    assert len(blocks) >= 4
    for block in blocks:
        for section, body in tomllib.loads(block).items():
            if isinstance(body, list):  # [[walls]], [[slides]], ...: the one of the same name
                for item in body:
                    (same,) = [c for c in case[section] if c["name"] == item["name"]]
                    assert item == {k: same[k] for k in item}, (section, item["name"])
            else:
                assert body == {k: case[section][k] for k in body}, section


def test_tutorial_commands_run(tmp_path):
    commands = _commands()
    kinds = [shlex.split(c)[:4] for c in commands]
    assert any("check" in k for k in kinds) and any(c.startswith("mpirun") for c in commands)
    assert any("plot" in k for k in kinds) and any("--plot" in c for c in commands)
    shutil.copytree(CASE_DIR, tmp_path / "runs" / "tutorial")
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    for command in commands:
        r = subprocess.run(_as_test(command), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{command}\n{r.stderr[-3000:]}"
        if "check" in shlex.split(command):
            assert "tutorial: valid" in r.stdout, r.stdout
    check_png(tmp_path / "tutorial.png")
    out = tmp_path / "output" / "tutorial"
    assert (out / "summary.json").is_file() and (out / "particles.pvd").is_file()
    plots = sorted(os.listdir(out / "plots"))
    for name in ("gauges.png", "runup.png", "slide.png", "probes.png"):
        assert name in plots
    assert "particles_pressure_t0000.500s.png" in plots and "particles_pressure_t0001.000s.png" in plots
    assert len([p for p in plots if p.startswith("particles_speed_")]) == 4
    for name in plots:
        check_png(out / "plots" / name)
