"""Command line: ``python -m isph_mpi CASE.toml [options] [PETSc options]``, ``check`` and ``bench``;
``validate``, ``plot``, ``keys`` (the case-file reference) and ``--version`` are answered before
MPI is started.

Under ``mpirun -n N`` every rank parses the same arguments and validates the same case file, so
a bad case ends all ranks with exit status 2 and one message (from rank 0). Before anything is
allocated or written, the run is also refused (exit 2, one line) if its estimated memory is more
than the machine has (:mod:`isph_mpi.model.memory`), if PETSc refuses its PPE options, or if the output
folder cannot be made; rank 0 checks these and tells the others. A run that goes unstable ends
all ranks with exit status 3. Any other exception aborts the whole MPI job (the semantics of
``python -m mpi4py``) instead of leaving the other ranks waiting.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import shutil
import sys
from pathlib import Path

from .cmdline import EXIT_BAD_INPUT, EXIT_RUN_FAILED, OneLineParser, fail, split_petsc_options

def _max_memory_gb(text):
    v = float(text)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(text)
    return v


_max_memory_gb.__name__ = "size in GB"  # argparse names the type in its message


def _memory_option(p):
    p.add_argument("--max-memory", type=_max_memory_gb, metavar="GB",
                   help="refuse a run estimated to need more memory than this (default: the memory "
                        "available on this machine, MemAvailable)")


def _run_parser(rank=0):
    p = OneLineParser(
        prog="python -m isph_mpi",
        description="Run an ISPH case. Any -ppe_... or other PETSc option (e.g. -ppe_ksp_type gmres "
                    "-ppe_pc_type ilu -ppe_ksp_monitor -log_view) is passed to PETSc.",
        epilog="Other commands: 'python -m isph_mpi check CASE.toml [--plot FILE.png]', 'python -m isph_mpi bench', "
               "'python -m isph_mpi validate [--quick|--full]', 'python -m isph_mpi plot OUT', "
               "'python -m isph_mpi keys [--out FILE]' (the case-file reference); each has its own --help.")
    p.add_argument("--version", action=_VersionAction, help="print the version and the git hash of the code, and exit")
    p.add_argument("case", help="case file (TOML), e.g. runs/dambreak.toml")
    p.add_argument("--out", help="output folder (default output/<case name>)")
    p.add_argument("--end-time", type=float, help="override time.end_s (s)")
    p.add_argument("--spacing", type=float, help="override particles.spacing_m (m)")
    p.add_argument("--realisation", type=int, metavar="K",
                   help="start from the lattice displaced by a deterministic 1e-6 dx pattern number K (K >= 1; "
                        "0, the default, is the lattice as built): one more sample of a chaotic flow")
    p.add_argument("--restart", metavar="DIR|latest",
                   help="continue from a checkpoint: 'latest' (the newest in the output folder), a run's "
                        "output folder or one checkpoint folder (output/NAME/checkpoints/step_...); "
                        "the run goes on in the folder that holds the checkpoint, on any number of ranks")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing output folder (with --restart: accept a changed case file)")
    p.add_argument("--quiet", action="store_true",
                   help="only warnings and errors on the terminal (no progress bar or progress log)")
    p.add_argument("--no-vtk", action="store_true", help="do not write particle snapshots")
    _memory_option(p)
    p.rank = rank
    return p


def _fail(rank, code, message):
    """End every rank with ``message`` (one line, from rank 0) and exit status ``code``. Once
    PETSc is initialised, ``-options_left false`` is set first, so that PETSc's finalisation adds
    no "options you set that were not used" list to the one line when the refusal came before a
    solver read the options."""
    petsc = sys.modules.get("petsc4py.PETSc")
    if petsc is not None and petsc.Sys.isInitialized():
        petsc.Options().setValue("options_left", "false")
    fail("isph_mpi", message, code, rank)


def _setup_logging(rank, quiet, log_file=None):
    logger = logging.getLogger("isph_mpi")
    logger.setLevel(logging.INFO)
    logger.handlers.clear()
    if rank == 0:
        h = logging.StreamHandler(sys.stderr)
        h.setLevel(logging.WARNING if quiet else logging.INFO)
        h.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
        logger.addHandler(h)
        if log_file:
            fh = logging.FileHandler(log_file)
            fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
            logger.addHandler(fh)
    return logger


def version_string():
    """``isph_mpi 0.2.0 (git abc1234)``: the package version and the checkout's short git hash
    (``-dirty`` when tracked files differ from it, ``unknown`` outside git)."""
    from . import __version__
    from .host import git_hash

    h = git_hash()
    short = h if h == "unknown" else h[:7] + ("-dirty" if h.endswith("-dirty") else "")
    return f"isph_mpi {__version__} (git {short})"


def _version():
    print(version_string())
    return 0


class _VersionAction(argparse.Action):
    """``--version`` among other arguments (alone, :func:`main` answers it before MPI starts)."""

    def __init__(self, option_strings, dest, help=None):
        super().__init__(option_strings, dest, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        if parser.rank == 0:
            print(version_string())
        parser.exit()


def _keys(argv):
    """``keys [--out FILE]``: the case-file reference (:mod:`isph_mpi.model.reference`) to stdout
    or to FILE."""
    p = OneLineParser(prog="python -m isph_mpi keys",
                      description="Write the case-file reference: every key of a case file with its section, type, "
                                  "unit, default, allowed values and meaning, and an example per section, from the "
                                  "schema in isph_mpi/model/case.py. docs/case_reference.md is its output.")
    p.add_argument("--out", metavar="FILE",
                   help="write the reference to this Markdown file (e.g. docs/case_reference.md) instead of printing "
                        "it")
    args = p.parse_args(argv)
    from .model.reference import case_reference

    text = case_reference()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    out = Path(args.out)
    if out.is_dir():
        _fail(0, EXIT_BAD_INPUT, f"--out: {out} is a folder; give a file name, e.g. --out {out / 'case_reference.md'}")
    part = out.with_name(f".{out.name}.part{os.getpid()}")
    try:
        part.write_text(text, encoding="utf-8")
        part.replace(out)  # a file that is there stays whole until the new one is complete
    except OSError as exc:
        part.unlink(missing_ok=True)
        _fail(0, EXIT_BAD_INPUT, f"--out: cannot write {out} ({exc.strerror}); give a file in a folder you can write")
    print(f"wrote {out}")
    return 0


def main(argv=None):
    """The command line: ``python -m isph_mpi CASE.toml [options] [PETSc options]`` runs a case;
    ``check``, ``bench``, ``validate``, ``plot`` and ``keys`` are sub-commands and ``--version``
    prints the version. ``argv`` defaults to ``sys.argv[1:]``; returns the exit status (bad input
    exits with status 2, a run that went unstable with 3)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "validate":
        # a serial driver that starts mpirun itself: it must not initialise MPI
        from .checks.validate import main as validate_main

        return validate_main(argv[1:])
    if argv and argv[0] == "plot":
        # reads a run's files only: it must not initialise MPI or PETSc
        from .io.run_plots import main as plot_main

        return plot_main(argv[1:])
    if argv and argv[0] in ("--version", "keys"):
        # a version string and a document from the schema: neither needs MPI
        return _version() if argv[0] == "--version" else _keys(argv[1:])
    from mpi4py import MPI

    from .model.case import CaseError

    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    try:
        if argv and argv[0] == "bench":
            from .checks.bench import main as bench_main

            return bench_main(argv[1:])
        if argv and argv[0] == "check":
            return _check(argv[1:], comm, rank)
        return _run(argv, comm, rank)
    except SystemExit:
        raise
    except CaseError as exc:  # bench's case file (run and check answer their own in _load)
        _fail(rank, EXIT_BAD_INPUT, str(exc))
    except BaseException:
        import traceback

        traceback.print_exc()
        sys.stderr.flush()
        if comm.Get_size() > 1:
            comm.Abort(1)
        raise


def _load(case_path, rank, spacing=None, end_time=None, realisation=None):
    from .model.case import CaseError, load_case

    try:
        case = load_case(case_path)
        if spacing is not None or end_time is not None or realisation is not None:
            case = case.with_overrides(spacing_m=spacing, end_s=end_time, realisation=realisation)
        return case
    except CaseError as exc:
        _fail(rank, EXIT_BAD_INPUT, str(exc))


def _check(argv, comm, rank):
    p = OneLineParser(prog="python -m isph_mpi check",
                      description="Validate a case file without running it and print its particle counts, the "
                                  "memory a run needs, its number of steps and its run time on this machine (from "
                                  "the figures bench measured here).")
    p.rank = rank
    p.add_argument("case", help="case file (TOML), e.g. runs/heinrich1992.toml")
    p.add_argument("--spacing", type=float, help="override particles.spacing_m (m)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the initial particles, walls, slides, gauges and probes to this PNG")
    _memory_option(p)
    args = p.parse_args(argv)
    case = _load(args.case, rank, spacing=args.spacing)
    _check_memory(case, comm, args)
    from .model.cost import describe as describe_cost
    from .model.memory import estimate_bytes
    from .simulation.solver import FLUID, generate_particles

    x, kind, _, _ = generate_particles(case)
    n_f = int((kind == FLUID).sum())
    if rank == 0:
        print(f"{case.name}: valid; {n_f} fluid + {len(x) - n_f} boundary particles at dx = {case.spacing_m} m; "
              f"about {estimate_bytes(case, comm.Get_size()) / 1e6:.0f} MB for a run on {comm.Get_size()} "
              f"rank{'s' if comm.Get_size() > 1 else ''} (isph_mpi.model.memory)")
        print(f"{case.name}: {describe_cost(case, len(x), comm.Get_size())}")
    if args.plot:
        _on_rank0(comm, lambda: _plot(case, x, kind, Path(args.plot)), OutputError)
        if rank == 0:
            print(f"wrote {args.plot}")
    return 0


def _plot(case, x, kind, path):
    """``check --plot``: the case's picture (:mod:`isph_mpi.io.plot`), or one line saying why not."""
    if path.suffix.lower() != ".png":
        raise OutputError(f"--plot: {path} is not a .png file name; give e.g. --plot {case.name}.png")
    try:
        from .io.plot import plot_case
    except ImportError:
        raise OutputError("--plot: matplotlib is not installed; pip install matplotlib (tools/setup.sh does)") from None
    try:
        plot_case(case, x, kind, path)
    except OSError as exc:
        raise OutputError(f"--plot: cannot write {path} ({exc.strerror}); give a file in a folder you can write") from None


def _on_rank0(comm, fn, *errors):
    """Call ``fn()`` on rank 0 only; if it raises one of ``errors`` (one-line messages), every
    rank ends with exit status 2 and rank 0 prints the message. Returns ``fn()``'s value on
    rank 0 and None elsewhere."""
    rank = comm.Get_rank()
    value = problem = None
    if rank == 0:
        try:
            value = fn()
        except errors as exc:
            problem = str(exc)
    problem = comm.bcast(problem, root=0)
    if problem:
        _fail(rank, EXIT_BAD_INPUT, problem)
    return value


def _check_memory(case, comm, args):
    """Refuse a case that needs more memory than the machine has (before anything is allocated)."""
    from .model.case import CaseError
    from .model.memory import available_bytes, check_memory

    given = args.max_memory is not None
    key = "--spacing" if args.spacing is not None else "particles.spacing_m"
    _on_rank0(comm, lambda: check_memory(case, comm.Get_size(), args.max_memory * 1e9 if given else available_bytes(),
                                         key, limit_from_option=given), CaseError)


def _run(argv, comm, rank):
    ours, petsc_args = split_petsc_options(argv)
    args = _run_parser(rank).parse_args(ours)
    case = _load(args.case, rank, spacing=args.spacing, end_time=args.end_time, realisation=args.realisation)
    _check_memory(case, comm, args)
    out = Path(args.out or Path("output") / case.name)
    checkpoint = None
    if args.restart:
        checkpoint, out = _restart_point(args, case, out, rank)
    import petsc4py

    petsc4py.init([sys.argv[0]] + petsc_args, comm=comm)
    from .parallel.ppe_solver import OptionsError, check_options

    _on_rank0(comm, lambda: check_options(case.petsc_options), OptionsError)
    if not args.restart:
        _on_rank0(comm, lambda: _prepare_output(out, case, args.force), OutputError)
    comm.Barrier()
    _setup_logging(rank, args.quiet, out / "run.log")
    from .simulation.run import run_case
    from .simulation.solver import RunFailure

    try:
        progress = None if args.quiet else ("bar" if sys.stderr.isatty() else "log")
        run_case(case, out, comm, write_vtk=not args.no_vtk, progress=progress, restart=checkpoint)
    except RunFailure as exc:
        _fail(rank, EXIT_RUN_FAILED, f"run stopped ({exc.cause}): {exc}")
    return 0


class OutputError(ValueError):
    """An output folder that cannot be used (``str(err)`` is one line: what and the fix)."""


#: files by which an output folder is known as one (``--force`` removes no other folder)
RUN_FILES = ("provenance.json", "summary.json", "run.log", "case.toml", "particles.pvd")


def _prepare_output(out, case, force):
    """Make the empty output folder ``out`` (rank 0), or say in one line why it cannot be.

    ``--force`` removes an existing folder only if it is a run's output (it holds one of
    :data:`RUN_FILES`) and does not hold the case file being run or the working directory."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out: {out} is a file, not a folder; give a folder name, e.g. --out output/{case.name}")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise OutputError(f"output folder {out} exists; pass --force to overwrite it, --out to "
                              f"choose another or --restart latest to continue it")
        here = out.resolve()
        inside = [p for p in (case.path, Path.cwd()) if p is not None and here in (p.resolve(), *p.resolve().parents)]
        if inside:
            raise OutputError(f"--out: {out} holds {inside[0]}, which --force would delete; choose another --out")
        if not any((out / name).exists() for name in RUN_FILES):
            raise OutputError(f"--out: {out} is not a run's output folder (it has none of {', '.join(RUN_FILES)}); "
                              f"--force overwrites only those: choose another --out")
        shutil.rmtree(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".isph_write_test{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        if created and out.is_dir():
            shutil.rmtree(out, ignore_errors=True)
        raise OutputError(f"--out: cannot create or write the folder {out} ({exc.strerror}); "
                          f"choose a folder you can write, e.g. --out output/{case.name}") from None


def _restart_point(args, case, out, rank):
    """The checkpoint folder and output folder of ``--restart`` (exit 2 if there is none)."""
    from .io.checkpoint import CheckpointError, find_checkpoint, read_marker

    if args.realisation:
        _fail(rank, EXIT_BAD_INPUT, "--realisation: a restart continues the particles of its checkpoint (a "
                                    "realisation is chosen at t = 0); drop --realisation")
    try:
        ckpt = find_checkpoint(out if args.restart == "latest" else args.restart)
    except CheckpointError as exc:
        _fail(rank, EXIT_BAD_INPUT, str(exc))
    run_dir = ckpt.parent.parent
    if args.out and Path(args.out).resolve() != run_dir.resolve():
        _fail(rank, EXIT_BAD_INPUT, f"--out: a restart continues in the folder of its checkpoint ({run_dir}); "
                                    f"drop --out or copy that folder first")
    info = read_marker(ckpt)
    if info["run"]["case_sha256"] != case.sha256 and not args.force:
        _fail(rank, EXIT_BAD_INPUT, f"case file {args.case} differs from the one {ckpt} was written with; "
                                    f"give the run's own {run_dir / 'case.toml'} or pass --force")
    dx_ckpt = _checkpoint_spacing(case, info)
    if abs(dx_ckpt - case.spacing_m) > 1e-6 * case.spacing_m:
        _fail(rank, EXIT_BAD_INPUT, f"--spacing: {ckpt} holds particles at dx = {dx_ckpt:.6g} m, the case asks for "
                                    f"{case.spacing_m:g} m; a restart keeps its spacing: drop --spacing or give "
                                    f"--spacing {dx_ckpt:.6g}")
    if info["t"] >= case.end_s - 1e-12:
        _fail(rank, EXIT_BAD_INPUT, f"--restart: {ckpt} is at t = {info['t']:g} s, the end time is {case.end_s:g} s; "
                                    f"pass --end-time to run further")
    return ckpt, run_dir


def _checkpoint_spacing(case, info):
    """The particle spacing of a checkpoint (its marker records none), from its particle mass
    ``rho0 / sum W`` over the lattice, which is a power of dx for a fixed h/dx."""
    from .physics.kernels import KERNEL_IDS, lattice_kernel_sum

    def mass(dx):
        return case.density_kg_m3 / lattice_kernel_sum(dx, case.h_factor * dx, KERNEL_IDS[case.kernel])

    m = mass(case.spacing_m)
    power = math.log2(mass(2 * case.spacing_m) / m)
    return case.spacing_m * (info["simulation"]["particle_mass"] / m) ** (1 / power)
