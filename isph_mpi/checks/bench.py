"""Benchmark: the dam break at ~20k and ~100k particles on the ranks this was started with, or
the time to solution of any case.

    mpirun -n 2 python -m isph_mpi bench [--sizes 20000 100000] [--steps 40] [--json FILE] [PETSc options]
    mpirun -n 2 python -m isph_mpi bench --case CASE.toml --end-time T [--spacing DX] [--json FILE]

For each size it runs ``--warmup`` steps (JIT, first GAMG set-up), then ``--steps`` timed steps
of the dam break from rest, and prints per-phase times, PPE iterations, particle-steps per second
and the memory per rank above the start-up baseline (RSS after imports and JIT, before the
particles exist). Figures also go to a JSON file (default ``bench_results/bench_<ranks>ranks.json``).

With ``--end-time`` it runs ``--case`` from its start to T instead (no snapshots, gauges or
checkpoints: the time loop alone, after a JIT warm-up on a coarser copy) and reports the time to
solution in wall seconds per simulated second, with the phase split (default JSON
``bench_results/time_<case>_<dx in mm>mm_<ranks>ranks.json``). Every JSON holds the machine's core count and
processor model.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from ..cmdline import OneLineParser, split_petsc_options
from ..host import machine


def _rss():
    from ..simulation.run import current_rss_bytes

    return current_rss_bytes()


def main(argv=None):
    """``python -m isph_mpi bench`` (module docstring) on the ranks of ``MPI.COMM_WORLD``;
    ``argv`` the arguments after ``bench`` (default ``sys.argv[1:]``), PETSc options among them.
    Prints the figures on rank 0, writes the JSON file there and returns 0."""
    ours, petsc_args = split_petsc_options(list(sys.argv[1:] if argv is None else argv))
    from mpi4py import MPI  # cli.main has started MPI: the parser's one-line errors come from rank 0

    p = OneLineParser(
        prog="python -m isph_mpi bench",
        description="Benchmark: the dam break at about 20k and 100k particles on the ranks this was started with, "
                    "or with --case and --end-time the time to solution of any case. Any -ppe_... or other PETSc "
                    "option is passed to PETSc.")
    p.rank = MPI.COMM_WORLD.Get_rank()
    p.add_argument("--sizes", type=int, nargs="+", default=[20000, 100000],
                   help="the particle counts to run the dam break at (default 20000 100000)")
    p.add_argument("--steps", type=int, default=40, help="timed steps per size")
    p.add_argument("--warmup", type=int, default=5, help="untimed steps before timing")
    p.add_argument("--json", metavar="FILE",
                   help="the JSON file to write (default bench_results/bench_<ranks>ranks.json, with --end-time "
                        "bench_results/time_<case>_<dx in mm>mm_<ranks>ranks.json)")
    p.add_argument("--case", default=str(Path(__file__).resolve().parents[2] / "runs" / "dambreak.toml"),
                   help="the case (default runs/dambreak.toml)")
    p.add_argument("--end-time", type=float, help="time to solution: run --case to this time (s)")
    p.add_argument("--spacing", type=float, help="with --end-time: override particles.spacing_m (m)")
    args = p.parse_args(ours)
    if args.end_time is not None and not args.end_time > 0:
        p.error(f"--end-time {args.end_time}: give a positive time in s")

    import petsc4py

    petsc4py.init([sys.argv[0]] + petsc_args)
    import numpy as np
    from mpi4py import MPI

    from ..model.case import load_case
    from ..simulation.run import peak_rss_bytes
    from ..simulation.solver import Simulation

    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    base_case = load_case(args.case)
    if args.end_time is not None:
        return time_to_solution(base_case, args, comm)
    _warm_up(base_case, comm)
    results = []
    for target in args.sizes:
        a = base_case.water[0].box_m[1] - base_case.water[0].box_m[0]
        hgt = base_case.water[0].box_m[3] - base_case.water[0].box_m[2]
        # fluid ~ a*hgt/dx^2, walls ~ 3 layers along the tank perimeter: solve for dx
        perim = sum(math.dist(a, b) for w in base_case.walls for a, b in zip(w.points_m, w.points_m[1:]))
        dx = (3 * perim + math.sqrt(9 * perim ** 2 + 4 * target * a * hgt)) / (2 * target)
        case = base_case.with_overrides(spacing_m=dx)
        comm.Barrier()
        baseline = _rss()
        sim = Simulation(case, comm)
        sim.initialise()
        n_fluid, n_total = sim.global_counts()
        for _ in range(args.warmup):
            sim.step(sim.next_dt())
        sim.timers.seconds.clear()
        sim.ppe_iterations.clear()
        comm.Barrier()
        t0 = time.perf_counter()
        for _ in range(args.steps):
            sim.step(sim.next_dt())
        comm.Barrier()
        elapsed = time.perf_counter() - t0
        phases = {k: comm.allreduce(v, op=MPI.MAX) for k, v in sorted(sim.timers.seconds.items())}
        n_local_max = comm.allreduce(sim.owned.n_local, op=MPI.MAX)
        above = peak_rss_bytes() - baseline
        above_max = comm.allreduce(above, op=MPI.MAX)
        per_particle = comm.allreduce(above / max(sim.owned.n_local, 1), op=MPI.MAX)
        res = {
            "target_particles": target,
            "n_particles": n_total,
            "n_fluid": n_fluid,
            "spacing_m": dx,
            "n_ranks": size,
            "steps": args.steps,
            "seconds": elapsed,
            "seconds_per_step": elapsed / args.steps,
            "particle_steps_per_second": n_total * args.steps / elapsed,
            "cost_per_particle_step_us": 1e6 * elapsed / (n_total * args.steps),
            "phase_seconds": phases,
            "ppe_solve_fraction": phases.get("ppe_solve", 0.0) / elapsed,
            "ppe_iterations_mean": float(np.mean(sim.ppe_iterations)),
            "max_particles_per_rank": n_local_max,
            "memory_above_baseline_bytes_max_rank": above_max,
            "memory_above_baseline_bytes_per_particle_max_rank": per_particle,
            "ksp": "/".join(sim.solver.view()),
        }
        results.append(res)
        if rank == 0:
            print(f"\n== dam break, {n_total} particles ({n_fluid} fluid), dx = {dx * 1e3:.3f} mm, {size} rank(s), "
                  f"{args.steps} steps, KSP {res['ksp']}")
            print(f"   {res['particle_steps_per_second']:.3g} particle-steps/s, {res['seconds_per_step'] * 1e3:.1f} ms/step, "
                  f"{res['cost_per_particle_step_us']:.2f} us per particle-step")
            print(f"   PPE: {res['ppe_iterations_mean']:.1f} iterations, {100 * res['ppe_solve_fraction']:.0f} % of the step")
            print("   phases (s, slowest rank): " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items()))
            print(f"   memory above baseline: {above_max / 2**20:.1f} MiB on the fullest rank, "
                  f"{per_particle:.0f} B per owned particle")
        del sim
    if rank == 0:
        out = Path(args.json or f"bench_results/bench_{size}ranks.json")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({**machine(), "results": results}, indent=2) + "\n")
        print(f"\nwritten {out}")
    return 0


def _warm_up(case, comm):
    """Two steps of a coarser copy of ``case``: the JIT compilation is then out of the baseline
    memory and out of the timings."""
    from ..simulation.solver import Simulation

    sim = Simulation(case.with_overrides(spacing_m=case.spacing_m * 2), comm)
    sim.initialise()
    for _ in range(2):
        sim.step(sim.next_dt())


def time_to_solution(base_case, args, comm):
    """``bench --case --end-time``: the case's time loop from its start to ``args.end_time``."""
    import numpy as np
    from mpi4py import MPI

    from ..simulation.run import peak_rss_bytes, plan_dt
    from ..simulation.solver import Simulation

    rank, size = comm.Get_rank(), comm.Get_size()
    case = base_case.with_overrides(spacing_m=args.spacing, end_s=args.end_time)
    _warm_up(case, comm)
    sim = Simulation(case, comm)
    sim.initialise()
    n_fluid, n_total = sim.global_counts()
    comm.Barrier()
    t0 = time.perf_counter()
    particle_steps = 0  # this rank's; summed over the ranks once, after the loop
    while sim.t < args.end_time - 1e-12:
        sim.step(plan_dt(sim, args.end_time))
        particle_steps += sim.owned.n_local
    comm.Barrier()
    particle_steps = comm.allreduce(particle_steps)
    elapsed = time.perf_counter() - t0
    simulated = sim.t - case.start_s
    phases = {k: comm.allreduce(v, op=MPI.MAX) for k, v in sorted(sim.timers.seconds.items())}
    res = {"case": case.name, "case_file": str(args.case), "spacing_m": case.spacing_m, "n_particles": n_total,
           "n_fluid": n_fluid, "n_ranks": size, "simulated_seconds": simulated, "wall_seconds": elapsed,
           "wall_seconds_per_simulated_second": elapsed / simulated, "steps": sim.step_count,
           "particle_steps_per_second": particle_steps / elapsed, "phase_seconds": phases,
           "ppe_iterations_mean": float(np.mean(sim.ppe_iterations)), "peak_rss_bytes": peak_rss_bytes(),
           "ksp": "/".join(sim.solver.view())}
    if rank == 0:
        print(f"\n== {case.name}: {n_total} particles ({n_fluid} fluid), dx = {case.spacing_m * 1e3:.3g} mm, "
              f"{size} rank(s), 0 -> {args.end_time:g} s")
        print(f"   {elapsed:.1f} s wall time = {res['wall_seconds_per_simulated_second']:.1f} s per simulated second, "
              f"{sim.step_count} steps, {res['particle_steps_per_second']:.3g} particle-steps/s, "
              f"PPE {res['ppe_iterations_mean']:.1f} iterations")
        print("   phases (s, slowest rank): " + ", ".join(f"{k} {v:.2f}" for k, v in phases.items()))
        out = Path(args.json or f"bench_results/time_{case.name}_{case.spacing_m * 1e3:g}mm_{size}ranks.json")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({**machine(), "results": [res]}, indent=2) + "\n")
        print(f"written {out}")
    return 0
