"""Shared helpers: load a case with changes, run it on a communicator, gather fields by gid."""
from pathlib import Path

import numpy as np

from isph_mpi.model.case import load_case

ROOT = Path(__file__).resolve().parent.parent


def case(name, **changes):
    c = load_case(ROOT / "runs" / f"{name}.toml")
    spacing = changes.pop("spacing_m", None)
    end = changes.pop("end_s", None)
    if spacing is not None or end is not None:
        c = c.with_overrides(spacing_m=spacing, end_s=end)
    for k, v in changes.items():
        if not hasattr(c, k):
            raise AttributeError(k)
        setattr(c, k, v)
    return c


def gather_by_gid(comm, sim):
    """All particles' fields on every rank, sorted by gid (test use only)."""
    o = sim.owned
    fields = {"gid": o.gid, "x": o.x, "v": o.v, "p": o.p, "rho": o.rho, "kind": o.kind, "fs": o.fs}
    out = {}
    for k, a in fields.items():
        out[k] = np.concatenate(comm.allgather(a))
    order = np.argsort(out["gid"])
    return {k: a[order] for k, a in out.items()}


def run_to(sim, t_end, on_step=None):
    """Step ``sim`` to ``t_end`` landing on it exactly."""
    from isph_mpi.simulation.run import plan_dt

    while sim.t < t_end - 1e-12:
        sim.step(plan_dt(sim, t_end))
        if on_step:
            on_step(sim)
    return sim


def gauge_series(c, comm, t_end, on_step=None):
    """Run case ``c`` on ``comm`` from the start to ``t_end``; returns the gauge samples (rows of
    time and one elevation per gauge, every gauges.interval_s) and the simulation. ``on_step``
    (optional) is called with the simulation after every step."""
    from isph_mpi.simulation.monitors import Monitors
    from isph_mpi.simulation.solver import Simulation

    sim = Simulation(c, comm)
    sim.initialise()
    monitors = Monitors(sim, None)
    rows = [[sim.t, *monitors.sample(force=True)["gauges"]]]

    def watch(s):
        vals = monitors.sample()
        if vals:
            rows.append([s.t, *vals["gauges"]])
        if on_step is not None:
            on_step(s)

    run_to(sim, t_end, on_step=watch)
    return np.array(rows), sim
