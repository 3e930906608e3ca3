"""Particle generation from case geometry: wall layers on polylines and a water fill.

Walls
-----
Each polyline segment gets ``n_layers`` rows of boundary particles on the side away from the
fluid, at distances ``(k + 1/2) dx`` from the line and evenly spaced (about ``dx``) along it, so
inclined walls (15 deg, 45 deg, 10 deg) are as smooth as axis-aligned ones. Where two segments
meet:

* on the inside of the turn (the layers of both segments overlap) a particle is kept only if it
  is nearer to its own segment than to any other one;
* on the outside of the turn each strip is continued past the vertex, and the continuation
  points inside the wall thickness that do not sit on an existing particle fill the corner
  (a right-angle corner becomes an exact lattice square).

Water
-----
A square lattice of spacing ``dx`` aligned with the water box, keeping the points on the fluid
side of every wall and at least ``dx/2`` (less a small tolerance) from every wall line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Wall:
    """A wall line: ``points_m`` ((x, y), ...) in metres, the water on its ``fluid_side``
    (left or right of the line walked from its first point to its last)."""

    name: str
    points_m: tuple  # ((x, y), ...)
    fluid_side: str = "left"


def _segment_distance(points, a, b):
    """Distance of ``points`` (n,2) to segment ab and the parameter of the nearest point."""
    ab = b - a
    t = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
    nearest = a + t[:, None] * ab
    return np.hypot(*(points - nearest).T), t


def _left_normal(a, b, fluid_side):
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    return n if fluid_side == "left" else -n


def signed_wall_distance(points, walls):
    """Signed distance of ``points`` to the union of wall polylines: > 0 on the fluid side.

    The sign comes from the segment nearest to each point; at a shared vertex, from the sum of
    the two segment normals (the pseudo-normal), which is exact for polylines.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    best = np.full(len(points), np.inf)
    sign = np.ones(len(points))
    for wall in walls:
        pts = np.asarray(wall.points_m, dtype=float)
        normals = [_left_normal(pts[k], pts[k + 1], wall.fluid_side) for k in range(len(pts) - 1)]
        for k in range(len(pts) - 1):
            a, b = pts[k], pts[k + 1]
            dist, t = _segment_distance(points, a, b)
            n = normals[k].copy()
            # at segment ends use the vertex pseudo-normal
            n_pt = np.tile(n, (len(points), 1))
            if k > 0:
                at_a = t <= 0.0
                n_pt[at_a] = n + normals[k - 1]
            if k < len(pts) - 2:
                at_b = t >= 1.0
                n_pt[at_b] = n + normals[k + 1]
            nearest = a + t[:, None] * (b - a)
            s = np.sign(np.einsum("ij,ij->i", points - nearest, n_pt))
            s[s == 0] = 1.0
            closer = dist < best
            best[closer] = dist[closer]
            sign[closer] = s[closer]
    return sign * best


def wall_particles(wall, dx, n_layers):
    """Boundary particles (m, shape (n, 2)) of one polyline wall."""
    pts = np.asarray(wall.points_m, dtype=float)
    n_seg = len(pts) - 1
    normals = [_left_normal(pts[k], pts[k + 1], wall.fluid_side) for k in range(n_seg)]
    strips = []
    for k in range(n_seg):
        a, b = pts[k], pts[k + 1]
        length = np.linalg.norm(b - a)
        n_along = max(1, int(round(length / dx)))
        s = (np.arange(n_along) + 0.5) / n_along
        base = a + s[:, None] * (b - a)
        layers = [base - (j + 0.5) * dx * normals[k] for j in range(n_layers)]
        strip = np.concatenate(layers)
        seg_id = np.full(len(strip), k)
        strips.append((strip, seg_id))
    allp = np.concatenate([s for s, _ in strips])
    seg = np.concatenate([i for _, i in strips])
    # inside of turns: keep a particle only if its own segment is (one of) the nearest
    keep = np.ones(len(allp), dtype=bool)
    if n_seg > 1:
        dists = np.stack([_segment_distance(allp, pts[k], pts[k + 1])[0] for k in range(n_seg)], axis=1)
        own = dists[np.arange(len(allp)), seg]
        keep = own <= dists.min(axis=1) + 1e-9 * dx
    kept = allp[keep]
    # outside of turns: continue each strip past its inner vertices by n_layers columns and keep
    # the continuation points that lie on the wall side, within the wall thickness and not on
    # top of a particle already placed (a 90 deg corner becomes an exact lattice square).
    extra = []
    for k in range(n_seg):
        a, b = pts[k], pts[k + 1]
        t = (b - a) / np.linalg.norm(b - a)
        ends = []
        if k > 0:
            ends.append((a, -t))
        if k < n_seg - 1:
            ends.append((b, t))
        for vertex, direction in ends:
            for i in range(n_layers):
                for j in range(n_layers):
                    extra.append(vertex + (i + 0.5) * dx * direction - (j + 0.5) * dx * normals[k])
    if extra:
        extra = np.array(extra)
        d = signed_wall_distance(extra, [wall])
        extra = extra[(d < 0) & (-d <= n_layers * dx + 1e-9)]
        placed = kept
        for p in extra:
            if np.min(np.hypot(*(placed - p).T)) > 0.6 * dx:
                placed = np.concatenate([placed, p[None]])
        kept = placed
    return kept


def remove_close(points, others, min_dist):
    """Drop ``points`` that lie within ``min_dist`` of any of ``others`` (used where walls meet)."""
    if len(points) == 0 or len(others) == 0:
        return points
    from ..physics.neighbours import query_neighbour_lists

    ptr, _ = query_neighbour_lists(np.ascontiguousarray(points), np.ascontiguousarray(others), len(others),
                                   min_dist)
    return points[np.diff(ptr) == 0]


def all_wall_particles(walls, dx, n_layers):
    """Boundary particles of all walls; later walls drop particles that overlap earlier ones."""
    acc = np.zeros((0, 2))
    for wall in walls:
        p = wall_particles(wall, dx, n_layers)
        p = remove_close(p, acc, 0.5 * dx)
        acc = np.concatenate([acc, p])
    return acc


def lattice_columns(x0, x1, dx, window=(-np.inf, np.inf)):
    """x of the lattice columns of a box from ``x0`` to ``x1`` (centres dx/2 in from its sides),
    those with ``window[0] <= x < window[1]`` (one rank's share at start-up)."""
    nx = int(math.floor((x1 - x0) / dx + 1e-9))
    xs = x0 + (np.arange(nx) + 0.5) * dx
    return xs[(xs >= window[0]) & (xs < window[1])]


def water_particles(water_boxes, walls, dx, exclude=None, window=(-np.inf, np.inf)):
    """Fluid particles (m) on a lattice filling the water boxes on the fluid side of the walls;
    only the lattice columns with ``window[0] <= x < window[1]`` (one rank's share at start-up)."""
    out = []
    for wat in water_boxes:
        x0, x1, y0, y1 = wat.box_m
        ny = int(math.floor((y1 - y0) / dx + 1e-9))
        xs = lattice_columns(x0, x1, dx, window)
        # rows hang from the water's top, the top row dx/2 below it, so that the still surface is
        # where the box says whatever the depth (a depth that is no multiple of dx, 0.35 m at
        # 4 mm, put it dx/2 low: half the height of the Zhou & Teng waves)
        ys = y1 - (np.arange(ny)[::-1] + 0.5) * dx
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        p = np.stack([gx.ravel(), gy.ravel()], axis=1)
        d = signed_wall_distance(p, walls)
        p = p[d >= 0.5 * dx - 1e-6 * dx]
        if exclude is not None:
            p = p[~exclude(p)]
        out.append(p)
    pts = np.concatenate(out) if out else np.zeros((0, 2))
    # overlapping boxes: drop duplicates
    if len(pts):
        key = np.round(pts / (1e-6 * dx)).astype(np.int64)
        _, first = np.unique(key, axis=0, return_index=True)
        pts = pts[np.sort(first)]
    return pts


def wall_normals(points, walls):
    """Unit normal of each boundary particle, towards the fluid (the direction from the particle
    to its nearest point on the wall polylines; a corner particle points at its vertex), and the
    particle's distance from that point."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    best = np.full(len(points), np.inf)
    near = np.zeros_like(points)
    for wall in walls:
        pts = np.asarray(wall.points_m, dtype=float)
        for k in range(len(pts) - 1):
            a, b = pts[k], pts[k + 1]
            dist, t = _segment_distance(points, a, b)
            closer = dist < best
            best[closer] = dist[closer]
            near[closer] = a + t[closer, None] * (b - a)
    d = near - points
    dist = np.hypot(*d.T)
    return d / np.maximum(dist, 1e-300)[:, None], dist


def inside_polygon(points, poly):
    """Even-odd rule: True for points strictly inside the closed polygon."""
    poly = np.asarray(poly, dtype=float)
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
        cross = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= cross & (x < xi)
    return inside


def push_out_of_polygon(x, v, poly, v_body, margin):
    """Fluid points that ended a step inside a rigid body's polygon ``poly``: each is put back at
    ``margin`` outside the nearest point of its outline and loses the velocity component
    (relative to the body's ``v_body``) into it. Returns the new x, v and the mask of points moved.

    A guard, not the physics: the PPE's Neumann condition keeps water out of a body, but a
    particle squeezed into an acute corner that slides along a wall (the Heinrich wedge's lower
    tip) can be overtaken by the body within one step."""
    poly = [tuple(map(float, pt)) for pt in poly]
    inside = inside_polygon(x, poly)
    if not inside.any():
        return x, v, inside
    return _push_back(x, v, inside, [Wall("outline", tuple(poly + poly[:1]))], v_body, margin)


def push_out_of_walls(x, v, walls, margin, depth, distance=None):
    """Fluid points more than ``depth`` behind a (fixed) wall line: each is put back at
    ``margin`` in front of its nearest wall point and loses its velocity component into the wall.
    Returns x, v and the mask of points moved. The same guard as :func:`push_out_of_polygon`, for
    water that a wave drives through the kernel-thin wall layer where a beach meets a vertical
    wall or behind a slide. Water filling in behind the Zhou & Teng slide comes close to the
    incline's line: pushing everything behind the line (depth 0) out to dx/2 jolted it and the
    wake broke up (t = 0.4 s); depth dx/4 and margin dx/4 leave it alone. ``distance``: the
    points' :func:`signed_wall_distance`, if the caller has it already."""
    behind = (signed_wall_distance(x, walls) if distance is None else distance) < -depth
    if not behind.any():
        return x, v, behind
    return _push_back(x, v, behind, walls, (0.0, 0.0), margin)


def _push_back(x, v, moved, lines, v_line, margin):
    """Move the points ``moved`` (on the wrong side of the polylines ``lines``) to ``margin``
    beyond their nearest point on them and take away their velocity into them, relative to the
    lines' own velocity ``v_line``."""
    n, dist = wall_normals(x[moved], lines)  # from each point towards its nearest line point
    x, v = x.copy(), v.copy()
    x[moved] += (dist + margin)[:, None] * n
    un = np.einsum("pk,pk->p", v[moved] - np.asarray(v_line), n)
    v[moved] -= np.minimum(un, 0.0)[:, None] * n
    return x, v, moved


def incline_direction(incline_deg):
    """Unit vector down an incline at ``incline_deg`` below the horizontal, descending towards +x."""
    th = math.radians(incline_deg)
    return math.cos(th), -math.sin(th)


def truncated_cosine_polygon(midpoint, incline_deg, thickness, length, cosine_length, n_top=41):
    """Cross-section of a truncated-cosine slide lying on an incline (Zhou & Teng 2010; the
    Grilli & Watts 2005 shape): thickness ``b(xi) = (bm/2)(1 + cos(2 pi xi/L0))`` normal to the
    incline for ``|xi| <= Lm/2`` along it, ``xi`` measured from ``midpoint`` (the middle of its
    base, on the incline).

    Returns the vertices in the order the Zhou & Teng case lists them: the base's up-slope end,
    ``n_top`` points of the top at even steps of xi from up-slope to down-slope, the base's
    down-slope end (each end vertex left out where the top meets the incline, Lm = L0)."""
    t = np.array(incline_direction(incline_deg))
    n = np.array([-t[1], t[0]])  # up from the incline
    m = np.asarray(midpoint, dtype=float)
    xi = np.linspace(-0.5 * length, 0.5 * length, n_top)
    b = 0.5 * thickness * (1.0 + np.cos(2.0 * np.pi * xi / cosine_length))
    top = m + xi[:, None] * t + b[:, None] * n
    ends = m + np.array([[-0.5 * length], [0.5 * length]]) * t
    pts = ([ends[0]] if b[0] > 1e-12 * thickness else []) + list(top) + ([ends[1]] if b[-1] > 1e-12 * thickness else [])
    return tuple((float(x), float(y)) for x, y in pts)


def wedge_polygon(corner, incline_deg, length):
    """A right-angled wedge on an incline (Heinrich 1992): a horizontal top of ``length`` from
    ``corner`` (where the top meets the incline) down-slope, a vertical back face, the base on
    the incline. Vertices: the corner, the top's end, the foot of the back face."""
    x, y = float(corner[0]), float(corner[1])
    return (x, y), (x + length, y), (x + length, y - length * math.tan(math.radians(incline_deg)))


def slide_outline(slide):
    """The slide's closed outline as a wall polyline with the fluid outside."""
    poly = list(slide.polygon_m)
    area = 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, poly[1:] + poly[:1]))
    side = "right" if area > 0 else "left"  # counter-clockwise: the inside is on the left
    return Wall(slide.name, tuple(poly + poly[:2]), side)


def slide_particles(slide, dx, n_layers):
    """Boundary particles of a slide and its closed outline.

    ``slide.fill == "layers"``: ``n_layers`` rows inside each face (corners filled), or the whole
    cross-section where it is thinner than that; right for a polygon of a few long faces (the
    Heinrich wedge). ``"lattice"``: a square lattice aligned with the slide's direction of motion,
    its rows dx/2 + k dx above the face that lies on the incline (continuing the incline's own
    wall rows), kept inside the polygon within ``n_layers`` dx of the outline; for a sampled
    curve (many short faces, where face layers come out ragged) and a thin body on an incline.
    Returns ``(points (n, 2) in m, outline)``. The acute vertices of a layered slide get no
    particle of their own: one on the bisector kept the fluid out of the Heinrich wedge's tip but
    gave an immersed wedge at rest +8.7 % of its buoyancy (+0.7 % without). Measurements:
    docs/notes/slides.md."""
    outline = slide_outline(slide)
    if getattr(slide, "fill", "layers") == "lattice":
        poly = np.asarray(slide.polygon_m, dtype=float)
        t = np.asarray(slide.direction, dtype=float)
        t /= np.linalg.norm(t)
        n = np.array([-t[1], t[0]])
        if n[1] < 0:
            n = -n
        xi, eta = (poly - poly[0]) @ t, (poly - poly[0]) @ n
        i = np.arange(int(np.ceil((xi.max() - xi.min()) / dx)))
        j = np.arange(int(np.ceil((eta.max() - eta.min()) / dx)))
        I, J = np.meshgrid(xi.min() + (i + 0.5) * dx, eta.min() + (j + 0.5) * dx, indexing="ij")
        pts = poly[0] + I.reshape(-1, 1) * t + J.reshape(-1, 1) * n
        pts = pts[inside_polygon(pts, poly)]
        pts = pts[wall_normals(pts, [outline])[1] <= n_layers * dx]
        return pts, outline
    p = wall_particles(outline, dx, n_layers)
    p = p[inside_polygon(p, slide.polygon_m)]
    return _drop_close(p, 0.5 * dx), outline  # the closing segment repeats the first


def _drop_close(p, distance):
    """The points of ``p`` in order, leaving out any closer than ``distance`` to one kept before."""
    keep = []
    for i, pt in enumerate(p):
        if not keep or np.min(np.hypot(*(p[keep] - pt).T)) > distance:
            keep.append(i)
    return p[keep]
