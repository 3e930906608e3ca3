"""Walls and slide outlines from files (``walls.points_file``, ``slides.polygon_file``) build the
same case as the same points inline; the files' format (CSV or whitespace, comments, a header
line, a path relative to the case file). The refusals are in tests/test_bad_input.py."""
import dataclasses

import numpy as np
import pytest

from conftest import ROOT
from isph_mpi.model.case import CaseError, load_case, parse_case

pytestmark = pytest.mark.serial

HEINRICH = (ROOT / "runs" / "heinrich1992.toml").read_text()
WALL = "points_m = [[0.0, 3.0], [0.0, 0.268], [1.0, 0.0], [2.0, -1.0], [7.0, -1.0], [7.0, 3.0]]"
WEDGE = ('shape = "wedge"                   # horizontal top from the corner, vertical back, base on the slope\n'
         'corner_m = [1.01, -0.01]          # where the top meets the 45 deg slope, 1 cm below the SWL\n'
         'length_m = 0.5                    # the top (and the back: right-isosceles)\n'
         'incline_deg = 45.0                # also the direction of motion, down the slope\n')
WEDGE_POINTS = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]
assert WALL in HEINRICH and WEDGE in HEINRICH


def _write(folder, name, text):
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_points_file_builds_the_walls_of_the_inline_points(tmp_path):
    """CSV with a comment, a header, a blank line and a comment after a row, and the same as
    whitespace columns in a sub-folder: the walls (and the whole case but its text) are the
    inline case's."""
    inline = load_case(ROOT / "runs" / "heinrich1992.toml")
    csv = "# Heinrich (1992) flume, x and y in m\nx_m,y_m\n0.0,3.0\n0.0,0.268\n1.0,0.0\n\n2.0,-1.0  # toe\n7.0,-1.0\n7.0,3.0\n"
    _write(tmp_path, "flume.csv", csv)
    _write(tmp_path, "data/flume.txt", "0 3\n0\t0.268\n1 0\n2 -1\n7 -1\n7 3\n")
    for name in ("flume.csv", "data/flume.txt"):
        case = _write(tmp_path, f"case_{name.replace('/', '_')}.toml", HEINRICH.replace(WALL, f'points_file = "{name}"'))
        from_file = load_case(case)
        assert from_file.walls == inline.walls
        assert from_file.files == ((name, tmp_path / name),)
        same = dataclasses.replace(from_file, text=inline.text, path=inline.path, files=(), files_sha256=())
        assert same == inline


def test_points_file_is_read_beside_the_case_file_not_in_the_working_directory(tmp_path, monkeypatch):
    _write(tmp_path / "case", "flume.csv", "0 3\n0 0.268\n1 0\n2 -1\n7 -1\n7 3\n")
    case = _write(tmp_path / "case", "c.toml", HEINRICH.replace(WALL, 'points_file = "flume.csv"'))
    monkeypatch.chdir(tmp_path)
    assert len(load_case(case).walls[0].points_m) == 6
    with pytest.raises(CaseError, match=r"walls\[0\]\.points_file: .*flume\.csv not found"):
        parse_case(case.read_text(), None)  # a text without a path: relative to the working directory


def test_a_long_measured_profile(tmp_path):
    """A bathymetry of 400 points (a slope with ripples) is read as it is."""
    x = np.linspace(0.0, 7.0, 400)
    y = np.where(x < 2.0, -0.5 * x, -1.0) + 0.002 * np.sin(20 * x)
    rows = "\n".join(f"{a:.6f},{b:.6f}" for a, b in zip(x, y))
    _write(tmp_path, "profile.csv", "x,y\n0.0,3.0\n" + rows + "\n7.0,3.0\n")
    case = load_case(_write(tmp_path, "c.toml", HEINRICH.replace(WALL, 'points_file = "profile.csv"')))
    pts = np.array(case.walls[0].points_m)
    assert pts.shape == (402, 2) and np.allclose(pts[1:-1, 1], y, atol=1e-6)


def test_polygon_file_builds_the_slide_of_the_inline_polygon(tmp_path):
    polygon = HEINRICH.replace(WEDGE, f"polygon_m = {WEDGE_POINTS}\ndirection = [1.0, -1.0]\n")
    inline = parse_case(polygon, tmp_path / "a.toml")
    _write(tmp_path, "wedge.txt", "# the Heinrich wedge\n" + "\n".join(f"{x} {y}" for x, y in WEDGE_POINTS) + "\n")
    case = _write(tmp_path, "b.toml", HEINRICH.replace(WEDGE, 'polygon_file = "wedge.txt"\ndirection = [1.0, -1.0]\n'))
    from_file = load_case(case)
    assert from_file.slides[0].outline_key == "polygon_file"
    assert from_file.files == (("wedge.txt", tmp_path / "wedge.txt"),) and inline.files == ()
    assert dataclasses.replace(from_file.slides[0], outline_key="polygon_m") == inline.slides[0]
    # a closed outline (the first vertex again at the end) is the same outline
    _write(tmp_path, "closed.txt", "\n".join(f"{x},{y}" for x, y in WEDGE_POINTS + WEDGE_POINTS[:1]) + "\n")
    closed = parse_case(case.read_text().replace("wedge.txt", "closed.txt"), case)
    assert closed.slides[0].polygon_m == inline.slides[0].polygon_m


def test_example_case_with_both_files_checks(tmp_path):
    """`check` accepts a case whose walls and slide both come from files (exit status 0)."""
    from conftest import run_isph

    _write(tmp_path, "flume.csv", "x,y\n0,3\n0,0.268\n1,0\n2,-1\n7,-1\n7,3\n")
    _write(tmp_path, "wedge.csv", "x,y\n" + "\n".join(f"{x},{y}" for x, y in WEDGE_POINTS) + "\n")
    text = HEINRICH.replace(WALL, 'points_file = "flume.csv"').replace(
        WEDGE, 'polygon_file = "wedge.csv"\ndirection = [1.0, -1.0]\n')
    case = _write(tmp_path, "c.toml", text)
    r = run_isph(["check", case, "--spacing", "0.05"], cwd=tmp_path, timeout=120)
    assert r.returncode == 0 and "valid" in r.stdout, r.stderr[-2000:]


def test_the_case_hash_covers_the_files_it_names(tmp_path):
    """A changed bathymetry file changes the case's SHA-256 (which a restart checks), as a
    changed case file does; a case that names no file hashes its text alone."""
    import hashlib

    _write(tmp_path, "flume.csv", "0 3\n0 0.268\n1 0\n2 -1\n7 -1\n7 3\n")
    path = _write(tmp_path, "c.toml", HEINRICH.replace(WALL, 'points_file = "flume.csv"'))
    first = load_case(path).sha256
    assert load_case(path).sha256 == first
    _write(tmp_path, "flume.csv", "0 3\n0 0.268\n1 0\n2 -1.01\n7 -1\n7 3\n")  # the toe 1 cm lower
    assert load_case(path).sha256 != first
    inline = load_case(ROOT / "runs" / "heinrich1992.toml")
    assert inline.sha256 == hashlib.sha256(inline.text.encode()).hexdigest()


def test_the_run_folder_holds_the_files_its_case_names(tmp_path):
    """The run's copy of the case, with the files copied beside it, loads the same case with the
    same hash; a file named from outside the case's folder is reported, not copied."""
    from isph_mpi.simulation.run import copy_case_files

    _write(tmp_path / "case", "data/flume.csv", "0 3\n0 0.268\n1 0\n2 -1\n7 -1\n7 3\n")
    path = _write(tmp_path / "case", "c.toml", HEINRICH.replace(WALL, 'points_file = "data/flume.csv"'))
    case = load_case(path)
    out = tmp_path / "run"
    out.mkdir()
    (out / "case.toml").write_text(case.text)
    assert copy_case_files(case, out) == []
    again = load_case(out / "case.toml")
    assert again.walls == case.walls and again.sha256 == case.sha256
    _write(tmp_path, "flume.csv", "0 3\n0 0.268\n1 0\n2 -1\n7 -1\n7 3\n")
    outside = load_case(_write(tmp_path / "case", "d.toml", HEINRICH.replace(WALL, 'points_file = "../flume.csv"')))
    assert copy_case_files(outside, tmp_path / "run2") == ["../flume.csv"]
    assert not (tmp_path / "run2").exists()
