"""``python -m isph_mpi plot OUT`` draws its pictures for a run of every case in runs/, and refuses
in one line (exit status 2, nothing written) a folder that is not a run, a series or field that
the run does not have, a time outside its snapshots.

Each case runs once, in this process (one Numba compilation for all), at a coarse spacing for a
few hundredths of a second: the pictures are checked to be there and to show something, not
what they show."""
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from helpers import case as load_run_case
from isph_mpi.cli import main
from isph_mpi.io.run_plots import N_DEFAULT_TIMES

pytestmark = pytest.mark.serial

#: case -> (spacing in m, end time in s): coarse and short, a few seconds of run each
SHORT = {
    "dambreak": (0.0146, 0.04),
    "dambreak_1x2m": (0.033, 0.05),
    "dambreak_buchner": (0.04, 0.05),
    "dambreak_lobovsky": (0.0125, 0.04),
    "heinrich1992": (0.07, 0.05),
    "heinrich1992_20m": (0.07, 0.05),
    "heinrich1992_prescribed": (0.07, 0.05),
    "hydrostatic": (0.05, 0.05),
    "synolakis_bp04_breaking": (0.02, 0.03),
    "zhou_teng_2010_case_a": (0.007, 0.02),
}
CASES = sorted(p.stem for p in (ROOT / "runs").glob("*.toml"))


def check_png(path):
    """``path`` is a PNG that shows something (more than 20 colours): returns its pixels (h, w, c).
    (test_paraview.check_png's test, on packed colours: a few ms instead of a second a picture.)"""
    import matplotlib.image

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    img = matplotlib.image.imread(path)
    rgb = np.round(img[..., :3] * 255).astype(np.int64).reshape(-1, 3)
    assert len(np.unique(rgb @ np.array([1 << 16, 1 << 8, 1]))) > 20, f"{path}: (almost) one colour"
    return img


def test_every_case_has_a_short_run():
    assert sorted(SHORT) == CASES, "add the new case of runs/ to SHORT"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """``short_run(name)``: the output folder of one short, coarse run of ``runs/NAME.toml``
    (made on first use, then shared by the tests of this module)."""
    from mpi4py import MPI

    from isph_mpi.simulation.run import run_case

    runs = {}

    def get(name):
        if name not in runs:
            spacing, end = SHORT[name]
            c = load_run_case(name, spacing_m=spacing, end_s=end)
            out = tmp_path_factory.mktemp(name) / "run"
            run_case(c, out, MPI.COMM_WORLD, progress=None)
            runs[name] = out
        return runs[name]

    return get


def _plot(capsys, *args):
    rc = main(["plot", *map(str, args)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return [line.removeprefix("wrote ") for line in captured.out.splitlines()]


@pytest.mark.parametrize("name", CASES)
def test_plot_draws_every_case(name, short_run, capsys):
    out = short_run(name)
    c = load_run_case(name)
    written = _plot(capsys, out)
    expected = {"gauges.png": bool(c.gauges), "runup.png": bool(c.runup_beach_m), "slide.png": bool(c.slides),
                "probes.png": bool(c.probes)}
    names = sorted(os.listdir(out / "plots"))
    assert sorted(os.path.basename(w) for w in written) == names
    for png, wanted in expected.items():
        assert (png in names) == wanted, (png, names)
    snaps = [n for n in names if n.startswith("particles_speed_t")]
    assert 2 <= len(snaps) <= N_DEFAULT_TIMES  # the first and last snapshot at least
    assert snaps[0] == "particles_speed_t0000.000s.png"
    for n in names:
        check_png(out / "plots" / n)


def test_plot_times_field_and_folder(short_run, capsys, tmp_path):
    """--times picks the nearest snapshots, --field colours by another field, --what and --out
    choose what and where."""
    out = short_run("dambreak_buchner")  # snapshots every 0.05 s: at 0 and 0.05 s
    dest = tmp_path / "pictures"
    written = _plot(capsys, out, "--times", "0.01", "0.05", "--field", "pressure", "--what", "particles,probes",
                    "--out", dest, "--range", "0", "6000")
    assert sorted(os.path.basename(w) for w in written) == [
        "particles_pressure_t0000.000s.png", "particles_pressure_t0000.050s.png", "probes.png"]
    for w in written:
        check_png(dest / os.path.basename(w))
    img = check_png(dest / "particles_pressure_t0000.050s.png")
    assert img.shape[1] > 1000
    # the wall sensors (probes.patch_m) in a panel of their own under the probes
    assert (out / "sensors.csv").is_file()
    bare = tmp_path / "without_sensors"
    shutil.copytree(out, bare, ignore=shutil.ignore_patterns("sensors.csv", "plots"))
    _plot(capsys, bare, "--what", "probes")
    assert check_png(dest / "probes.png").shape[0] > check_png(bare / "plots" / "probes.png").shape[0]
    for field in ("kind", "free_surface", "velocity_y", "density"):
        (w,) = _plot(capsys, out, "--times", "0.05", "--field", field, "--what", "particles", "--out", dest)
        check_png(dest / os.path.basename(w))


def _refused(capsys, *args):
    """``plot ARGS`` ends with exit status 2 and one line on stderr; returns that line."""
    with pytest.raises(SystemExit) as exc:
        main(["plot", *map(str, args)])
    captured = capsys.readouterr()
    assert exc.value.code == 2
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("isph_mpi: error: "), captured.err
    assert captured.out == ""
    return lines[0]


def test_plot_refuses_bad_input(short_run, capsys, tmp_path):
    run = short_run("hydrostatic")
    assert "no such folder" in _refused(capsys, tmp_path / "nowhere")
    a_file = tmp_path / "notes.txt"
    a_file.write_text("not a run\n")
    assert "is a file, not a folder" in _refused(capsys, a_file)
    stranger = tmp_path / "stranger"
    stranger.mkdir()
    (stranger / "gauges.csv").write_text("time_s,g_eta_m\n0,0\n")
    assert "not a run's output folder" in _refused(capsys, stranger)
    # a copy of the run, so that what the refusals leave behind is seen
    out = tmp_path / "run"
    shutil.copytree(run, out)
    if (out / "plots").exists():
        shutil.rmtree(out / "plots")
    line = _refused(capsys, out, "--field", "vorticity")
    assert "--field: 'vorticity'" in line and "pressure" in line and "speed" in line
    line = _refused(capsys, out, "--what", "probes")
    assert "--what probes" in line and "pressure.csv" in line and "[probes]" in line
    assert "--what: 'waves'" in _refused(capsys, out, "--what", "particles,waves")
    assert "--times: 7 s is outside" in _refused(capsys, out, "--times", "0", "7")
    assert "--range" in _refused(capsys, out, "--range", "2", "1")
    assert "--dpi" in _refused(capsys, out, "--dpi", "0")
    assert "--field" in _refused(capsys, out, "--field")  # argparse: expected one argument
    target = tmp_path / "taken"
    target.write_text("a file\n")
    assert "--out: " in _refused(capsys, out, "--out", target) and target.read_text() == "a file\n"
    assert not (out / "plots").exists()  # nothing was written
    # a run without snapshots has no particles to draw
    for p in ["particles.pvd", "vtk"]:
        shutil.rmtree(out / p) if (out / p).is_dir() else (out / p).unlink()
    line = _refused(capsys, out, "--what", "particles")
    assert "no particles.pvd" in line and "--no-vtk" in line
    assert not (out / "plots").exists()


def test_plot_command_needs_no_mpi(short_run, tmp_path):
    """The command itself (a subprocess): pictures made without importing mpi4py or petsc4py, and
    a refusal is one line and nothing else (no PETSc warning)."""
    out = short_run("heinrich1992")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    code = ("import sys; from isph_mpi.cli import main; rc = main(sys.argv[1:]); "
            "assert 'mpi4py' not in sys.modules and 'petsc4py' not in sys.modules, 'MPI imported'; sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, "plot", str(out), "--out", str(tmp_path / "p")], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert {"gauges.png", "runup.png", "slide.png"} <= set(os.listdir(tmp_path / "p"))
    r = subprocess.run([sys.executable, "-m", "isph_mpi", "plot", str(out), "--field", "vorticity"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    r = subprocess.run([sys.executable, "-m", "isph_mpi", "plot", "--help"], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0
    for option in ("--what", "--times", "--field", "--range", "--out", "--dpi"):
        assert option in r.stdout
    assert np.all([" ".join(r.stdout.split()).count(o) >= 1 for o in ("OUT/plots", "nearest snapshot")])
