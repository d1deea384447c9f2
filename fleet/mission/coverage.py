"""Zig-zag (boustrophedon) coverage of one partition at search altitude.

Lines are parallel to the sweep direction that needs the fewest lines (tried along every edge of
the partition's hull), evenly spaced at no more than ``footprint * (1 - overlap)``, the first and
the last one half a footprint inside the partition's extent.  Each line is cut to the part of the
partition within half a footprint of it, so the union of the footprints swept along the lanes
covers the whole partition (a test checks it by area).  A band that meets the partition in two
pieces (around the drop zone's corner) gives two lanes.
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


def sweep_angle_rad(piece: Polygon, footprint_m: float, spacing_m: float) -> float:
    hull = piece.convex_hull
    coords = list(hull.exterior.coords)
    best: tuple[float, float, float] | None = None
    for (x0, y0), (x1, y1) in zip(coords, coords[1:]):
        if math.hypot(x1 - x0, y1 - y0) < 1e-6:
            continue
        a = math.atan2(y1 - y0, x1 - x0)
        rot = affinity.rotate(hull, -a, origin=(0, 0), use_radians=True)
        _, miny, _, maxy = rot.bounds
        n = _line_count(maxy - miny, footprint_m, spacing_m)
        key = (n, maxy - miny, a)
        if best is None or key[:2] < best[:2]:
            best = key
    return 0.0 if best is None else best[2]


def _line_count(height_m: float, footprint_m: float, spacing_m: float) -> int:
    if height_m <= footprint_m:
        return 1
    return math.ceil((height_m - footprint_m) / spacing_m - 1e-9) + 1


def lanes(piece: Polygon, footprint_m: float, overlap: float, first_id: int = 0,
          start_near: Xy | None = None) -> list[Lane]:
    """Lanes covering ``piece`` in flying order, starting at the end nearest ``start_near``."""
    spacing = footprint_m * (1.0 - overlap)
    a = sweep_angle_rad(piece, footprint_m, spacing)
    rot = affinity.rotate(piece, -a, origin=(0, 0), use_radians=True)
    minx, miny, maxx, maxy = rot.bounds
    h = maxy - miny
    n = _line_count(h, footprint_m, spacing)
    ys = [miny + h / 2] if n == 1 else [miny + footprint_m / 2 + k * (h - footprint_m) / (n - 1)
                                        for k in range(n)]
    half = footprint_m / 2
    rows: list[list[tuple[float, float, float]]] = []
    for y in ys:
        band = rot.intersection(box(minx - 1, y - half, maxx + 1, y + half))
        parts = [g for g in getattr(band, "geoms", [band]) if g.area > 1e-9]
        row = []
        for g in parts:
            gx0, _, gx1, _ = g.bounds
            if gx1 - gx0 >= footprint_m:
                x0, x1 = gx0 + half, gx1 - half
            else:
                x0 = x1 = (gx0 + gx1) / 2
            row.append((x0, max(x1, x0 + 1e-3), y))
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
        if math.dist(world[-1][1], start_near) < math.dist(world[0][0], start_near):
            world = [(q, p) for p, q in reversed(world)]
    return [Lane(first_id + i, p, q) for i, (p, q) in enumerate(world)]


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
