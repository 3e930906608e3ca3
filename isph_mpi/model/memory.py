"""How many particles a case makes and how much memory its run needs, from the geometry alone.

A spacing too fine for the machine (``spacing_m = 1e-6`` in the dam break asks for 4e10
particles) must be refused before anything is allocated: the particle generator builds whole
lattices as numpy arrays on every rank and would die with a MemoryError, or worse, drive the
machine into swap. So the count is estimated from the case's geometry, without the lattice:

* fluid: each water box holds ``floor(width/dx) floor(height/dx)`` lattice points, of which the
  fraction on the fluid side of the walls and outside the slides is measured on a coarse sample
  of the box (at most :data:`SAMPLES` points, whatever dx);
* walls: ``round(length/dx)`` particles per layer and segment, times the layer count;
* slides: the outline's length over dx times the layer count, at most the area over dx^2.

For the cases in ``runs/`` at their spacing and at twice it, the fluid count is within 0.5 % of
the particles generated (lattice points less than dx/2 from an inclined wall are dropped: a
strip dx/2 wide along it is taken off) and the boundary count within 6 % (the corners); ``tests/test_bad_input.py``
checks it on every case.

Memory (measured on the 2-core development machine, see :data:`RUN_BYTES_PER_PARTICLE` and the
two constants after it; each rounded up) is the sum of

* the run itself: ``RUN_BYTES_PER_PARTICLE`` per particle, over all ranks together;
* the start-up transient: ``STARTUP_BYTES_PER_POINT`` per lattice point of every water box,
  counted on each rank. Each rank makes only its own x window of the lattice
  (``Simulation.initialise``), so this is an upper bound, the whole lattice on every rank (a
  window is at most all of it); all ranks are assumed to be on this machine (for a run across
  several machines, ``--max-memory`` raises the limit);
* ``RANK_BASE_BYTES`` per rank: the interpreter with numpy, Numba, mpi4py and PETSc loaded.

The limit is the memory the kernel says is available to new processes (``MemAvailable`` in
``/proc/meminfo``, read on rank 0), unless ``--max-memory`` gives another.
"""
from __future__ import annotations

import math

import numpy as np

from .case import CaseError

#: Per particle of the run, all ranks together: about 2.0 KB (2 ranks, with the halos) above
#: the start-up baseline, measured by ``python -m isph_mpi bench`` at 2e4-1e5 particles (the
#: neighbour lists, the PPE's matrices and GAMG hierarchy, ~30 owned + halo field arrays, the
#: heap's free blocks), with a margin for the busier halos of a violent flow.
RUN_BYTES_PER_PARTICLE = 3500
#: Per lattice point of the water boxes, on every rank at start-up (the lattice, its signed
#: distances to the walls, the masks, the global particle arrays before each rank keeps its
#: slab): 190-480 bytes measured as the growth of the peak resident memory in
#: ``Simulation.initialise`` on 1 rank (dam break, Heinrich and Zhou & Teng at 1.7e5-3.1e5
#: lattice points).
STARTUP_BYTES_PER_POINT = 600
#: Per rank before any particle exists (Python, numpy, Numba, mpi4py, petsc4py and the compiled
#: kernels): 210-290 MB measured (resident memory after the start-up of small runs).
RANK_BASE_BYTES = 300e6
#: Most sample points per water box for its fluid fraction.
SAMPLES = 40_000


def _fluid_fraction(case, box):
    """The fraction of a water box's lattice on the fluid side of the walls and outside slides."""
    from . import geometry

    x0, x1, y0, y1 = box
    nx = max(1, int(math.sqrt(SAMPLES * (x1 - x0) / (y1 - y0))))
    ny = max(1, SAMPLES // nx)
    gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx, y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny)
    p = np.stack([gx.ravel(), gy.ravel()], axis=1)
    # the fluid side (a lattice point kept at >= dx/2 from a wall stands for the cell around it)
    keep = geometry.signed_wall_distance(p, case.walls) >= 0.0
    for sl in case.slides:
        keep &= ~geometry.inside_polygon(p, sl.polygon_m)
    return float(keep.mean())


def _inclined_strip(case, box):
    """Half the length of the inclined wall lines inside a water box: the lattice drops the points
    less than dx/2 from a wall, none along a wall on the lattice's lines (they sit at dx/2) but a
    strip dx/2 wide along an inclined one (the 1:19.85 beach of BP04 holds 3 % of its water)."""
    x0, x1, y0, y1 = box
    total = 0.0
    for wall in case.walls:
        for a, b in zip(wall.points_m, wall.points_m[1:]):
            if a[0] == b[0] or a[1] == b[1]:
                continue
            s = (np.arange(1000) + 0.5) / 1000
            px, py = a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])
            inside = (px > x0) & (px < x1) & (py > y0) & (py < y1)
            total += 0.5 * math.dist(a, b) * float(inside.mean())
    return total


def lattice_points(case):
    """Lattice points of all water boxes (the most a rank makes at start-up)."""
    dx = case.spacing_m
    return sum(math.floor((w.box_m[1] - w.box_m[0]) / dx + 1e-9) * math.floor((w.box_m[3] - w.box_m[2]) / dx + 1e-9)
               for w in case.water)


def estimate_particles(case):
    """(fluid, boundary) particle counts of ``case``, estimated without generating particles."""
    dx = case.spacing_m
    layers = case.boundary_layers
    n_fluid = 0.0
    for w in case.water:
        x0, x1, y0, y1 = w.box_m
        n_box = math.floor((x1 - x0) / dx + 1e-9) * math.floor((y1 - y0) / dx + 1e-9)
        n_fluid += n_box * _fluid_fraction(case, w.box_m) - _inclined_strip(case, w.box_m) / dx
    wave = case.initial_wave
    if wave is not None:  # the crest above the still level (isph_mpi.model.wave)
        from .wave import estimate_crest_particles

        n_fluid += estimate_crest_particles(wave, dx)
    n_boundary = 0.0
    for wall in case.walls:
        for a, b in zip(wall.points_m, wall.points_m[1:]):
            n_boundary += max(1, round(math.dist(a, b) / dx)) * layers
    for sl in case.slides:
        poly = sl.polygon_m
        perimeter = sum(math.dist(a, b) for a, b in zip(poly, poly[1:] + poly[:1]))
        n_boundary += min(perimeter / dx * layers, sl.area_m2 / dx**2)
    return int(round(n_fluid)), int(round(n_boundary))


def estimate_bytes(case, n_ranks):
    """Peak memory in bytes of a run of ``case`` on ``n_ranks`` ranks of this machine."""
    n_fluid, n_boundary = estimate_particles(case)
    return (RUN_BYTES_PER_PARTICLE * (n_fluid + n_boundary)
            + n_ranks * (STARTUP_BYTES_PER_POINT * lattice_points(case) + RANK_BASE_BYTES))


def available_bytes():
    """``MemAvailable`` of ``/proc/meminfo`` in bytes, or None where there is none."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(case, n_ranks, limit_bytes, key="particles.spacing_m", limit_from_option=False):
    """Raise :class:`CaseError` if the run of ``case`` would need more than ``limit_bytes`` (None:
    no limit known, nothing checked). ``key`` names what set the spacing; ``limit_from_option``
    says the limit is ``--max-memory``'s, not the memory available."""
    if limit_bytes is None:
        return
    need = estimate_bytes(case, n_ranks)
    if need <= limit_bytes:
        return
    n_fluid, n_boundary = estimate_particles(case)
    fixed = n_ranks * RANK_BASE_BYTES
    fixes = []
    if limit_bytes > fixed:  # the rest goes as 1/dx^2: the spacing that fits, with 5 % to spare
        dx_fit = 1.05 * case.spacing_m * math.sqrt((need - fixed) / (limit_bytes - fixed))
        fixes.append(f"give a spacing of at least {dx_fit:.3g} m")
    fixes.append("raise --max-memory" if limit_from_option else "pass --max-memory GB to allow more")
    limit = "allowed by --max-memory" if limit_from_option else "available on this machine"
    raise CaseError(f"{key}: {case.spacing_m:g} m makes about {n_fluid + n_boundary:.3g} particles "
                    f"({n_fluid:.3g} fluid + {n_boundary:.3g} boundary), about {need / 1e9:.3g} GB on {n_ranks} "
                    f"rank{'s' if n_ranks > 1 else ''}, more than the {limit_bytes / 1e9:.3g} GB {limit}; "
                    + " or ".join(fixes))
