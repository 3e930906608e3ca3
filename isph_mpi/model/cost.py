"""What a run of a case costs before it runs: its number of steps and its wall time
(``python -m isph_mpi check``).

The step is adaptive (:meth:`isph_mpi.simulation.solver.Simulation.next_dt`), so the count is a
range: at least ``end_s / dt_max_s`` steps (the step at its cap), at most the steps of a CFL
step with the case's fast speed, Ritter's dam-break front speed ``2 sqrt(g H)`` (or
``solver.fast_speed_m_s``): the water of a slide or wave case moves slower than that, and its
runs sit in the lower part (Heinrich at 2 cm to 3 s: 600-3,614 estimated, 973 run), a dam
break in the upper (Koshizuka & Oka at a/40 to 1.5 s: 750-5,351 estimated, 4,976 run). The time
is the count times the particles times the cost of a particle-step that ``bench`` measured on
this machine (``bench_results/bench_<ranks>rank(s).json``, written by ``python -m isph_mpi
bench``), at the benchmark size nearest the case's.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

#: where ``bench`` writes its figures (the checkout's bench_results/)
BENCH_DIR = Path(__file__).resolve().parents[2] / "bench_results"


def step_range(case):
    """``(fewest, most)`` steps of a run of ``case`` from ``time.start_s`` to ``time.end_s``."""
    duration = case.end_s - case.start_s
    dt_cfl = case.cfl * case.h_m / case.fast_speed if case.fast_speed > 0 else case.dt_max_s
    dt_force = case.force_factor * math.sqrt(case.h_m / max(math.hypot(*case.gravity_m_s2), 1e-12))
    fewest = duration / min(case.dt_max_s, dt_force)
    most = duration / min(case.dt_max_s, dt_force, dt_cfl)
    return int(math.ceil(fewest)), int(math.ceil(most))


def particle_step_cost(n_ranks, n_particles, bench_dir=BENCH_DIR):
    """``(seconds per particle-step, what it is from)`` measured by ``bench`` on ``n_ranks`` ranks
    at the size nearest ``n_particles``, or ``(None, why not)`` when there is no such file."""
    path = Path(bench_dir) / f"bench_{n_ranks}rank{'s' if n_ranks > 1 else ''}.json"
    try:
        record = json.loads(path.read_text())
        results = [r for r in record["results"] if r.get("cost_per_particle_step_us")]
        best = min(results, key=lambda r: abs(math.log(r["n_particles"] / max(n_particles, 1))))
    except (OSError, ValueError, KeyError, TypeError):
        ranks = f"{n_ranks} rank{'s' if n_ranks > 1 else ''}"
        return None, f"no benchmark on {ranks} (run python -m isph_mpi bench)"
    return (best["cost_per_particle_step_us"] * 1e-6,
            f"{best['cost_per_particle_step_us']:.2g} us per particle-step, bench at {best['n_particles']:,} "
            f"particles on {record.get('cores', '?')} cores ({record.get('cpu_model', '?')})")


def describe(case, n_particles, n_ranks, bench_dir=BENCH_DIR):
    """One line: the step range and, where ``bench`` has measured this machine, the wall time."""
    fewest, most = step_range(case)
    cost, basis = particle_step_cost(n_ranks, n_particles, bench_dir)
    line = f"{fewest:,}-{most:,} steps to t = {case.end_s:g} s"
    if cost is None:
        return f"{line}; run time: {basis}"
    lo, hi = (n * n_particles * cost for n in (fewest, most))
    ranks = f"{n_ranks} rank{'s' if n_ranks > 1 else ''}"
    return f"{line}; about {_duration(lo)} to {_duration(hi)} on {ranks} ({basis})"


def _duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
