"""Equal-area partitions of the field around the drop zone, one per drone, and the spots on them.

The field minus the drop zone is cut by rays from the drop-zone centre into ``n`` sectors of equal
area.  The first ray points from the centre to the nearest field edge, so a drop zone on the
middle of one side of a rectangle gives the paper's layout for three drones: a trapezoid facing
the far side (its two parallel edges are the drop zone's inner edge and a piece of the far side)
flanked by two mirror-image trapezoids with the drop zone's corner cut out.  Any convex field and
any number of drones works the same way, because a convex field minus a rectangle is star-shaped
around the rectangle's centre, so every sector is one connected piece.

Each sector gets a waiting spot on the ray through its middle, ``wait_offset_m`` outside the drop
zone's edge, and a home a little further along the same ray.
"""

from __future__ import annotations

import math

from shapely.geometry import LineString, Point, Polygon
from shapely.ops import nearest_points

from fleet.mission.errors import GeometryError

_BISECT_STEPS = 60


def wedge(cx: float, cy: float, a0_rad: float, a1_rad: float, radius_m: float) -> Polygon:
    """A polygonal wedge from (cx, cy) between two angles, reaching past ``radius_m`` everywhere."""
    span = a1_rad - a0_rad
    k = max(2, math.ceil(span / (math.pi / 8)) + 1)
    r = radius_m / math.cos(math.pi / 16)  # chords stay outside the circle of radius_m
    pts = [(cx, cy)] + [(cx + r * math.cos(a0_rad + span * i / (k - 1)),
                         cy + r * math.sin(a0_rad + span * i / (k - 1))) for i in range(k)]
    return Polygon(pts)


def start_angle_rad(area: Polygon, zone: Polygon) -> float:
    c = zone.centroid
    _p, q = nearest_points(c, area.exterior)
    if q.distance(c) < 1e-9:
        return -math.pi / 2
    return math.atan2(q.y - c.y, q.x - c.x)


def equal_area(area: Polygon, zone: Polygon, n: int) -> tuple[list[Polygon], list[float]]:
    """Split ``area - zone`` into ``n`` sectors of equal area; returns them and the n+1 cut angles."""
    if n < 1:
        raise GeometryError("uavs", f"need at least one uav, got {n}")
    region = area.difference(zone)
    c = zone.centroid
    minx, miny, maxx, maxy = area.bounds
    radius = 2.0 * math.hypot(maxx - minx, maxy - miny)
    a0 = start_angle_rad(area, zone)
    total = region.area

    def swept(a: float) -> float:
        return region.intersection(wedge(c.x, c.y, a0, a, radius)).area

    cuts = [a0]
    for i in range(1, n):
        target = total * i / n
        lo, hi = cuts[-1], a0 + 2 * math.pi
        for _ in range(_BISECT_STEPS):
            mid = (lo + hi) / 2
            if swept(mid) < target:
                lo = mid
            else:
                hi = mid
        cuts.append((lo + hi) / 2)
    cuts.append(a0 + 2 * math.pi)
    pieces = []
    for i in range(n):
        piece = region.intersection(wedge(c.x, c.y, cuts[i], cuts[i + 1], radius))
        pieces.append(_one_polygon(piece, i))
    return pieces, cuts


def _one_polygon(geom, index: int) -> Polygon:
    if isinstance(geom, Polygon):
        return geom
    parts = sorted(getattr(geom, "geoms", []), key=lambda g: g.area, reverse=True)
    parts = [p for p in parts if isinstance(p, Polygon)]
    if not parts or sum(p.area for p in parts[1:]) > 1e-6 * parts[0].area:
        raise GeometryError(f"partition[{index}]", "sector is not one connected piece")
    return parts[0]


def spot_on_ray(area: Polygon, zone: Polygon, angle_rad: float, beyond_edge_m: float) -> tuple[float, float]:
    """The point on the ray from the zone centre at ``angle_rad``, ``beyond_edge_m`` past the zone
    edge, pulled back inside the field (by 0.5 m) when the field ends first."""
    c = zone.centroid
    minx, miny, maxx, maxy = area.bounds
    far = 2.0 * math.hypot(maxx - minx, maxy - miny)
    ray = LineString([(c.x, c.y), (c.x + far * math.cos(angle_rad), c.y + far * math.sin(angle_rad))])
    edge = ray.intersection(zone.exterior)
    d_edge = max((Point(c).distance(Point(p)) for p in _points(edge)), default=0.0)
    out = area.exterior.intersection(ray)
    d_field = min((Point(c).distance(Point(p)) for p in _points(out)), default=far)
    d = min(d_edge + beyond_edge_m, max(d_edge, d_field - 0.5))
    return (c.x + d * math.cos(angle_rad), c.y + d * math.sin(angle_rad))


def _points(geom) -> list[tuple[float, float]]:
    if geom.is_empty:
        return []
    if hasattr(geom, "geoms"):
        return [pt for g in geom.geoms for pt in _points(g)]
    return list(geom.coords)


def spots_around(area: Polygon, zone: Polygon, mids_rad: list[float], offset_m: float,
                 min_gap_m: float) -> list[tuple[float, float]]:
    """One spot per sector, ``offset_m`` outside the zone on the ray through the sector's middle;
    when two come closer than ``min_gap_m`` (narrow sectors), all are spread evenly, in the same
    order, along the part of the ring ``offset_m`` around the zone that lies in the field."""
    spots = [spot_on_ray(area, zone, a, offset_m) for a in mids_rad]
    n = len(spots)
    if all(math.dist(spots[i], spots[j]) >= min_gap_m for i in range(n) for j in range(i + 1, n)):
        return spots
    ring = zone.buffer(offset_m, join_style="mitre").exterior
    part = ring.intersection(area.buffer(-0.5))
    pieces = [g for g in getattr(part, "geoms", [part]) if g.length > 0]
    if not pieces:
        raise GeometryError("drop_zone", f"no room for waiting spots {offset_m} m around the drop zone")
    line = max(pieces, key=lambda g: g.length)
    closed = line.is_ring
    pos = [line.project(Point(s)) for s in spots]
    order = sorted(range(n), key=lambda i: pos[i])
    if closed:
        step = line.length / n
        at = {i: (pos[order[0]] + k * step) % line.length for k, i in enumerate(order)}
    else:
        step = line.length / n
        at = {i: (k + 0.5) * step for k, i in enumerate(order)}
    if step < min_gap_m:
        raise GeometryError("drop_zone", f"{n} waiting spots do not fit {min_gap_m} m apart around it")
    out = []
    for i in range(n):
        p = line.interpolate(at[i])
        out.append((p.x, p.y))
    return out
