"""Zig-zag (boustrophedon) coverage of one partition at search altitude.

Lines are parallel to the sweep direction that needs the fewest lines (tried along every edge of
the partition's hull) and evenly spaced at no more than ``spacing = footprint * (1 - overlap)``,
the first and the last half a spacing inside the partition's extent.  Each line becomes a lane
over the extent of the partition within half a spacing of it, less ``(footprint - spacing) / 2``
at each end, so every point of the partition is at most half a spacing across-track from a lane
(where the camera still detects well) and the footprints swept along the lanes cover the
partition (a test checks it by area).  Where the partition's edge is slanted to the lanes, a lane
can pass up to about half a spacing beyond it: set the geofence with at least that margin.
A band that meets the partition in two pieces (around the drop zone's corner) gives two lanes.
"""

from __future__ import annotations

import math

import msgspec
from shapely import affinity
from shapely.geometry import LineString, Polygon, box

Xy = tuple[float, float]


class Lane(msgspec.Struct, frozen=True):
    """One straight pass at search altitude; ``id`` is unique over the whole plan."""

    id: int
    start: Xy
    end: Xy
    dwell_s: float = 0.0  # hover at the end this long (spot searches of known objects)

    @property
    def length_m(self) -> float:
        return math.dist(self.start, self.end)


def sweep_angles_rad(piece: Polygon, spacing_m: float) -> list[tuple[int, float]]:
    """(line count, angle) along every edge of the partition's hull, fewest lines first."""
    hull = piece.convex_hull
    coords = list(hull.exterior.coords)
    out: list[tuple[int, float, float]] = []
    for (x0, y0), (x1, y1) in zip(coords, coords[1:]):
        if math.hypot(x1 - x0, y1 - y0) < 1e-6:
            continue
        a = math.atan2(y1 - y0, x1 - x0)
        rot = affinity.rotate(hull, -a, origin=(0, 0), use_radians=True)
        _, miny, _, maxy = rot.bounds
        out.append((_line_count(maxy - miny, spacing_m, spacing_m), maxy - miny, a))
    out.sort()
    return [(n, a) for n, _h, a in out] or [(1, 0.0)]


def _line_count(height_m: float, footprint_m: float, spacing_m: float) -> int:
    if height_m <= footprint_m:
        return 1
    return math.ceil((height_m - footprint_m) / spacing_m - 1e-9) + 1


def lanes(piece: Polygon, footprint_m: float, overlap: float, first_id: int = 0,
          start_near: Xy | None = None, max_lane_m: float | None = None,
          avoid: Polygon | None = None, fence: Polygon | None = None) -> list[Lane]:
    """Lanes covering ``piece`` in flying order, starting at the end nearest ``start_near``.

    ``max_lane_m`` cuts long passes into equal collinear pieces: the unit of work that the
    sharing protocol hands over (the drone flies straight through the joins).  Lanes are cut
    where they would cross ``avoid`` (the drop zone plus a margin: the FSM flies around it); the
    footprints from the cut ends still reach over the strip beside it.  With a ``fence`` (the
    field), the sweep direction is the one with the fewest lines plus the fewest metres flown
    outside the fence (one line's worth of penalty per spacing outside)."""
    spacing = footprint_m * (1.0 - overlap)
    best: tuple[float, list[Lane]] | None = None
    for n, a in sweep_angles_rad(piece, spacing):
        if best is not None and n >= best[0]:
            break
        got = _lanes_at(a, piece, footprint_m, overlap, first_id, start_near, max_lane_m, avoid)
        score = float(n)
        if fence is not None:
            out = sum(LineString([ln.start, ln.end]).difference(fence).length for ln in got)
            score += out / spacing
        if best is None or score < best[0]:
            best = (score, got)
        if fence is None:
            break
    assert best is not None
    return best[1]


def _lanes_at(a: float, piece: Polygon, footprint_m: float, overlap: float, first_id: int,
              start_near: Xy | None, max_lane_m: float | None, avoid: Polygon | None) -> list[Lane]:
    spacing = footprint_m * (1.0 - overlap)
    rot = affinity.rotate(piece, -a, origin=(0, 0), use_radians=True)
    minx, miny, maxx, maxy = rot.bounds
    h = maxy - miny
    n = _line_count(h, spacing, spacing)
    ys = [miny + h / 2] if n == 1 else [miny + spacing / 2 + k * (h - spacing) / (n - 1)
                                        for k in range(n)]
    d = 0.0 if n == 1 else (h - spacing) / (n - 1)
    inset = (footprint_m - spacing) / 2  # the footprint still reaches past the band's ends
    rows: list[list[tuple[float, float, float]]] = []
    for k, y in enumerate(ys):
        lo = miny - 1 if k == 0 else y - d / 2
        hi = maxy + 1 if k == n - 1 else y + d / 2
        band = rot.intersection(box(minx - 1, lo, maxx + 1, hi))
        parts = [g for g in getattr(band, "geoms", [band]) if g.area > 1e-9]
        row = []
        for g in parts:
            gx0, _, gx1, _ = g.bounds
            if gx1 - gx0 > 2 * inset:
                gx0, gx1 = gx0 + inset, gx1 - inset
            else:
                gx0 = gx1 = (gx0 + gx1) / 2
            row.append((gx0, max(gx1, gx0 + 1e-3), y))
        row.sort()
        rows.append(row)
    segs: list[tuple[Xy, Xy]] = []
    for k, row in enumerate(rows):
        ordered = row if k % 2 == 0 else [(x1, x0, y) for x0, x1, y in reversed(row)]
        segs.extend(((x0, y), (x1, y)) for x0, x1, y in ordered)
    c, s = math.cos(a), math.sin(a)

    def back(p: Xy) -> Xy:
        return (c * p[0] - s * p[1], s * p[0] + c * p[1])

    world = [(back(p), back(q)) for p, q in segs]
    if start_near is not None and world:
        options = [world, [(q, p) for p, q in reversed(world)], [(q, p) for p, q in world],
                   list(reversed(world))]  # the last two fly every pass the other way
        world = min(options, key=lambda w: math.dist(w[0][0], start_near))
    if avoid is not None:
        world = [part for p, q in world for part in _outside(p, q, avoid)]
        world = _patch(world, piece.difference(avoid), footprint_m, (c, s), avoid)
    if max_lane_m:
        world = [piece_ for p, q in world for piece_ in _cut(p, q, max_lane_m)]
    return [Lane(first_id + i, p, q) for i, (p, q) in enumerate(world)]


def _patch(world: list[tuple[Xy, Xy]], area: Polygon, footprint_m: float, cs: tuple[float, float],
           avoid: Polygon) -> list[tuple[Xy, Xy]]:
    """Short extra lanes over what cutting the lanes at ``avoid`` left unseen (a strip beside the
    drop zone), each put after the lane that ends nearest to it."""
    from shapely.geometry import Point

    for _ in range(4):
        lanes_ = [Lane(0, p, q) for p, q in world]
        gap = area.difference(swept_area(lanes_, footprint_m)) if lanes_ else area
        holes = [g for g in getattr(gap, "geoms", [gap]) if g.area > 1e-9]
        if not holes:
            break
        for g in holes:
            pt = g.representative_point()
            if avoid.buffer(0.05).contains(pt):
                pt = Point(*_push_out(pt, avoid))
            p = (pt.x, pt.y)
            q = (p[0] + 1e-3 * cs[0], p[1] + 1e-3 * cs[1])
            k = min(range(len(world)), key=lambda i: math.dist(world[i][1], p)) if world else -1
            world.insert(k + 1, (p, q))
    return world


def _push_out(pt, avoid: Polygon) -> Xy:
    from shapely.ops import nearest_points

    edge = nearest_points(pt, avoid.exterior)[1]
    dx, dy = edge.x - pt.x, edge.y - pt.y
    d = math.hypot(dx, dy) or 1.0
    return (edge.x + 0.1 * dx / d, edge.y + 0.1 * dy / d)


def _outside(p: Xy, q: Xy, avoid: Polygon) -> list[tuple[Xy, Xy]]:
    line = LineString([p, q])
    if not line.intersects(avoid):
        return [(p, q)]
    rest = line.difference(avoid)
    parts = [g for g in getattr(rest, "geoms", [rest]) if not g.is_empty and g.length > 0.05]
    out = []
    for g in parts:
        a, b = g.coords[0], g.coords[-1]
        if math.dist(a, p) > math.dist(b, p):
            a, b = b, a
        out.append(((a[0], a[1]), (b[0], b[1])))
    out.sort(key=lambda ab: math.dist(ab[0], p))
    return out


def _cut(p: Xy, q: Xy, max_m: float) -> list[tuple[Xy, Xy]]:
    k = max(1, math.ceil(math.dist(p, q) / max_m - 1e-9))
    pts = [(p[0] + (q[0] - p[0]) * i / k, p[1] + (q[1] - p[1]) * i / k) for i in range(k + 1)]
    return list(zip(pts, pts[1:]))


def swept_area(lanes_: list[Lane], footprint_m: float) -> Polygon:
    """The ground seen along the lanes by a square footprint aligned with the direction of flight."""
    from shapely.ops import unary_union

    return unary_union([LineString([ln.start, ln.end]).buffer(footprint_m / 2, cap_style="square")
                        for ln in lanes_])


def path_length_m(lanes_: list[Lane]) -> float:
    total = 0.0
    for i, ln in enumerate(lanes_):
        total += ln.length_m
        if i + 1 < len(lanes_):
            total += math.dist(ln.end, lanes_[i + 1].start)
    return total
