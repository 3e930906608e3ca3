"""In-run series: free-surface gauges, run-up on a beach, slide motion (CSV files in the output folder).

All three are correct on any number of ranks: each rank evaluates the kernel-smoothed fluid
indicator (:mod:`isph_mpi.physics.indicator`) at the sample points inside its own slab, from its
owned and halo particles, and the results are combined with one reduction.

* Gauge elevation at ``x_g``: going up the vertical line through ``x_g`` from the bed, the point
  where the indicator first drops through 1/2 (sampled every dx/4, refined by linear
  interpolation; spray above the water column does not count), minus the still-water level
  y = 0 (docs/method.md §10). The indicator falls through 1/2 half a spacing above the top
  particle row, which is where the water's surface is: still water reads 0 (to 2e-5 m).
* Run-up: along the beach line, offset dx/2 into the water, the most up-beach point where the
  indicator is at least 1/2; reported as its height above the SWL and its distance along the
  beach from the beach's lower end.
* Pressure probe at a point ``x_p`` (on a wall or in the water): the kernel (Shepard) average
  over the fluid particles within 2h of the point of each particle's pressure carried to the
  point along its own pressure gradient, the one the last corrector applied,
  ``p(x_p) = max(sum_j W_pj (p_j + grad p_j . (x_p - x_j)) / sum_j W_pj, 0)`` at the step's end
  positions (before shifting), clamped at 0 as wall pressures are in PySPH's SISPH (a thin
  sheet below the point would otherwise extrapolate to suction); 0 (the air) where no fluid
  particle is within 2h. Before the first step (water at rest) ``grad p_j = rho0 g``. Each rank
  sums over its owned particles and one reduction combines them, so a probe reads the same
  on any rank count. Sampled every ``probes.interval_s`` into ``pressure.csv`` (Pa).

  The corrector's gradient rather than the hydrostatic ``rho0 g`` or the PPE's Neumann
  extension: integrated up the Buchner (H/30) far wall it gives 0.81 of the force the water's
  momentum balance needs over the impact (0.67 hydrostatic; 1.39 with the extension, which on
  Lobovsky read 31 rho g H at the front's first touch). Measurements:
  docs/notes/probes_and_gauges.md.

Rank 0 appends one line per sample and flushes, so a killed run leaves readable CSV files.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

from ..physics.indicator import carried_pressure, carried_pressure_sums, column_top, fluid_indicator


class Monitors:
    """The run's in-run series (module docstring): opens the CSV files on rank 0, samples them
    when due and appends one line per sample. Sampling is collective: every rank calls it."""

    def __init__(self, sim, out_dir, provenance_line="", resume=None):
        """``resume = (bytes per file, next sample time)`` continues the files of a run restarted
        from a checkpoint: each is cut back to its length at the checkpoint and appended to."""
        self.sim = sim
        self.case = sim.case
        self.comm = sim.comm
        self.out = out_dir
        self.files = {}
        # next sample times of the series (gauges, run-up, slide) and of the pressure probes; a
        # checkpoint of a run without probes holds one number
        nxt = resume[1] if resume is not None else self.case.start_s
        self.next_t, self.next_probe_t = (nxt, nxt) if not isinstance(nxt, (list, tuple)) else tuple(nxt)
        self.header = provenance_line
        self.resume_bytes = resume[0] if resume else None
        c = self.case
        if self.comm.Get_rank() == 0 and out_dir is not None:
            if c.gauges:
                self._open("gauges.csv", "time_s," + ",".join(f"{g.name}_eta_m" for g in c.gauges))
            if c.runup_beach_m:
                self._open("runup.csv", "time_s,runup_m,distance_along_beach_m")
            if c.slides:
                cols = []
                for sl in c.slides:
                    n = sl.name
                    cols += [f"{n}_s_m", f"{n}_v_m_s", f"{n}_a_m_s2", f"{n}_force_along_N_per_m",
                             f"{n}_force_normal_N_per_m"]
                self._open("slide.csv", "time_s," + ",".join(cols))
            if c.probes:
                self._open("pressure.csv", "time_s," + ",".join(f"{p.name}_Pa" for p in c.probes))

    def _open(self, name, header):
        if self.resume_bytes is not None and name in self.resume_bytes:
            fh = open(self.out / name, "r+")
            fh.truncate(self.resume_bytes[name])
            fh.seek(self.resume_bytes[name])
            self.files[name] = fh
            return
        fh = open(self.out / name, "w")
        if self.header:
            fh.write(f"# {self.header}\n")
        fh.write(header + "\n")
        fh.flush()
        self.files[name] = fh

    def due(self):
        """True when the gauges, run-up and slide series are due at the simulation's time."""
        return self.sim.t >= self.next_t - 1e-12

    @property
    def next_times(self):
        """The next sample times (checkpointed, see :meth:`__init__`)."""
        return [self.next_t, self.next_probe_t]

    def sample(self, force=False):
        """Sample what is due (everything with ``force``); returns the series values (or None
        if they were not due); probes go to pressure.csv on their own interval."""
        sim = self.sim
        c = self.case
        probes_due = bool(c.probes) and (force or sim.t >= self.next_probe_t - 1e-12)
        series_due = force or self.due()
        halo = None
        if series_due and (c.gauges or c.runup_beach_m):
            halo = sim.with_halo()
        if probes_due:
            values = self.probes()
            if self.comm.Get_rank() == 0 and self.files:
                self._line("pressure.csv", [f"{sim.t:.6f}"] + [f"{v:.6g}" for v in values])
            while self.next_probe_t <= sim.t + 1e-12:
                self.next_probe_t += c.probe_interval_s
        if not series_due:
            return None
        vals = {}
        if c.gauges or c.runup_beach_m:
            x_all, m_all, k_all = halo[:3]
            if c.gauges:
                vals["gauges"] = self.gauges(x_all, m_all, k_all)
            if c.runup_beach_m:
                vals["runup"] = self.runup(x_all, m_all, k_all)
        if self.case.slides:
            row = []
            for motion in sim.slides:
                st = motion.state
                f = np.asarray(st.force)
                row += [st.s, st.v, st.a, float(f @ motion.t_hat), float(f @ motion.n_hat)]
            vals["slide"] = row
        if self.comm.Get_rank() == 0 and self.files:
            t = f"{sim.t:.6f}"
            if "gauges" in vals:
                self._line("gauges.csv", [t] + [f"{v:.6f}" for v in vals["gauges"]])
            if "runup" in vals:
                self._line("runup.csv", [t] + [f"{v:.6f}" for v in vals["runup"]])
            if "slide" in vals:
                self._line("slide.csv", [t] + [f"{v:.6g}" for v in vals["slide"]])
        while self.next_t <= sim.t + 1e-12:
            self.next_t += self.case.gauge_interval_s
        return vals

    def _line(self, name, items):
        fh = self.files[name]
        fh.write(",".join(items) + "\n")
        fh.flush()

    def sizes(self):
        """Bytes written to each file so far (rank 0; every line is flushed)."""
        return {name: fh.tell() for name, fh in self.files.items()}

    def close(self):
        """Close the CSV files (rank 0)."""
        for fh in self.files.values():
            fh.close()
        self.files = {}

    # ---------------------------------------------------------------------------------------
    def probes(self):
        """Pressure (Pa) at each probe point (module docstring), the same on every rank."""
        sim = self.sim
        o = sim.owned
        if sim.last_pressure_field is None:
            x, p, grad_p = o.x, o.p, np.broadcast_to(sim.rho0 * sim.g, o.x.shape)
        else:
            x, p, grad_p = sim.last_pressure_field
        pts = np.array([pr.point_m for pr in self.case.probes], dtype=np.float64)
        local = carried_pressure_sums(pts, x, p, grad_p, o.kind, sim.h, sim.kernel)
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=MPI.SUM)
        return carried_pressure(pts, total)

    def _mine(self, xs):
        """Which sample x positions lie in this rank's slab."""
        sim = self.sim
        return (xs >= sim.cuts[sim.rank]) & (xs < sim.cuts[sim.rank + 1])

    def gauges(self, x_all, m_all, k_all):
        """Elevation (m above the still-water level, NaN where dry) at each gauge, the same on
        every rank; ``x_all``, ``m_all``, ``k_all``: the owned + halo positions (n, 2), masses and
        kinds. Collective."""
        sim = self.sim
        step = 0.25 * sim.dx
        y0, y1 = self.case.domain_box_m[2], self.case.domain_box_m[3]
        ys = np.arange(y0, y1, step)
        out = np.full(len(self.case.gauges), -np.inf)
        for k, g in enumerate(self.case.gauges):
            if not self._mine(np.array([g.x_m]))[0]:
                continue
            pts = np.column_stack([np.full(len(ys), g.x_m), ys])
            c = fluid_indicator(pts, x_all, m_all, k_all, len(x_all), sim.h, sim.kernel, sim.rho0)
            out[k] = column_top(c, ys, step)
        res = np.empty_like(out)
        self.comm.Allreduce(np.nan_to_num(out, nan=-1e30, neginf=-np.inf), res, op=MPI.MAX)
        return np.where(res < -1e29, np.nan, res)

    def runup(self, x_all, m_all, k_all):
        """Run-up on the beach line (module docstring) from the owned + halo particles, the same
        on every rank: ``[height above the still-water level (m), distance along the beach from
        its lower end (m)]``, NaNs where the beach is dry. Collective."""
        sim = self.sim
        (xa, ya), (xb, yb) = self.case.runup_beach_m
        a, b = np.array([xa, ya]), np.array([xb, yb])
        if ya < yb:  # a = upper end
            a, b = b, a
        length = np.linalg.norm(b - a)
        t_hat = (b - a) / length  # down the beach
        n_up = np.array([-t_hat[1], t_hat[0]])
        if n_up[1] < 0:
            n_up = -n_up
        s = np.arange(0.0, length, 0.25 * sim.dx)
        pts = a + s[:, None] * t_hat + 0.5 * sim.dx * n_up
        mine = self._mine(pts[:, 0])
        best = np.inf
        if mine.any():
            c = fluid_indicator(pts[mine], x_all, m_all, k_all, len(x_all), sim.h, sim.kernel, sim.rho0)
            wet = np.flatnonzero(c >= 0.5)
            if len(wet):
                best = s[mine][wet[0]]
        best = self.comm.allreduce(best, op=MPI.MIN)
        if not np.isfinite(best):
            return [np.nan, np.nan]
        edge = a + best * t_hat
        return [float(edge[1]), float(length - best)]
