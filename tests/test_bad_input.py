"""Bad input is refused before any allocation: one line naming the key and the fix, exit
status 2, and nothing written (no output folder, an existing one untouched)."""
import json
import re

import pytest

from conftest import ROOT, run_isph

BASE = (ROOT / "runs" / "dambreak.toml").read_text()


def _edit(old, new):
    assert old in BASE, old
    return BASE.replace(old, new, 1)


# (id, case text, a key or object the message must name)
BAD = [
    ("unknown_key", _edit("cfl = 0.2", "cfl = 0.2\ncfll = 0.3"), "time.cfll"),
    ("unknown_section", BASE + "\n[solverr]\nx = 1\n", "solverr"),
    ("missing_required", _edit("spacing_m = 0.00365          # a/40", ""), "particles.spacing_m"),
    ("missing_section", re.sub(r"\[domain\]\nbox_m = .*\n", "", BASE), "domain"),
    ("wrong_type_string", _edit("end_s = 1.5", 'end_s = "1.5"'), "time.end_s"),
    ("wrong_type_bool", _edit("h_factor = 1.3", "h_factor = true"), "particles.h_factor"),
    ("negative_spacing", _edit("spacing_m = 0.00365", "spacing_m = -0.00365"), "particles.spacing_m"),
    ("zero_depth", _edit("box_m = [0.0, 0.146, 0.0, 0.292]", "box_m = [0.0, 0.146, 0.0, 0.0]"), "water[0].box_m"),
    ("end_before_start", _edit("end_s = 1.5", "end_s = 1.5\nstart_s = 2.0"), "time.end_s"),
    ("negative_density", _edit("density_kg_m3 = 1000.0", "density_kg_m3 = -1000.0"), "fluid.density_kg_m3"),
    ("bad_kernel", _edit('kernel = "cubic_spline"', 'kernel = "gaussian"'), "particles.kernel"),
    ("bad_source", _edit("[domain]", '[solver]\nppe_source = "magic"\n\n[domain]'), "solver.ppe_source"),
    ("wall_response_above_one", _edit("[domain]", "[solver]\nwall_response_cfl = 2.0\n\n[domain]"),
     "solver.wall_response_cfl"),
    ("slide_response_negative", _edit("[domain]", "[solver]\nslide_response_cfl = -0.1\n\n[domain]"),
     "solver.slide_response_cfl"),
    ("bad_shifting_surface", _edit("[domain]", '[solver]\nshifting_surface = "normal"\n\n[domain]'),
     "solver.shifting_surface"),
    ("water_outside_domain", _edit("box_m = [0.0, 0.146, 0.0, 0.292]", "box_m = [0.0, 0.146, 0.0, 2.9]"), "water"),
    ("not_toml", "this is [not toml", "not valid TOML"),
    ("output_time_after_end", _edit("output_interval_s = 0.02", "output_interval_s = 0.02\noutput_times_s = [2.0]"),
     "time.output_times_s"),
    ("huge_spacing", _edit("spacing_m = 0.00365", "spacing_m = 0.5"), "particles.spacing_m"),
    ("cfl_out_of_range", _edit("cfl = 0.2", "cfl = 2.0"), "time.cfl"),
    ("wall_point_not_pair", _edit("[0.0, 2.0], [0.0, 0.0]", "[0.0, 2.0], [0.0]"), "walls[0].points_m"),
    # a text in another encoding (a Windows editor's UTF-16)
    ("case_not_utf8", BASE.encode("utf-16"), "not UTF-8 text"),
    # snapshots every 2 s of a 1.5 s run: the first and last only (0 says so)
    ("output_interval_longer_than_run", _edit("output_interval_s = 0.02", "output_interval_s = 2.0"),
     "time.output_interval_s"),
    # 4e10 particles, 175 TB: refused from the geometry, before the lattice exists
    ("spacing_too_fine_for_memory", _edit("spacing_m = 0.00365", "spacing_m = 1e-6"), "particles.spacing_m"),
    ("zero_gravity", _edit("gravity_m_s2 = [0.0, -9.81]", "gravity_m_s2 = [0.0, 0.0]"), "fluid.gravity_m_s2"),
    ("petsc_unknown_ksp_type", _edit("[domain]", '[solver]\npetsc_options = { ksp_type = "cgg" }\n\n[domain]'),
     "solver.petsc_options.ksp_type"),
]

SLIDE_BASE = (ROOT / "runs" / "heinrich1992.toml").read_text()


def _slide_edit(old, new):
    assert old in SLIDE_BASE, old
    return SLIDE_BASE.replace(old, new, 1)


# the wedge by its vertices
POLYGON_WEDGE = re.sub(r'shape = "wedge".*\n.*\n.*\n.*\n',
                       "polygon_m = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]\ndirection = [1.0, -1.0]\n", SLIDE_BASE)
assert "polygon_m" in POLYGON_WEDGE and "corner_m" not in POLYGON_WEDGE


def _table(spec):
    return _slide_edit('motion = "free"', f'motion = "table"\n{spec}')


# the same on the Heinrich case: slide, gauges, motion table, checkpoints
BAD += [
    ("gauge_outside_flume", _slide_edit("g5 = 5.0 }", "g5 = 9.0 }"), "gauges.x_m.g5"),
    ("spacing_too_coarse_for_slide", _slide_edit("spacing_m = 0.02", "spacing_m = 0.12"), "particles.spacing_m"),
    ("missing_motion_table", _table('table_file = "no_such_motion.dat"'), "table_file"),
    ("slide_outside_domain", _slide_edit("corner_m = [1.01, -0.01]", "corner_m = [1.01, 5.0]"), 'shape = "wedge"'),
    ("slide_polygon_outside_domain", POLYGON_WEDGE.replace("[[1.01, -0.01]", "[[1.01, 5.0]", 1), "polygon_m"),
    ("bad_slide_fill", _slide_edit("stop_distance_m = 0.693", 'stop_distance_m = 0.693\nfill = "random"'), "fill"),
    ("probe_outside_domain", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [7.5, -0.5] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_inside_wall", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [7.05, -0.5] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_inside_slide", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = [1.45, -0.1] }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("probe_not_a_point", _slide_edit("[gauges]", "[probes]\npoints_m = { p1 = 7.0 }\n\n[gauges]"),
     "probes.points_m.p1"),
    ("checkpoint_keep_zero", _slide_edit("[gauges]", "[checkpoint]\nkeep = 0\n\n[gauges]"), "checkpoint.keep"),
    # the case's own folder given as the table
    ("table_file_is_a_folder", _table('table_file = "."'), "is a folder"),
    ("table_rows_not_pairs", _table("table_s_m = [0.0, 0.1, 0.2]"), "table_s_m[0]"),
    ("table_value_nan", _table("table_s_m = [[0.0, 0.0], [0.5, nan]]"), "table_s_m[1]"),
]
LOBOVSKY = (ROOT / "runs" / "dambreak_lobovsky.toml").read_text()


def _sensor_edit(old, new):
    assert old in LOBOVSKY, old
    return LOBOVSKY.replace(old, new, 1)


# wall sensors (probes.patch_m > 0): a patch longer than its wall segment (1.2 m), one reaching
# past the segment's end (p1 is 3 mm above the floor), a sensor off every wall line, a negative
# diameter
BAD += [
    ("sensor_patch_larger_than_wall", _sensor_edit("patch_m = 0.0042", "patch_m = 2.0"),
     "probes.patch_m: the 2 m sensor patch of probe p1 is larger than the wall segment"),
    ("sensor_patch_past_wall_end", _sensor_edit("patch_m = 0.0042", "patch_m = 0.01"),
     "probes.patch_m: the 0.01 m sensor patch of probe p1 reaches 0.002 m past the end"),
    ("sensor_off_every_wall", _sensor_edit("p4 = [1.61, 0.080]", "p4 = [1.5, 0.080]"),
     "probes.points_m.p4: a wall sensor (probes.patch_m = 0.0042 m) must sit on a wall line"),
    ("sensor_patch_negative", _sensor_edit("patch_m = 0.0042", "patch_m = -0.0042"), "probes.patch_m"),
]
ZT_BASE = (ROOT / "runs" / "zhou_teng_2010_case_a.toml").read_text()
# slide shapes by parameters: a key of another shape, one missing, impossible or conflicting values
BAD += [
    ("shape_with_polygon", _slide_edit("length_m = 0.5", "length_m = 0.5\npolygon_m = [[1.0, 0.0], [1.5, 0.0], [1.5, -0.5]]"),
     "polygon_m: not a parameter of shape = \"wedge\""),
    ("shape_parameter_missing", _slide_edit("length_m = 0.5", ""), "length_m: missing required key"),
    ("shape_parameter_of_another_shape", _slide_edit("length_m = 0.5", "length_m = 0.5\nthickness_m = 0.1"),
     "thickness_m"),
    ("truncated_cosine_longer_than_its_cosine", ZT_BASE.replace("length_m = 0.394", "length_m = 0.5", 1), "length_m"),
    ("direction_off_the_incline", _slide_edit("incline_deg = 45.0", "incline_deg = 45.0\ndirection = [1.0, -0.5]"),
     "direction"),
    ("polygon_missing", POLYGON_WEDGE.replace("polygon_m = ", "# polygon_m = ", 1), "polygon_m: missing required key"),
]

NO_STOP = _slide_edit("stop_distance_m = 0.693\n", "")


def _motion(spec):
    """The Heinrich wedge without its stop distance, with the motion ``spec``."""
    return NO_STOP.replace('motion = "free"', spec, 1)


SHORT_TABLE = 'motion = "table"\ntable_s_m = [[0.0, 0.0], [0.5, 0.1]]'
# how a slide's motion ends: two keys that say the same, or none where one is needed
BAD += [
    ("stop_time_with_stop_distance", _table("table_s_m = [[0.0, 0.0], [0.5, 0.1]]\nstop_time_s = 1.0"),
     "stop_time_s: conflicts with stop_distance_m"),
    ("stop_time_with_deceleration", _motion(f"{SHORT_TABLE}\nstop_time_s = 1.0\nstop_deceleration_m_s2 = 5.0"),
     "stop_deceleration_m_s2: conflicts with stop_time_s"),
    ("stop_time_before_table_end", _motion(f"{SHORT_TABLE}\nstop_time_s = 0.4"), "stop_time_s"),
    ("stop_time_before_acceleration_end",
     _motion('motion = "quadratic"\nacceleration_m_s2 = 2.0\naccelerate_until_s = 0.5\nstop_time_s = 0.5'),
     "stop_time_s"),
    ("stop_time_of_free_slide", _slide_edit("stop_distance_m = 0.693", "stop_time_s = 1.0"), "stop_time_s"),
    ("free_slide_without_stop_distance", NO_STOP, "stop_distance_m"),
    ("lncosh_without_stop", _motion('motion = "lncosh"\nterminal_velocity_m_s = 1.1'), "stop_distance_m"),
    ("quadratic_without_acceleration", _motion('motion = "quadratic"\naccelerate_until_s = 0.5'),
     "acceleration_m_s2"),
]
BP04_BASE = (ROOT / "runs" / "synolakis_bp04_breaking.toml").read_text()


def _wave_edit(old, new):
    assert old in BP04_BASE, old
    return BP04_BASE.replace(old, new, 1)


# the solitary wave of [initial_wave]: a key missing, a bad value, a crest off the water, a depth
# that is not the water's, a wave too high to exist or too low for the lattice
BAD += [
    ("wave_height_missing", _wave_edit("height_m = 0.045", ""), "initial_wave.height_m: missing required key"),
    ("wave_bad_direction", _wave_edit('direction = "negative_x"', 'direction = "left"'), "initial_wave.direction"),
    ("wave_bad_theory", _wave_edit('theory = "boussinesq"', 'theory = "stokes"'), "initial_wave.theory"),
    ("wave_unknown_key", _wave_edit("height_m = 0.045", "height_m = 0.045\namplitude_m = 0.02"),
     "initial_wave.amplitude_m"),
    ("wave_crest_over_no_water", _wave_edit("crest_x_m = 3.6663", "crest_x_m = -1.0"), "initial_wave.crest_x_m"),
    ("wave_depth_not_the_water", _wave_edit("depth_m = 0.15", "depth_m = 0.2"), "initial_wave.depth_m"),
    ("wave_too_high", _wave_edit("height_m = 0.045", "height_m = 0.14"), "initial_wave.height_m"),
    ("wave_too_low_for_spacing", _wave_edit("height_m = 0.045", "height_m = 0.005"), "particles.spacing_m"),
]
# a table file beside the case file: (id, its content, the key)
TABLES = [
    ("table_file_one_column", "# s only\n0.0\n0.1\n0.3\n", "1 column"),
    ("table_file_not_text", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not a table of numbers"),
]
BAD += [(name, _table('table_file = "motion.dat"'), key, content) for name, content, key in TABLES]


def _refused(r, key):
    """One line on stderr naming ``key``, exit status 2, no traceback and no MPI abort."""
    assert r.returncode == 2, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr[-2000:]
    assert lines[0].startswith("isph_mpi: error: ") and key in lines[0], lines[0]
    assert "Traceback" not in r.stderr and "Abort" not in r.stderr + r.stdout


@pytest.mark.serial
@pytest.mark.parametrize("bad", BAD, ids=[b[0] for b in BAD])
def test_bad_case_refused(tmp_path, bad):
    name, text, key, *table = bad
    path = tmp_path / "bad.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    if table:
        content = table[0]
        (tmp_path / "motion.dat").write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "out"
    _refused(run_isph([path, "--out", out], cwd=tmp_path, timeout=120), key)
    assert not out.exists()


@pytest.mark.serial
def test_missing_case_file(tmp_path):
    _refused(run_isph([tmp_path / "nope.toml"], cwd=tmp_path), "not found")


@pytest.mark.serial
def test_case_file_is_a_folder(tmp_path):
    _refused(run_isph([tmp_path, "--out", tmp_path / "o"], cwd=tmp_path), "is a folder")
    assert not (tmp_path / "o").exists()


@pytest.mark.serial
def test_existing_output_is_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("earlier results")
    _refused(run_isph([ROOT / "runs" / "dambreak.toml", "--out", out], cwd=tmp_path), "--force")
    assert (out / "summary.json").read_text() == "earlier results"


# command-line values: (id, arguments after the case, the key)
BAD_ARGS = [
    ("spacing_negative", ["--spacing", "-1"], "--spacing"),
    ("spacing_inf", ["--spacing", "inf"], "--spacing"),
    ("spacing_too_fine_for_memory", ["--spacing", "1e-6"], "--spacing"),
    # at 3 cm the walls' three layers of boundary particles reach 7.5 cm behind the walls, past
    # the box's 5 cm margin: refused at once, not by the first step ("left the domain")
    ("spacing_walls_outside_domain", ["--spacing", "0.03"], "domain.box_m"),
    ("end_time_inf", ["--end-time", "inf"], "--end-time"),
    ("end_time_nan", ["--end-time", "nan"], "--end-time"),
    ("end_time_not_a_number", ["--end-time", "0.1s"], "--end-time"),
    ("realisation_negative", ["--realisation", "-1"], "--realisation"),
    ("realisation_not_whole", ["--realisation", "1.5"], "--realisation"),
    ("max_memory_negative", ["--max-memory", "-4"], "--max-memory"),
    ("max_memory_too_small", ["--max-memory", "0.01"], "--max-memory"),
    ("petsc_unknown_pc_type", ["-ppe_pc_type", "gamgg"], "-ppe_pc_type"),
    ("petsc_not_a_number", ["-ppe_ksp_rtol", "1e-8x"], "-ppe_ksp_rtol"),
]


@pytest.mark.serial
@pytest.mark.parametrize("args,key", [b[1:] for b in BAD_ARGS], ids=[b[0] for b in BAD_ARGS])
def test_bad_argument_refused(tmp_path, args, key):
    out = tmp_path / "o"
    _refused(run_isph([ROOT / "runs" / "dambreak.toml", "--out", out, *args], cwd=tmp_path), key)
    assert not out.exists()


@pytest.mark.serial
def test_check_refuses_too_many_particles_before_allocating(tmp_path):
    """``check`` estimates the count from the geometry: 4e10 particles are refused at once (the
    lattice alone would be 600 GB), with the count and memory; --max-memory moves the limit."""
    case = ROOT / "runs" / "dambreak.toml"
    r = run_isph(["check", case, "--spacing", "1e-6"], cwd=tmp_path, timeout=60)
    _refused(r, "--spacing")
    assert re.search(r"about 4\.2\de\+10 particles", r.stderr) and "GB on 1 rank" in r.stderr
    assert "--max-memory" in r.stderr
    r = run_isph(["check", case, "--max-memory", "0.05"], cwd=tmp_path, timeout=60)
    _refused(r, "particles.spacing_m")
    assert "allowed by --max-memory" in r.stderr
    r = run_isph(["check", case], cwd=tmp_path, timeout=60)
    assert r.returncode == 0 and "valid" in r.stdout, r.stderr


@pytest.mark.serial
@pytest.mark.parametrize("ranks", [1, 2])
def test_output_that_cannot_be_a_folder(tmp_path, ranks):
    """--out naming a file, or a folder under a file: one line on every rank count, no MPI
    abort, the file untouched."""
    blocker = tmp_path / "results.txt"
    blocker.write_text("earlier results")
    case = ROOT / "runs" / "dambreak.toml"
    for out in (blocker, blocker / "run"):
        _refused(run_isph([case, "--out", out, "--quiet"], ranks=ranks, cwd=tmp_path, timeout=120), "--out")
        assert blocker.read_text() == "earlier results"


@pytest.mark.serial
def test_force_never_deletes_what_is_not_a_run(tmp_path):
    """--force removes an earlier run's folder, never the folder of the case file being run nor a
    folder that is not a run's output."""
    case = tmp_path / "dambreak.toml"
    case.write_text(BASE)
    _refused(run_isph([case, "--out", tmp_path, "--force"], cwd=tmp_path), "--out")
    assert case.read_text() == BASE
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "thesis.tex").write_text("months of work")
    _refused(run_isph([case, "--out", notes, "--force"], cwd=tmp_path), "--out")
    assert (notes / "thesis.tex").read_text() == "months of work"


def _checkpoint(run, case_text, n_ranks=1, files=1, particle_mass=None, marker=None):
    """A checkpoint folder as :mod:`isph_mpi.io.checkpoint` lays it out (empty rank files)."""
    import hashlib

    folder = run / "checkpoints" / "step_00000010"
    folder.mkdir(parents=True)
    for r in range(files):
        (folder / f"rank_{r:04d}.h5").write_bytes(b"")
    if marker is None:
        marker = json.dumps({"format": 1, "step": 10, "n_ranks": n_ranks, "t": 0.02,
                             "simulation": {"particle_mass": particle_mass},
                             "run": {"case_sha256": hashlib.sha256(case_text.encode()).hexdigest()}})
    (folder / "checkpoint.json").write_text(marker)
    return folder


@pytest.mark.serial
@pytest.mark.parametrize("problem,key", [("rank_file_missing", "rank_0001.h5 is missing"),
                                         ("marker_truncated", "not a checkpoint marker")])
def test_restart_from_an_incomplete_checkpoint(tmp_path, problem, key):
    case = ROOT / "runs" / "dambreak.toml"
    folder = _checkpoint(tmp_path / "run", BASE, n_ranks=2,
                         marker='{"format": 1, "step": 1' if problem == "marker_truncated" else None)
    _refused(run_isph([case, "--restart", folder], cwd=tmp_path), key)
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.json", "rank_0000.h5"]


@pytest.mark.serial
def test_restart_with_a_realisation(tmp_path):
    """A realisation displaces the particles at t = 0: a restart that asks for one is refused."""
    folder = _checkpoint(tmp_path / "run", BASE)
    r = run_isph([ROOT / "runs" / "dambreak.toml", "--restart", tmp_path / "run", "--realisation", "2"], cwd=tmp_path)
    _refused(r, "--realisation")
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.json", "rank_0000.h5"]


@pytest.mark.serial
def test_restart_at_another_spacing(tmp_path):
    """A checkpoint's particles keep their spacing: --spacing that differs is refused, naming the
    checkpoint's (from its particle mass, 0.00365 m here)."""
    from isph_mpi.physics.kernels import KERNEL_IDS, lattice_kernel_sum

    dx = 0.00365
    mass = 1000.0 / lattice_kernel_sum(dx, 1.3 * dx, KERNEL_IDS["cubic_spline"])
    folder = _checkpoint(tmp_path / "run", BASE, particle_mass=mass)
    r = run_isph([ROOT / "runs" / "dambreak.toml", "--restart", tmp_path / "run", "--spacing", "0.005"], cwd=tmp_path)
    _refused(r, "--spacing")
    assert "--spacing 0.00365" in r.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.json", "rank_0000.h5"]
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["checkpoints"]


@pytest.mark.serial
def test_particle_estimate_matches_the_lattice():
    """The estimate the memory check uses, from the geometry alone, is within 1 % (fluid) and
    10 % (boundary: corners) of the particles generated, for every case in runs/ (at twice its
    spacing where that is allowed, to keep this quick)."""
    from isph_mpi.model.case import CaseError, load_case
    from isph_mpi.model.memory import estimate_particles
    from isph_mpi.simulation.solver import FLUID, generate_particles

    for path in sorted((ROOT / "runs").glob("*.toml")):
        case = load_case(path)
        try:
            case = case.with_overrides(spacing_m=2 * case.spacing_m)
        except CaseError:  # too coarse for a thin slide
            pass
        _, kind, _, _ = generate_particles(case)
        n_fluid, n_boundary = estimate_particles(case)
        assert n_fluid == pytest.approx(int((kind == FLUID).sum()), rel=0.01), path.name
        assert n_boundary == pytest.approx(int((kind != FLUID).sum()), rel=0.1), path.name


# geometry from files: (id, case text, {file name: content}, what the line must name besides the key)
WALL_INLINE = "points_m = [[0.0, 3.0], [0.0, 0.268], [1.0, 0.0], [2.0, -1.0], [7.0, -1.0], [7.0, 3.0]]"
FLUME = "x,y\n0,3\n0,0.268\n1,0\n2,-1\n7,-1\n7,3\n"
FROM_FILE = _slide_edit(WALL_INLINE, 'points_file = "flume.csv"')
OUTLINE = POLYGON_WEDGE.replace("polygon_m = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]",
                                'polygon_file = "wedge.csv"', 1)
assert "polygon_file" in OUTLINE
GEOMETRY_FILES = [
    ("points_file_missing", FROM_FILE, {}, ["walls[0].points_file", "flume.csv", "not found"]),
    ("points_file_is_a_folder", _slide_edit(WALL_INLINE, 'points_file = "."'), {}, ["walls[0].points_file", "is a folder"]),
    ("points_file_not_text", FROM_FILE, {"flume.csv": b"\x89PNG\r\n\x1a\n\x00\xff"},
     ["walls[0].points_file", "flume.csv", "not a table of numbers"]),
    ("points_file_not_numeric", FROM_FILE, {"flume.csv": FLUME.replace("1,0\n", "1,zero\n")},
     ["walls[0].points_file", "flume.csv line 4", "not a row of numbers"]),
    ("points_file_one_point", FROM_FILE, {"flume.csv": "x,y\n0,3\n"}, ["walls[0].points_file", "1 point, fewer than 2"]),
    ("points_file_empty", FROM_FILE, {"flume.csv": "# nothing yet\n"}, ["walls[0].points_file", "0 points"]),
    ("points_file_nan", FROM_FILE, {"flume.csv": FLUME.replace("2,-1\n", "2,nan\n")},
     ["walls[0].points_file", "flume.csv line 5", "nan is not a finite number"]),
    ("points_file_three_columns", FROM_FILE, {"flume.csv": FLUME.replace("2,-1\n", "2,-1,0\n")},
     ["walls[0].points_file", "line 5 has 3 columns"]),
    ("points_file_repeated_point", FROM_FILE, {"flume.csv": FLUME.replace("2,-1\n", "2,-1\n2,-1\n")},
     ["walls[0].points_file", "line 6 repeats line 5"]),
    ("points_file_crosses_itself", FROM_FILE, {"flume.csv": FLUME + "-0.1,-0.5\n"},
     ["walls[0].points_file", "flume.csv", "crosses itself", "line 3 to line 4", "line 7 to line 8"]),
    ("points_m_and_points_file", _slide_edit(WALL_INLINE, WALL_INLINE + '\npoints_file = "flume.csv"'),
     {"flume.csv": FLUME}, ["walls[0].points_file", "conflicts with points_m"]),
    ("wall_without_points", _slide_edit(WALL_INLINE, ""), {}, ["walls[0].points_m", "missing required key", "points_file"]),
    ("polygon_file_missing", OUTLINE, {}, ["slides[0] (wedge).polygon_file", "wedge.csv", "not found"]),
    ("polygon_file_two_points", OUTLINE, {"wedge.csv": "1.01 -0.01\n1.51 -0.01\n"},
     ["slides[0] (wedge).polygon_file", "2 points, fewer than 3"]),
    ("polygon_file_nan", OUTLINE, {"wedge.csv": "1.01 -0.01\n1.51 NaN\n1.51 -0.51\n"},
     ["polygon_file", "wedge.csv line 2", "NaN is not a finite number"]),
    ("polygon_file_crosses_itself", OUTLINE, {"wedge.csv": "1.01 -0.01\n1.51 -0.51\n1.51 -0.01\n1.3 -0.6\n"},
     ["polygon_file", "wedge.csv", "the outline crosses itself", "line 1 to line 2", "line 3 to line 4"]),
    ("polygon_m_and_polygon_file", OUTLINE.replace('polygon_file = "wedge.csv"', 'polygon_file = "wedge.csv"\n'
                                                   'polygon_m = [[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]'),
     {"wedge.csv": "1.01 -0.01\n1.51 -0.01\n1.51 -0.51\n"}, ["polygon_file", "conflicts with polygon_m"]),
    ("polygon_file_with_a_shape", _slide_edit("length_m = 0.5", 'length_m = 0.5\npolygon_file = "wedge.csv"'), {},
     ['polygon_file: not a parameter of shape = "wedge"']),
    ("polygon_m_crosses_itself",
     POLYGON_WEDGE.replace("[[1.01, -0.01], [1.51, -0.01], [1.51, -0.51]]", "[[1.01, -0.01], [1.51, -0.51], [1.51, -0.01], "
                                                                          "[1.3, -0.6]]", 1),
     {}, ["slides[0] (wedge).polygon_m", "crosses itself", "point 0 to point 1"]),
]


@pytest.mark.serial
@pytest.mark.parametrize("text,files,names", [g[1:] for g in GEOMETRY_FILES], ids=[g[0] for g in GEOMETRY_FILES])
def test_bad_geometry_file_refused(tmp_path, text, files, names):
    """One line naming the key, the file and the line where there is one; exit 2; nothing written."""
    for name, content in files.items():
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    case = tmp_path / "bad.toml"
    case.write_text(text)
    out = tmp_path / "out"
    r = run_isph([case, "--out", out], cwd=tmp_path, timeout=120)
    _refused(r, names[0])
    for name in names[1:]:
        assert name in r.stderr, r.stderr
    assert not out.exists()


@pytest.mark.serial
@pytest.mark.parametrize("ranks", [1, 2])
def test_refusal_after_petsc_options_is_one_line(tmp_path, ranks):
    """A refusal once PETSc has its options (--out naming a file, with PETSc options that no solver
    read) is the one line: no "WARNING! There are options you set that were not used!" after it."""
    blocker = tmp_path / "results.txt"
    blocker.write_text("earlier results")
    r = run_isph([ROOT / "runs" / "dambreak.toml", "--out", blocker, "-ppe_ksp_type", "gmres", "-ppe_ksp_monitor",
                  "--quiet"], ranks=ranks, cwd=tmp_path, timeout=120)
    _refused(r, "--out")
    assert r.stderr.count("\n") == 1 and r.stdout == "", r.stderr + r.stdout
    assert blocker.read_text() == "earlier results"


@pytest.mark.serial
def test_bench_refuses_a_bad_case(tmp_path):
    """bench's --case is checked as the run's is: one line, no traceback."""
    path = tmp_path / "bad.toml"
    path.write_text(_edit("cfl = 0.2", "cfl = 2.0"))
    r = run_isph(["bench", "--case", path, "--end-time", "0.01", "-ppe_ksp_type", "cg"], cwd=tmp_path, timeout=120)
    _refused(r, "time.cfl")
    assert r.stderr.count("\n") == 1, r.stderr


@pytest.mark.serial
@pytest.mark.parametrize("cmd,key", [(["bench", "--sizes", "many"], "--sizes"), (["bench", "--end-time", "-1"], "--end-time")])
def test_bench_usage_error_is_one_line_on_two_ranks(tmp_path, cmd, key):
    r = run_isph(cmd, ranks=2, cwd=tmp_path, timeout=120)
    _refused(r, key)
    assert r.stdout == ""


@pytest.mark.serial
def test_potential_flow_refusal_is_one_line(tmp_path):
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "isph_mpi.potential_flow", tmp_path / "nope.toml", "--out", tmp_path / "o"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("isph_mpi.potential_flow: error: case file") and "not found" in r.stderr
    assert not (tmp_path / "o").exists()
