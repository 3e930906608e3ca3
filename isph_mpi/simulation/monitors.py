"""In-run series: free-surface gauges, run-up on a beach, slide motion (CSV files in the output folder).

All three are correct on any number of ranks: each rank evaluates the kernel-smoothed fluid
indicator (:mod:`isph_mpi.physics.indicator`) at the sample points inside its own slab, from its
owned and halo particles, and the results are combined with one reduction.

* Gauge elevation at ``x_g``: going up the vertical line through ``x_g`` from the top of the
  solid under it (the bed, or a slide at its current position), the point where the indicator
  first drops through 1/2 (sampled every dx/4, refined by linear interpolation; spray above the
  water column does not count), minus the still-water level y = 0 (docs/method.md §10). The
  indicator falls through 1/2 half a spacing above the top particle row, which is where the
  water's surface is: still water reads 0 (to 2e-5 m). Points inside a solid (behind a wall
  line, inside a slide) are never wet, so fluid that ended there does not start the column
  (:meth:`Monitors.column_on_solid`).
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
* Wall sensor (``probes.patch_m = D > 0``, one diameter for every probe): what a pressure
  transducer flush in the wall reads, the pressure the step gives the boundary over the
  sensor's face. Each probe then sits on a wall segment (``isph_mpi.model.case.sensor_site``,
  refused otherwise); the reading is the mean of the pressures that the step keeps on the wall
  particles (:func:`isph_mpi.physics.ppe.boundary_pressure`, the ``pressure`` of the VTK files)
  of the first boundary row, those dx/2 behind the wall line (``|d + dx/2| <= dx/4``), whose
  position ``s`` along the segment lies within D/2 of the probe's; where none does (D below the
  spacing) the nearest ones along the wall (ties all taken: a probe half-way between two
  particles reads their mean). A plain mean over the patch rather than a kernel-weighted
  interpolation along the wall: a transducer integrates over its face and nothing beyond it,
  and the kernel's 2h (2.6 dx) is wider than the sensors of the experiments at the cases'
  spacing (Lobovsky 4.2 mm, Buchner 9 mm against dx = 5 mm, 1 cm), so it would widen the patch
  threefold; docs/notes/wall_pressure_measurement.md gives the difference measured. The
  particles of the patch and the nearest-one distance are found once (one reduction); then
  each rank sums the pressure and count of its owned patch particles, and the probes' and
  sensors' sums share one reduction, so a sensor reads the same on any rank count. Written at
  the probes' sample times to ``sensors.csv`` (``<name>_sensor_Pa``; its comment line states the
  patch and the sampling), beside ``pressure.csv``, which stays as it was for its readers. Before
  the first step the wall particles carry no pressure (0).

  Both readings are of the solved fluid pressure: the sensor as the wall particles carry it (its
  extension to the wall with the continuous Neumann condition, without the PPE pairs' one-step
  approach term), the probe carried to the point along each particle's corrector gradient
  (docs/notes/wall_pressure_measurement.md).

Rank 0 appends one line per sample and flushes, so a killed run leaves readable CSV files.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI

from ..model import geometry
from ..model.case import sensor_site
from ..physics.indicator import carried_pressure, carried_pressure_sums, column_top, fluid_indicator
from ..physics.kinds import WALL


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
            if c.probes and c.probe_patch_m > 0:
                self._open("sensors.csv",
                           f"# wall sensors: the mean pressure of the first row of wall particles over a patch of "
                           f"diameter probes.patch_m = {c.probe_patch_m:g} m centred on each probe (at least the "
                           f"nearest particle), dx = {c.spacing_m:g} m, sampled at the first step end at or after "
                           f"every probes.interval_s = {c.probe_interval_s:g} s\n"
                           "time_s," + ",".join(f"{p.name}_sensor_Pa" for p in c.probes))
        self._sensor_sel = None  # per probe: (a, tangent, normal, s, half-width along the wall), found once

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
            values, sensed = self.readings()
            if self.comm.Get_rank() == 0 and self.files:
                self._line("pressure.csv", [f"{sim.t:.6f}"] + [f"{v:.6g}" for v in values])
                if sensed is not None:
                    self._line("sensors.csv", [f"{sim.t:.6f}"] + [f"{v:.6g}" for v in sensed])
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
        return self.readings()[0]

    def readings(self):
        """The probes' point pressures (Pa) and, with ``probes.patch_m > 0``, the wall sensors'
        readings (Pa; else None), the same on every rank (module docstring): one reduction for
        both. Collective."""
        sim = self.sim
        o = sim.owned
        if sim.last_pressure_field is None:
            x, p, grad_p = o.x, o.p, np.broadcast_to(sim.rho0 * sim.g, o.x.shape)
        else:
            x, p, grad_p = sim.last_pressure_field
        pts = np.array([pr.point_m for pr in self.case.probes], dtype=np.float64)
        local = carried_pressure_sums(pts, x, p, grad_p, o.kind, sim.h, sim.kernel)
        n_pt = local.size
        sensing = self.case.probe_patch_m > 0
        if sensing:
            local = np.concatenate([local.ravel(), self.sensor_sums().ravel()])
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=MPI.SUM)
        point = carried_pressure(pts, total[:n_pt].reshape(-1, 4))
        if not sensing:
            return point, None
        s = total[n_pt:].reshape(-1, 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            return point, np.where(s[:, 1] > 0, s[:, 0] / np.maximum(s[:, 1], 1.0), 0.0)

    def _first_row(self, k):
        """For probe ``k``'s wall segment: the owned wall particles of the first boundary row
        (dx/2 behind the line) along the segment, and their distance along it from the probe."""
        a, t, n, s_p, length = self._sensor_sites[k]
        o = self.sim.owned
        dx = self.case.spacing_m
        rel = o.x - a
        s = rel @ t
        d = rel @ n
        row = (o.kind == WALL) & (np.abs(d + 0.5 * dx) <= 0.25 * dx) & (s >= -1e-9 * dx) & (s <= length + 1e-9 * dx)
        return row, np.abs(s - s_p)

    def sensor_sums(self):
        """This rank's ``[sum p, count]`` per probe over its owned wall particles of the sensor
        patch (module docstring); the patch (its half-width along the wall, at least the distance
        to the nearest row particle) is found at the first call, collectively."""
        c = self.case
        dx = c.spacing_m
        if self._sensor_sel is None:
            self._sensor_sites = []
            for pr in c.probes:
                site = sensor_site(pr.point_m, c.walls)
                self._sensor_sites.append((np.array(site.a), np.array(site.tangent), np.array(site.normal),
                                           site.s, site.length))
            nearest = np.full(len(c.probes), np.inf)
            for k in range(len(c.probes)):
                row, dist = self._first_row(k)
                if row.any():
                    nearest[k] = dist[row].min()
            nearest_all = np.empty_like(nearest)
            self.comm.Allreduce(nearest, nearest_all, op=MPI.MIN)
            self._sensor_sel = np.maximum(0.5 * c.probe_patch_m, nearest_all) + 1e-6 * dx
        out = np.zeros((len(c.probes), 2))
        p = self.sim.owned.p
        for k in range(len(c.probes)):
            row, dist = self._first_row(k)
            sel = row & (dist <= self._sensor_sel[k])
            out[k] = [float(p[sel].sum()), float(sel.sum())]
        return out

    def _mine(self, xs):
        """Which sample x positions lie in this rank's slab."""
        sim = self.sim
        return (xs >= sim.cuts[sim.rank]) & (xs < sim.cuts[sim.rank + 1])

    def gauges(self, x_all, m_all, k_all):
        """Elevation (m above the still-water level, NaN where dry) at each gauge, the same on
        every rank; ``x_all``, ``m_all``, ``k_all``: the owned + halo positions (n, 2), masses and
        kinds. Collective.

        The reading is :meth:`column_on_solid` of the indicator up the gauge's line, with the
        sample points inside a solid (behind a wall line, or inside a slide at its current
        position, :meth:`in_solid`) taken out: the top of the water standing on the highest
        solid under the gauge that has water on it, so that fluid that ended inside a slide or
        behind the bed never starts the column."""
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
            out[k] = self.column_on_solid(c, ys, step, self.in_solid(pts))
        res = np.empty_like(out)
        self.comm.Allreduce(np.nan_to_num(out, nan=-1e30, neginf=-np.inf), res, op=MPI.MAX)
        return np.where(res < -1e29, np.nan, res)

    def in_solid(self, pts):
        """True at each of ``pts`` (k, 2) inside a solid at the simulation's time: behind a wall
        line (:func:`isph_mpi.model.geometry.signed_wall_distance` < 0, as the wall-crossing
        detector counts it) or inside a slide's polygon at its current position
        (``polygon + s t_hat``). Geometry only, the same on every rank."""
        solid = np.zeros(len(pts), dtype=bool)
        if self.case.walls:
            solid |= geometry.signed_wall_distance(pts, self.case.walls) < 0.0
        for motion in self.sim.slides:
            solid |= geometry.inside_polygon(pts, motion.polygon + motion.state.s * motion.t_hat)
        return solid

    @staticmethod
    def column_on_solid(c, ys, step, solid):
        """A gauge's reading from the indicator ``c`` at the heights ``ys`` (``step`` apart) up
        its line, ``solid`` (bool) marking the points inside a solid: the line's stretches
        between solids are its open stretches; the reading is :func:`column_top` (the first
        drop through 1/2 above the lowest wet point) in the highest open stretch that holds a
        wet point, i.e. the top of the water standing on the highest solid under the gauge that
        has water on it. A point inside a solid is never wet, and a stretch ends at the solid
        above it (a lid, or the underside of a submerged body), where the reading stops at the
        last open point. NaN where no open point is wet.

        Why: :func:`column_top` on the whole line starts at the lowest wet point, and fluid that
        ended inside a slide or behind the bed (a few of them make points there wet) made a
        gauge over a stopped slide read the top of that blob, the bed (-211 mm between samples
        of -1 mm, a slide case on 2 ranks; over the Heinrich wedge at 2 cm, -0.93 m between
        samples of -0.02 m). Where no fluid lies inside a solid the reading is the old one (the
        same gauges.csv for Heinrich, Zhou & Teng and the still tank). Where water lies both
        under a body and on it (a submerged body lifted off the bed), the gauge reads the water
        on it, the free surface. Measurements: docs/notes/probes_and_gauges.md."""
        wet = ~solid & (c >= 0.5)
        if not wet.any():
            return np.nan
        top_wet = np.flatnonzero(wet)[-1]
        below = np.flatnonzero(solid[:top_wet])
        above = np.flatnonzero(solid[top_wet:])
        lo = below[-1] + 1 if len(below) else 0
        hi = top_wet + above[0] if len(above) else len(c)
        return column_top(c[lo:hi], ys[lo:hi], step)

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
