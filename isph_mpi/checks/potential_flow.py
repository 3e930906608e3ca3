"""Linear potential-flow reference for a thin rigid slide on an incline: an independent check of
the ISPH solution (none of the ISPH code is used, only the case file and the slide's kinematics).

    python -m isph_mpi.potential_flow CASE [--out DIR] [--bottom moving|fixed] [--end-time T]

writes ``DIR/gauges.csv`` in the format of an ISPH run (so ``postprocess/bp11_compare.py DIR``
scores it like a run) and ``DIR/potential_flow.json`` (grid, options, extremes).

Equations (inviscid, irrotational, free surface linearised on y = 0)::

    Laplace(phi) = 0 in -h(x, t) < y < 0,   d(phi)/dn = V_n on the bottom and the walls,
    eta_t = phi_y(x, 0),   phi_t(x, 0) = -g eta.

Discretisation: P1 finite elements on a structured mesh: columns at spacing ``dx_m`` between the
end walls and ``n_layers`` layers from the bottom to y = 0, packed towards the surface
(zeta = tanh(2 zeta_0)/tanh 2), triangle diagonals alternating. Each stage solves for phi with
phi = phi_s on the surface (sparse LU); phi_y at the surface is the FE residual at the surface
nodes over the lumped surface mass. RK4 in time.

Slide forcing: the bottom is b(x, t) = b0(x) + d(x - X(t)), with d the slide's vertical thickness
above the incline at rest and X = s(t) t_x its horizontal displacement (the slide translates
along a straight incline, which is checked). The bottom flux of node i is
F_i = int N_i (-b_t) dx = X'(t) ([N_i d] at the end walls - int N_i' d dx), from exact cell
integrals of d, so the steps at the slide's thin ends are taken exactly and the water volume
follows the volume the slide displaces in the domain (constant unless the slide reaches an end
wall, where the end term lets it in or out) to round-off.
``bottom = "moving"`` (default) builds the mesh on the instantaneous bottom at every stage while
the slide moves (the flux is then the slide's true normal velocity on its surface);
``"fixed"`` applies it on the bare incline (the fully linear problem).

Limits: a linear free surface (eta << h) and no run-up: the domain ends at a vertical wall where
the still depth falls to ``min_depth_m``; after about 1.3 s that choice moves the Zhou & Teng g1
record by up to 0.06 mm between 0.9 and 0.4 mm depth (it does not before 0.6 s).

Verified (tests/test_potential_flow.py): the standing-wave period against
2 pi/sqrt(g k tanh(k h)); a slide moving over a flat bed against the exact modal solution; the
moving bottom against the modal solution carried to second order in the slide's thickness over
the depth (1.3 % of the peak at thickness/depth = 0.1, where the linear one is 11 % off; the
error falls threefold from 101 x 4 to 201 x 8 nodes); water volume, also for a slide moving in
through an end wall. Zhou & Teng Case A (README, known limitations): halving dx, the layer thickness and dt
changes the gauges by less than 0.05 mm.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


# ---------------------------------------------------------------------------------------------
# geometry from a case
def highest_crossing(points, x, below=np.inf):
    """Highest crossing below ``below`` of the vertical lines at ``x`` with the edges of the
    polyline ``points`` (vertical edges skipped); -inf where there is none."""
    p = np.asarray(points, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.full(x.shape, -np.inf)
    for (x1, y1), (x2, y2) in zip(p[:-1], p[1:]):
        if x1 == x2:
            continue
        on = (x >= min(x1, x2)) & (x <= max(x1, x2))
        yc = y1 + (x[on] - x1) * (y2 - y1) / (x2 - x1)
        y[on] = np.maximum(y[on], np.where(yc < below, yc, -np.inf))
    return y


def bottom_height(walls, x):
    """Still-water bottom b0(x): the highest wall crossing below the still-water level y = 0."""
    return np.max([highest_crossing(wall.points_m, x, below=0.0) for wall in walls], axis=0)


class SlideProfile:
    """The slide's vertical thickness d(u) above the incline, u = x - x at rest, sampled finely;
    ``cumulative(u)`` is int_{-inf}^{u} d du (exact cell integrals of d for the bottom flux)."""

    def __init__(self, spec, walls, n=20001):
        poly = np.asarray(spec.polygon_m, dtype=float)
        closed = np.vstack([poly, poly[:1]])
        u = np.linspace(poly[:, 0].min(), poly[:, 0].max(), n)
        top = highest_crossing(closed, u)
        b0 = bottom_height(walls, u)
        self.u = u
        self.d = np.maximum(top - b0, 0.0)
        du = np.diff(u)
        self.c = np.concatenate([[0.0], np.cumsum(0.5 * (self.d[1:] + self.d[:-1]) * du)])
        self.area = float(self.c[-1])

    def thickness(self, u):
        return np.interp(u, self.u, self.d, left=0.0, right=0.0)

    def cumulative(self, u):
        return np.interp(u, self.u, self.c, left=0.0, right=self.area)


def rk4_step(rates, eta, phi, t, dt):
    """One classical Runge-Kutta step of (eta, phi)' = rates(eta, phi, t)."""
    k1 = rates(eta, phi, t)
    k2 = rates(eta + 0.5 * dt * k1[0], phi + 0.5 * dt * k1[1], t + 0.5 * dt)
    k3 = rates(eta + 0.5 * dt * k2[0], phi + 0.5 * dt * k2[1], t + 0.5 * dt)
    k4 = rates(eta + dt * k3[0], phi + dt * k3[1], t + dt)
    return (eta + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            phi + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


# ---------------------------------------------------------------------------------------------
class LinearPotentialFlow:
    """Linear free-surface potential flow over a bottom ``b0(x)`` (array at the columns ``x``)
    with an optional rigid slide ``(profile, kinematics, t_x)``: ``kinematics(t) -> (s, v)``
    along the incline, ``t_x`` the incline direction's x component."""

    def __init__(self, x, b0, n_layers=16, stretch=2.0, slide=None):
        self.x = np.asarray(x, dtype=float)
        self.b0 = np.asarray(b0, dtype=float)
        nx, nz = len(self.x), n_layers
        self.nx, self.nz = nx, nz
        z0 = np.linspace(0.0, 1.0, nz + 1)
        self.zeta = np.tanh(stretch * z0) / np.tanh(stretch) if stretch > 0 else z0
        n = nx * (nz + 1)
        idx = np.arange(n).reshape(nx, nz + 1)
        a, b, c, d = (idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel())
        ii, jj = np.meshgrid(np.arange(nx - 1), np.arange(nz), indexing="ij")
        alt = ((ii + jj) % 2 == 0).ravel()[:, None]
        self.tri = np.vstack([np.where(alt, np.stack([a, b, c], 1), np.stack([a, b, d], 1)),
                              np.where(alt, np.stack([a, c, d], 1), np.stack([b, c, d], 1))])
        self.surf = idx[:, nz]
        inner = np.ones(n, bool)
        inner[self.surf] = False
        self.inner = np.nonzero(inner)[0]
        pos = -np.ones(n, int)
        pos[self.inner] = np.arange(len(self.inner))
        self.bottom_rows = pos[idx[:, 0]]
        hx = np.diff(self.x)
        self.surface_mass = np.zeros(nx)  # lumped: the trapezoid weights
        self.surface_mass[:-1] += hx / 2
        self.surface_mass[1:] += hx / 2
        self.slide = slide
        self._rows = np.repeat(self.tri, 3, axis=1).ravel()
        self._cols = np.tile(self.tri, (1, 3)).ravel()
        self.bottom_at = None  # the time of the moved bottom the mesh is on (None: the bare b0)
        self.assemble(self.b0)

    def assemble(self, bottom):
        """Stiffness matrix on the mesh between ``bottom`` (per column) and y = 0; factorised."""
        X = np.repeat(self.x[:, None], self.nz + 1, 1).ravel()
        Y = (bottom[:, None] * (1.0 - self.zeta[None, :])).ravel()
        t = self.tri
        x1, x2, x3 = X[t[:, 0]], X[t[:, 1]], X[t[:, 2]]
        y1, y2, y3 = Y[t[:, 0]], Y[t[:, 1]], Y[t[:, 2]]
        gb = np.stack([y2 - y3, y3 - y1, y1 - y2], 1)
        gc = np.stack([x3 - x2, x1 - x3, x2 - x1], 1)
        area2 = np.abs(x1 * (y2 - y3) + x2 * (y3 - y1) + x3 * (y1 - y2))
        ke = (gb[:, :, None] * gb[:, None, :] + gc[:, :, None] * gc[:, None, :]) / (2 * area2)[:, None, None]
        k = sp.coo_matrix((ke.ravel(), (self._rows, self._cols)), shape=(len(X), len(X))).tocsr()
        inn, srf = self.inner, self.surf
        self.k_is = k[inn][:, srf].tocsr()
        self.k_si = k[srf][:, inn].tocsr()
        self.k_ss = k[srf][:, srf].tocsr()
        self.lu = spla.splu(k[inn][:, inn].tocsc(), permc_spec="NATURAL")  # banded numbering

    def bottom(self, t):
        if self.slide is None:
            return self.b0
        profile, kin, t_x = self.slide
        return self.b0 + profile.thickness(self.x - kin(t)[0] * t_x)

    def bottom_flux(self, t):
        """F_i = int N_i (-b_t) dx = X'(t) ([N_i d(x - X)] at the end walls - int N_i' d(x - X) dx)
        per bottom node (zero without a moving slide)."""
        f = np.zeros(self.nx)
        if self.slide is None:
            return f
        profile, kin, t_x = self.slide
        s, v = kin(t)
        if v == 0.0:
            return f
        w = np.diff(profile.cumulative(self.x - s * t_x)) / np.diff(self.x)
        f[1:] += w
        f[:-1] -= w
        # the end terms of the integration by parts: the slide reaching an end wall moves
        # water into (or out of) the domain there
        f[0] += profile.thickness(self.x[0] - s * t_x)
        f[-1] -= profile.thickness(self.x[-1] - s * t_x)
        return -v * t_x * f

    def surface_flux(self, phi_s, t):
        rhs = -(self.k_is @ phi_s)
        rhs[self.bottom_rows] += self.bottom_flux(t)
        phi_i = self.lu.solve(rhs)
        return (self.k_ss @ phi_s + self.k_si @ phi_i) / self.surface_mass

    def run(self, t_end, dt, gauges_x, g=9.81, moving=True, sample_s=0.01, eta0=None):
        """RK4 from rest (or from ``eta0``); returns (times, eta at ``gauges_x``) every ``sample_s``."""
        eta = np.zeros(self.nx) if eta0 is None else np.array(eta0, dtype=float)
        phi = np.zeros(self.nx)
        if not moving and self.bottom_at is not None:
            self.assemble(self.b0)  # a moving run before left the mesh on the slide
            self.bottom_at = None
        state = {"t": None, "frozen": False}
        s_rest = self.slide[1](1e9)[0] if self.slide is not None else 0.0

        def rates(e, p, t):
            # the mesh follows the slide until it is at rest at its final displacement
            if moving and self.slide is not None and state["t"] != t and not state["frozen"]:
                self.assemble(self.bottom(t))
                self.bottom_at = t
                state["t"] = t
                s, v = self.slide[1](t)
                state["frozen"] = v == 0.0 and s >= s_rest - 1e-12
            return self.surface_flux(p, t), -g * e

        every = max(int(round(sample_s / dt)), 1)
        times, rows = [0.0], [np.interp(gauges_x, self.x, eta)]
        for n in range(int(round(t_end / dt))):
            eta, phi = rk4_step(rates, eta, phi, n * dt, dt)
            if (n + 1) % every == 0:
                times.append((n + 1) * dt)
                rows.append(np.interp(gauges_x, self.x, eta))
        self.eta = eta
        return np.array(times), np.array(rows)


# ---------------------------------------------------------------------------------------------
def from_case(case, dx_m=0.005, n_layers=16, min_depth_m=0.001):
    """The reference problem of a case with one prescribed slide on a straight incline."""
    from ..model.case import CaseError
    from ..simulation.slide import SlideMotion

    if len(case.slides) != 1 or case.slides[0].motion not in ("table", "lncosh", "quadratic"):
        raise CaseError("slides: the potential-flow reference needs exactly one slide with a prescribed "
                        "motion (motion = \"table\", \"lncosh\" or \"quadratic\")")
    spec = case.slides[0]
    x0, x1 = min(w.box_m[0] for w in case.water), max(w.box_m[1] for w in case.water)
    fine = np.linspace(x0, x1, 20001)
    depth = -bottom_height(case.walls, fine)
    # a column with no wall below the still-water level (-inf bottom: the incline meets y = 0
    # there, or a box reaches past the walls) is dry, not infinitely deep
    wet_mask = np.isfinite(depth) & (depth >= min_depth_m)
    wet = np.nonzero(wet_mask)[0]
    if len(wet) == 0:
        raise CaseError("walls: no still water deeper than min_depth_m under the water boxes")
    if not wet_mask[wet[0]:wet[-1] + 1].all():
        raise CaseError("walls: the still water under the water boxes is not one stretch; the potential-flow "
                        "reference needs one bottom polyline below y = 0 from shore to shore")
    xl, xr = fine[wet[0]], fine[wet[-1]]
    x = np.linspace(xl, xr, int(round((xr - xl) / dx_m)) + 1)
    b0 = bottom_height(case.walls, x)
    motion = SlideMotion(spec, case.gravity_m_s2)
    t_x = float(motion.t_hat[0])
    profile = SlideProfile(spec, case.walls)
    # the slide must translate along a straight incline: b0 linear over its whole path
    s_end = motion.kinematics(1e9)[0]
    path = np.linspace(profile.u[0], profile.u[-1] + s_end * t_x, 200)
    bp = bottom_height(case.walls, path)
    slope = np.polyfit(path, bp, 1)
    if np.max(np.abs(np.polyval(slope, path) - bp)) > 1e-6:
        raise CaseError("slides: the potential-flow reference needs the slide's whole path on one straight incline")
    kin = lambda t: motion.kinematics(t)[:2]  # noqa: E731
    return LinearPotentialFlow(x, b0, n_layers=n_layers, slide=(profile, kin, t_x))


def main(argv=None):
    """``python -m isph_mpi.potential_flow CASE`` (module docstring): writes the reference's
    ``gauges.csv`` and ``potential_flow.json``; returns 0, or 2 when the case cannot be read or
    the reference cannot be set up for it (:func:`from_case`)."""
    from ..cmdline import OneLineParser, fail
    from ..model.case import CaseError, load_case

    p = OneLineParser(
        prog="python -m isph_mpi.potential_flow",
        description="Linear potential-flow reference for a thin rigid slide on an incline: an independent check of "
                    "the ISPH solution, from the case file and the slide's kinematics only. Writes OUT/gauges.csv "
                    "in the format of an ISPH run and OUT/potential_flow.json.")
    p.add_argument("case", help="case file (TOML) of a thin prescribed slide, e.g. runs/zhou_teng_2010_case_a.toml")
    p.add_argument("--out", default=None, help="output folder (default output/<case name>_potential_flow)")
    p.add_argument("--bottom", choices=("moving", "fixed"), default="moving",
                   help="build the mesh on the moving bottom at every stage (moving, the default) or apply the "
                        "slide's flux on the bare incline (fixed: the fully linear problem)")
    p.add_argument("--end-time", type=float, default=None, help="the end time in s (default the case's time.end_s)")
    p.add_argument("--dx", type=float, default=0.005, help="column spacing (m), default 5 mm")
    p.add_argument("--layers", type=int, default=16,
                   help="the mesh's layers from the bottom to the still surface (default 16)")
    p.add_argument("--dt", type=float, default=0.001, help="the RK4 time step in s (default 0.001)")
    p.label = "isph_mpi.potential_flow"
    args = p.parse_args(argv)
    try:
        case = load_case(args.case)
        model = from_case(case, args.dx, args.layers)
    except (CaseError, FileNotFoundError) as exc:
        fail(p.label, str(exc))
    t_end = args.end_time if args.end_time is not None else case.end_s
    names = [gauge.name for gauge in case.gauges]
    t, eta = model.run(t_end, args.dt, [gauge.x_m for gauge in case.gauges], g=-case.gravity_m_s2[1],
                       moving=args.bottom == "moving", sample_s=case.gauge_interval_s)
    out = Path(args.out or f"output/{case.name}_potential_flow")
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "gauges.csv", "w") as fh:
        fh.write(f"# linear potential flow ({args.bottom} bottom), case {case.name}, dx {args.dx} m, "
                 f"{args.layers} layers, dt {args.dt} s\n")
        fh.write(",".join(["time_s"] + [f"{n}_eta_m" for n in names]) + "\n")
        for ti, row in zip(t, eta):
            fh.write(",".join([f"{ti:.6f}"] + [f"{v:.6f}" for v in row]) + "\n")
    info = {"case": str(args.case), "bottom": args.bottom, "dx_m": args.dx, "layers": args.layers, "dt_s": args.dt,
            "x_range_m": [float(model.x[0]), float(model.x[-1])], "slide_area_m2": model.slide[0].area,
            "gauges": {n: {"min": [float(t[np.argmin(e)]), float(e.min())], "max": [float(t[np.argmax(e)]), float(e.max())]}
                       for n, e in zip(names, eta.T)}}
    (out / "potential_flow.json").write_text(json.dumps(info, indent=1) + "\n")
    for n, e in info["gauges"].items():
        print(f"{n}: min {1000 * e['min'][1]:.2f} mm at {e['min'][0]:.3f} s, max {1000 * e['max'][1]:.2f} mm "
              f"at {e['max'][0]:.3f} s")
    print(f"wrote {out / 'gauges.csv'} and {out / 'potential_flow.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
