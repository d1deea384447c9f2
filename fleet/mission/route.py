"""Transit around the drop zone: a drone that is not dropping never flies over it.

``via(pos, target, box)`` is the point to fly to next: the target itself when the straight line
stays clear of the box (the drop zone grown by a margin), else the corner of a slightly larger box
that makes the shortest clear detour (one or two corners; a corner beyond the field's fence turns
at the fence, so a strip between the zone and the field's edge can be reached).  Stateless, so the
FSM asks again at every step and the drone turns the corners one by one.
"""

from __future__ import annotations

import math

Xy = tuple[float, float]
Box = tuple[float, float, float, float]  # x0, y0, x1, y1


def crosses(a: Xy, b: Xy, box: Box) -> bool:
    """Does the open segment a-b pass through the box's interior? (Liang-Barsky clipping)"""
    x0, y0, x1, y1 = box
    dx, dy = b[0] - a[0], b[1] - a[1]
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, a[0] - x0), (dx, x1 - a[0]), (-dy, a[1] - y0), (dy, y1 - a[1])):
        if abs(p) < 1e-12:
            if q <= 0:
                return False
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1:
            return False
    return t1 - t0 > 1e-9


def inside(p: Xy, box: Box) -> bool:
    return box[0] < p[0] < box[2] and box[1] < p[1] < box[3]


def via(pos: Xy, target: Xy, zone: Box, margin_m: float = 1.5, fence: Box | None = None,
        clear_m: float = 0.3) -> Xy:
    """``zone`` is the drop zone's box; lines must stay ``clear_m`` off it, detours turn at
    corners ``margin_m`` out, or at ``fence`` (the field's bounding box) where that is nearer.
    A drone going into the zone is let through: that is the ``drop`` state's job.  A drone in
    it or within ``clear_m`` of it (leaving after a drop, or blown in by a gust on the strip
    by the field's edge) leaves by the side that makes the shortest way on, unless its line
    on misses the zone itself."""
    inner = (zone[0] - clear_m, zone[1] - clear_m, zone[2] + clear_m, zone[3] + clear_m)
    if inside(target, inner):
        return target
    if inside(pos, inner):
        return target if not crosses(pos, target, zone) else _exit(pos, target, inner, fence)
    if not crosses(pos, target, inner):
        return target
    x0, y0, x1, y1 = zone[0] - margin_m, zone[1] - margin_m, zone[2] + margin_m, zone[3] + margin_m
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    narrow = [False] * 4
    if fence is not None:  # a corner beyond the field turns at the field's edge instead
        clamped = [(min(max(c[0], fence[0]), fence[2]), min(max(c[1], fence[1]), fence[3]))
                   for c in corners]
        narrow = [c != k for c, k in zip(corners, clamped)]
        corners = clamped
    # a strip narrower than the margin between the zone and the field's edge is for what lies in
    # it (or next to the zone): a drone passing through it to go on would brush the zone
    near = _gap(target, zone) < margin_m or _gap(pos, zone) < margin_m  # (or the drone is in it)
    ok = [not inside(c, inner) and (near or not narrow[i]) for i, c in enumerate(corners)]
    best: tuple[float, Xy] | None = None
    for i, c in enumerate(corners):
        if not ok[i] or crosses(pos, c, inner) or math.dist(pos, c) < 1e-6:
            continue  # (a corner the drone is at is no next point: it would stay there)
        if not crosses(c, target, inner):
            cost = math.dist(pos, c) + math.dist(c, target)
        else:
            cost = math.inf
            for j in ((i + 1) % 4, (i - 1) % 4):
                c2 = corners[j]
                if ok[j] and not crosses(c, c2, inner) and not crosses(c2, target, inner):
                    cost = min(cost, math.dist(pos, c) + math.dist(c, c2) + math.dist(c2, target))
        if best is None or cost < best[0]:
            best = (cost, c)
    return target if best is None else best[1]


def _gap(p: Xy, box: Box) -> float:
    """How far ``p`` is from the box (0 inside it)."""
    return math.hypot(max(box[0] - p[0], 0.0, p[0] - box[2]), max(box[1] - p[1], 0.0, p[1] - box[3]))


def _exit(pos: Xy, target: Xy, inner: Box, fence: Box | None, step_m: float = 0.3,
          tie_m: float = 0.5) -> Xy:
    """The point just outside ``inner`` straight out of its nearest side from ``pos`` (the least
    time over the zone); of sides as near within ``tie_m``, the one that makes the shortest way
    on to ``target``.  A side the fence leaves no room past is skipped; with none, ``target``."""
    x0, y0, x1, y1 = inner
    out: list[tuple[float, float, Xy]] = []
    for c in ((x0 - step_m, pos[1]), (x1 + step_m, pos[1]), (pos[0], y0 - step_m),
              (pos[0], y1 + step_m)):
        if fence is not None:
            c = (min(max(c[0], fence[0]), fence[2]), min(max(c[1], fence[1]), fence[3]))
        if not inside(c, inner):
            out.append((math.dist(pos, c), math.dist(pos, c) + math.dist(c, target), c))
    if not out:
        return target
    nearest = min(d for d, _, _ in out)
    return min((o for o in out if o[0] <= nearest + tie_m), key=lambda o: o[1])[2]
