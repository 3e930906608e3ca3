"""A gauge reads the water standing on the solid under it: fluid that ended inside a slide or
behind the bed never starts its column (issue 33: a gauge over a stopped slide read the bed,
-211 mm, at two samples on 2 ranks). The same on 1 and 2 ranks."""
import numpy as np
import pytest
from mpi4py import MPI

from helpers import run_to
from isph_mpi.model import geometry
from isph_mpi.model.case import load_case
from isph_mpi.simulation.monitors import Monitors
from isph_mpi.simulation.solver import FLUID, STATE, Simulation

DX = 0.025
SLIDE = [[0.3, -0.4], [0.6, -0.4], [0.6, -0.2], [0.3, -0.2]]  # a block on the flat bed, at rest

CASE = f"""
[case]
name = "gauge_over_slide"
title = "A block sliding on a flat bed under still water, gauges over it"

[time]
end_s = 1.0
output_interval_s = 0.1

[particles]
spacing_m = {DX}

[fluid]
density_kg_m3 = 1000.0
kinematic_viscosity_m2_s = 1e-6
gravity_m_s2 = [0.0, -9.81]

[domain]
box_m = [-0.1, 1.1, -0.6, 0.4]

[[walls]]
name = "tank"
points_m = [[0.0, 0.3], [0.0, -0.4], [1.0, -0.4], [1.0, 0.3]]
fluid_side = "left"

[[water]]
name = "still water"
box_m = [0.0, 1.0, -0.4, 0.0]

[[slides]]
name = "block"
polygon_m = {SLIDE}
direction = [1.0, 0.0]
density_kg_m3 = 2000.0
motion = "quadratic"
acceleration_m_s2 = 3.0
accelerate_until_s = 1.0

[gauges]
interval_s = 0.01
x_m = {{ over_slide = 0.6125, over_bed = 0.8 }}
"""


def _blob(centre):
    """A 3 x 3 lattice of fluid particles at spacing dx around ``centre``: enough for the
    indicator to pass 1/2 (a lone particle peaks at 0.27)."""
    o = np.arange(-1, 2) * DX
    return np.array([[centre[0] + a, centre[1] + b] for a in o for b in o])


def _add_fluid(sim, pts):
    """Add fluid particles at ``pts`` to the rank whose slab holds them (at rest, the fluid's
    particle mass)."""
    o = sim.owned
    mine = (pts[:, 0] >= sim.cuts[sim.rank]) & (pts[:, 0] < sim.cuts[sim.rank + 1])
    n = int(mine.sum())
    fluid_m = float(o.m[o.kind == FLUID][0]) if np.any(o.kind == FLUID) else sim.rho0 * DX * DX
    new = {k: np.zeros((n, *getattr(o, k).shape[1:]), dtype=getattr(o, k).dtype) for k in STATE}
    new["x"][:] = pts[mine]
    new["m"][:] = fluid_m
    new["rho"][:] = sim.rho0
    new["kind"][:] = FLUID
    new["gid"][:] = 10**9 + np.arange(n) + 1000 * sim.rank
    new["body"][:] = -1
    o.replace([np.concatenate([getattr(o, k), new[k]]) for k in STATE])


@pytest.fixture(scope="module")
def moved_block(tmp_path_factory):
    """The block case stepped to 0.2 s (the block has moved s = 6 cm, more than two spacings)."""
    comm = MPI.COMM_WORLD
    path = comm.bcast(str(tmp_path_factory.mktemp("gauges") / "case.toml") if comm.Get_rank() == 0 else None)
    if comm.Get_rank() == 0:
        with open(path, "w") as fh:
            fh.write(CASE)
    comm.Barrier()
    sim = Simulation(load_case(path), comm)
    sim.initialise()
    run_to(sim, 0.2)
    return sim


def test_a_gauge_over_a_slide_reads_the_water_above_it_not_fluid_inside_it(moved_block):
    sim = moved_block
    motion = sim.slides[0]
    s = motion.state.s
    assert s > 1.5 * DX  # the block has moved: its current polygon is not the one at rest
    poly = motion.polygon + s * motion.t_hat
    monitors = Monitors(sim, None)
    clean = monitors.sample(force=True)["gauges"]
    # still water, a block moving slowly under it: both gauges read about the still-water level
    assert np.all(np.abs(clean) < 0.05), clean

    # fluid inside the block where it has moved to (under over_slide, x = 0.6125, outside the
    # polygon at rest) and behind the bed under over_bed (x = 0.8, 10 cm below the bed line)
    inside = _blob((0.6125, -0.3))
    behind = _blob((0.8, -0.5))
    assert geometry.inside_polygon(inside, poly).all()
    assert not geometry.inside_polygon(inside, np.asarray(SLIDE, dtype=float)).all()
    assert np.all(geometry.signed_wall_distance(behind, sim.case.walls) < 0)
    _add_fluid(sim, np.concatenate([inside, behind]))
    assert sim.comm.allreduce(int(np.sum(sim.owned.gid >= 10**9))) == 18
    read = monitors.sample(force=True)["gauges"]
    # the old reading was the blobs' tops (about -0.26 and -0.46 m); the water's surface is at 0
    np.testing.assert_allclose(read, clean, atol=1e-9)
    # every rank has the same reading
    assert np.all(np.array(sim.comm.allgather(list(read))) == np.asarray(read))


def test_the_reading_stands_on_the_highest_solid_with_water_on_it():
    """:meth:`Monitors.column_on_solid` on made-up lines, 1 cm apart: fluid inside the bed, a
    lid over the water, a submerged body with water under it and over it, a dry body."""
    ys = np.arange(0.0, 1.0, 0.01)
    step = 0.01

    def line(wet_from_to, solid_from_to):
        c = np.zeros(len(ys))
        for a, b in wet_from_to:
            c[(ys >= a - 1e-9) & (ys <= b + 1e-9)] = 1.0
        solid = np.zeros(len(ys), dtype=bool)
        for a, b in solid_from_to:
            solid |= (ys >= a - 1e-9) & (ys <= b + 1e-9)
        return c, solid

    read = Monitors.column_on_solid
    # bed up to 0.2 with a wet blob inside it at 0.05-0.1, water 0.21-0.5: the water's top
    c, solid = line([(0.05, 0.1), (0.21, 0.5)], [(0.0, 0.2)])
    assert read(c, ys, step, solid) == pytest.approx(0.505)
    # the same without the blob, and with no solid marked: the reading is column_top's
    c2, _ = line([(0.21, 0.5)], [])
    assert read(c2, ys, step, solid) == read(c2, ys, step, np.zeros_like(solid)) == pytest.approx(0.505)
    # a lid from 0.8 up, the water under it: read under the lid, not NaN
    c, solid = line([(0.21, 0.5)], [(0.0, 0.2), (0.8, 0.99)])
    assert read(c, ys, step, solid) == pytest.approx(0.505)
    # a submerged body 0.3-0.4 lifted off the bed, water under it and over it to 0.6: the surface
    c, solid = line([(0.21, 0.29), (0.41, 0.6)], [(0.0, 0.2), (0.3, 0.4)])
    assert read(c, ys, step, solid) == pytest.approx(0.605)
    # water filling the open line up to the lid: the last open point under it
    c, solid = line([(0.21, 0.99)], [(0.0, 0.2), (0.8, 0.99)])
    assert read(c, ys, step, solid) == pytest.approx(0.79)
    # nothing wet outside the solids: dry
    c, solid = line([(0.05, 0.1)], [(0.0, 0.2)])
    assert np.isnan(read(c, ys, step, solid))
