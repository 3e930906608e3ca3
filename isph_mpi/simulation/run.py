"""Run a case: output folder, snapshot schedule, summary and provenance around :class:`Simulation`."""
from __future__ import annotations

import logging
import os
import platform
import resource
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from .. import __version__
from ..host import git_hash
from ..io.checkpoint import write_checkpoint
from ..io.output import SnapshotWriter, atomic_write_text, point_fields, vtk_field_data, write_json
from .monitors import Monitors
from .solver import Counters, RunFailure, Simulation

log = logging.getLogger("isph_mpi")


def provenance(case, comm, solver):
    """The run's provenance (provenance.json and the VTK files' field data): version, git hash,
    case file and its SHA-256, rank count, the PETSc options in use, library versions, command
    line and host."""
    import numba
    import petsc4py
    from petsc4py import PETSc

    return {
        "isph_mpi_version": __version__,
        "git_hash": git_hash(),
        "case_file": str(case.path) if case.path else None,
        "case_sha256": case.sha256,
        "n_ranks": comm.Get_size(),
        "petsc_options": solver.options_used() if solver else {},
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "numba": numba.__version__,
            "petsc4py": petsc4py.__version__,
            "petsc": ".".join(map(str, PETSc.Sys.getVersion())),
            "mpi": MPI.Get_library_version().splitlines()[0].strip(),
        },
        "command": sys.argv,
        "host": platform.node(),
    }


def copy_case_files(case, out):
    """Copy the files the case names (``case.files``: bathymetry, outlines, motion tables) into
    the run folder ``out`` at the paths the case names them by, beside the run's copy of the case
    (``out/case.toml``), so that the folder holds what builds the run again and its case.toml
    loads the same case, with the same hash a restart checks. A name that is absolute needs no
    copy; one that leaves the case's folder (``..``) cannot be placed beside the copy and is
    returned (the run logs it)."""
    outside = []
    for name, src in case.files:
        rel = Path(name)
        if rel.is_absolute():
            continue
        if ".." in rel.parts:
            outside.append(name)
            continue
        dst = Path(out) / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    return outside


def peak_rss_bytes():
    """The largest resident memory of this process so far, bytes."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def current_rss_bytes():
    """The resident memory of this process now, bytes (0 where /proc is not there)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def snapshot(sim, writer, index):
    """Write snapshot ``index`` of the owned particles (positions and point fields) at ``sim.t``."""
    o = sim.owned
    fields = point_fields(o.v, o.p, o.rho, o.kind, o.gid, sim.rank, o.fs)
    writer.write(index, sim.t, o.x, fields)


def plan_dt(sim, t_next):
    """Next dt, shortened so that steps land exactly on ``t_next`` without a tiny last step."""
    dt = sim.next_dt()
    remaining = t_next - sim.t
    if remaining <= dt * (1 + 1e-9):
        return remaining
    if remaining < 2 * dt:
        return 0.5 * remaining
    return dt


def _progress_bar(sim, case, elapsed, width=30):
    frac = min(max((sim.t - case.start_s) / (case.end_s - case.start_s), 0.0), 1.0)
    eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
    bar = "#" * int(width * frac) + "." * (width - int(width * frac))
    sys.stderr.write(f"\r t = {sim.t:8.4f} / {case.end_s:g} s [{bar}] {100 * frac:5.1f} %  "
                     f"{sim.step_count / max(elapsed, 1e-9):6.1f} steps/s  ETA {eta:6.0f} s ")
    sys.stderr.flush()


class Checkpointer:
    """When to write checkpoints (case section ``[checkpoint]``) and writing them."""

    def __init__(self, case, comm, out, t_now):
        self.case, self.comm = case, comm
        self.enabled = case.checkpoint_enabled
        self.root = Path(out) / "checkpoints"
        self.interval = case.checkpoint_interval_s
        self.next_t = t_now + self.interval if self.interval > 0 else None
        self.wall = case.checkpoint_wall_interval_s
        self.last_wall = time.perf_counter()
        self.last_step = None

    def due(self, sim, at_snapshot):
        """True (on every rank) if a checkpoint is due after this step: at the case's interval of
        simulated time, else at each snapshot, or when the wall-clock interval has passed."""
        if not self.enabled:
            return False
        if self.interval > 0:
            if sim.t >= self.next_t - 1e-12:
                while self.next_t <= sim.t + 1e-12:
                    self.next_t += self.interval
                return True
        elif at_snapshot:
            return True
        if self.wall > 0:
            late = time.perf_counter() - self.last_wall >= self.wall if self.comm.Get_rank() == 0 else None
            return bool(self.comm.bcast(late, root=0))
        return False

    def write(self, sim, run_state):
        """Write a checkpoint of ``sim`` with the run's own state ``run_state`` (a dict); returns its
        folder, or None if checkpoints are off or this step has one already."""
        if not self.enabled or self.last_step == sim.step_count:
            return None
        sim.check_health()  # never write a bad state over a good checkpoint
        glob, arrays, attrs, csr = sim.checkpoint_data()
        with sim.timers("checkpoint"):
            folder = write_checkpoint(self.root, self.comm, sim.step_count, arrays, attrs, csr,
                                      {"t": sim.t, "simulation": glob, "run": run_state}, self.case.checkpoint_keep)
        self.last_wall = time.perf_counter()
        self.last_step = sim.step_count
        log.info("checkpoint at step %d, t = %.6g s: %s", sim.step_count, sim.t, folder)
        return folder


def run_case(case, out_dir, comm=MPI.COMM_WORLD, write_vtk=True, max_steps=None, on_step=None, progress="log",
             restart=None):
    """Run ``case`` to its end time, writing into ``out_dir``. Returns ``(summary, sim)``: the
    summary dict (as summary.json holds it) and the :class:`Simulation` at the end.

    ``on_step(sim)`` is called after every step (tests use it to collect series). ``progress``:
    ``"bar"`` draws a progress bar on rank 0's terminal, ``"log"`` writes a log line every 100
    steps or 30 s (the default when not attached to a terminal), None neither. ``restart``: a
    checkpoint folder (see :mod:`isph_mpi.io.checkpoint`) to continue from; the run goes on in
    ``out_dir`` (normally the folder that holds the checkpoint): snapshots, gauges and time
    series continue where the checkpoint left them, without gaps or repeats.
    """
    rank = comm.Get_rank()
    out = Path(out_dir)
    wall0 = time.perf_counter()
    sim = Simulation(case, comm)
    resumed = None
    if restart:
        resumed = sim.restore(restart)["run"]
    else:
        sim.initialise()
    step0 = sim.step_count
    mem_baseline = current_rss_bytes()
    n_fluid, n_total = sim.global_counts()
    prov = provenance(case, comm, sim.solver)
    if restart:
        if resumed["case_sha256"] != prov["case_sha256"]:  # the command line refuses this without --force
            log.warning("restart: the case file differs from the one the checkpoint was written with")
        prov["restarted_from"] = str(restart)
        prov["previous_segments"] = resumed["segments"]
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "case.toml", case.text)
        for name in copy_case_files(case, out):
            log.warning("%s lies outside the case's folder: the run folder's case.toml does not find it", name)
        write_json(out / "provenance.json", prov)
        log.info("case %s: %d fluid + %d boundary particles on %d ranks, dx = %g m%s",
                 case.name, n_fluid, n_total - n_fluid, comm.Get_size(), case.spacing_m,
                 f"; restarted at step {sim.step_count}, t = {sim.t:.6g} s from {restart}" if restart else "")
    comm.Barrier()
    writer = SnapshotWriter(out, comm, field_data=vtk_field_data(prov)) if (write_vtk and case.vtk_enabled) else None
    pending = [t for t in case.snapshot_times() if t > sim.t + 1e-12]
    prov_line = (f"isph_mpi {prov['isph_mpi_version']} git {prov['git_hash']} case {case.name} "
                 f"sha256 {prov['case_sha256'][:16]} ranks {prov['n_ranks']}")
    monitors = Monitors(sim, out if rank == 0 else None, prov_line,
                        resume=(resumed["csv_bytes"], resumed["next_sample_t"]) if resumed else None)
    if resumed:
        k_snap = resumed["k_snap"]
        mass0, vol0 = resumed["mass0"], resumed["vol0"]
        if writer:
            writer.entries = [tuple(e) for e in resumed["pvd_entries"]]
    else:
        k_snap = 0
        if writer:
            with sim.timers("output"):
                snapshot(sim, writer, k_snap)
        k_snap += 1
        monitors.sample(force=True)
        mass0, vol0 = sim.total_mass(), sim.fluid_volume()
    segments = (resumed["segments"] if resumed else []) + [
        {"from_step": step0, "n_ranks": comm.Get_size(), "git_hash": prov["git_hash"]}]
    checkpointer = Checkpointer(case, comm, out, sim.t)

    def run_state():
        """What a restart needs of the run besides the particles: output counters and offsets."""
        return {"case_sha256": prov["case_sha256"], "k_snap": k_snap,
                "pvd_entries": writer.entries if writer else [], "csv_bytes": monitors.sizes(),
                "next_sample_t": monitors.next_times, "mass0": mass0, "vol0": vol0, "segments": segments}

    t_loop = time.perf_counter()
    last_report = t_loop
    failure = None
    try:
        while pending and not (max_steps and sim.step_count >= max_steps):
            t_next = pending[0]
            dt = plan_dt(sim, t_next)
            sim.step(dt)
            at_snapshot = abs(sim.t - t_next) < 1e-12
            if at_snapshot:
                sim.t = t_next
            with sim.timers("monitors"):
                monitors.sample()
            if on_step:
                on_step(sim)
            if rank == 0 and progress == "bar" and time.perf_counter() - last_report > 0.5:
                last_report = time.perf_counter()
                _progress_bar(sim, case, last_report - t_loop)
            elif rank == 0 and progress == "log" and (sim.step_count % 100 == 0
                                                      or time.perf_counter() - last_report > 30):
                last_report = time.perf_counter()
                elapsed = last_report - t_loop
                frac = (sim.t - case.start_s) / (case.end_s - case.start_s)
                eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
                log.info("step %d  t = %.4f s (%.0f %%)  dt = %.3g s  PPE its %d  %.1f steps/s  ETA %.0f s",
                         sim.step_count, sim.t, 100 * frac, dt, sim.ppe_iterations[-1],
                         (sim.step_count - step0) / elapsed, eta)
            stopping = bool(max_steps and sim.step_count >= max_steps)
            if at_snapshot or stopping:
                # a run stopped by max_steps ends with a snapshot of where it stopped
                if at_snapshot:
                    pending.pop(0)
                if writer:
                    with sim.timers("output"):
                        snapshot(sim, writer, k_snap)
                k_snap += 1
            if checkpointer.due(sim, at_snapshot):
                checkpointer.write(sim, run_state())
        checkpointer.write(sim, run_state())  # the state at the end, to extend the run with --end-time
    except RunFailure as exc:
        failure = exc
    loop_seconds = time.perf_counter() - t_loop
    if rank == 0 and progress == "bar":
        _progress_bar(sim, case, loop_seconds)
        sys.stderr.write("\n")
    monitors.close()
    n_fluid_end, n_total_end = sim.global_counts()
    vol_end, drops_end = sim.fluid_measure()
    mem_peak = comm.allreduce(peak_rss_bytes(), op=MPI.MAX)
    phases = {k: comm.allreduce(v, op=MPI.MAX) for k, v in sorted(sim.timers.seconds.items())}
    its = sim.ppe_iterations
    summary = {
        "case": case.name,
        "n_fluid": n_fluid,
        "n_boundary": n_total - n_fluid,
        "n_particles": n_total,
        "n_ranks": comm.Get_size(),
        "spacing_m": case.spacing_m,
        "realisation": case.realisation,
        "steps": sim.step_count,
        "steps_this_run": sim.step_count - step0,
        "restarted_from": str(restart) if restart else None,
        "t_end": sim.t,
        "wall_seconds": time.perf_counter() - wall0,
        "loop_seconds": loop_seconds,
        "phase_seconds": phases,
        "ppe_iterations_mean": float(np.mean(its)) if its else 0.0,
        "ppe_iterations_max": int(np.max(its)) if its else 0,
        "particle_steps_per_second": n_total * (sim.step_count - step0) / loop_seconds if loop_seconds > 0 else 0.0,
        "mass_relative_change": (sim.total_mass() - mass0) / mass0,
        "fluid_volume_relative_change": (vol_end - vol0) / vol0,
        "spray_particles": drops_end,
        "particles_conserved": (n_fluid_end, n_total_end) == (n_fluid, n_total),
        "fast_speed_m_s": case.fast_speed,
        **{Counters.SUMMARY_KEYS[k]: v for k, v in sim.counters.totals(comm).items()},
        "fluid_particle_steps": n_fluid * (sim.step_count - step0),
        "ppe_fallback_solves": sim.solver.fallbacks,
        "ppe_preconditioner_setups": sim.solver.setups,
        "peak_rss_bytes_max_rank": mem_peak,
        "memory_baseline_bytes": mem_baseline,
        "slides": [{"name": sl.name, "s_m": m.state.s, "v_m_s": m.state.v, "stopped": m.state.stopped,
                    "stop_time_s": getattr(m, "stop_time", None), "peak_speed_m_s": getattr(m, "peak_speed", 0.0)}
                   for sl, m in zip(case.slides, sim.slides)],
        "status": "failed" if failure else "completed",
        "failure": {"cause": failure.cause, "message": str(failure)} if failure else None,
        "provenance": prov,
    }
    if rank == 0:
        write_json(out / "summary.json", summary)
        log.info("%s: %d steps to t = %.4f s in %.1f s (%.3g particle-steps/s)%s", summary["status"],
                 sim.step_count, sim.t, summary["wall_seconds"], summary["particle_steps_per_second"],
                 f"; {failure}" if failure else "")
    if failure:
        raise failure
    return summary, sim
