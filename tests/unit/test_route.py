"""Transit around the drop zone (``fleet.mission.route.via``): every point of the field outside
the zone is reached without crossing it, also a strip between the zone and the field's edge."""

from __future__ import annotations

import math

import pytest

from fleet.mission.route import crosses, via

ZONE = (-2.0, -8.5, 2.0, -4.5)  # a 4 x 4 m drop zone 0.5 m from the field's south edge
FENCE = (-9.0, -9.0, 9.0, 9.0)
INNER = (ZONE[0] - 0.3, ZONE[1] - 0.3, ZONE[2] + 0.3, ZONE[3] + 0.3)


def fly(pos, target, fence=FENCE, hops: int = 6):
    """Follow ``via`` corner by corner; the path flown."""
    path = [pos]
    for _ in range(hops):
        nxt = via(path[-1], target, ZONE, fence=fence)
        if math.dist(nxt, path[-1]) < 1e-9:
            break
        path.append(nxt)
        if math.dist(nxt, target) < 1e-9:
            break
    return path


@pytest.mark.parametrize("start", [(3.5, -3.0), (0.0, 0.0), (6.0, -8.0), (-6.0, -3.0)])
@pytest.mark.parametrize("target", [(0.75, -8.9), (-0.75, -8.9), (0.0, -3.0), (-6.0, -8.5)])
def test_every_target_outside_the_zone_is_reached_without_crossing_it(start, target):
    path = fly(start, target)
    assert math.dist(path[-1], target) < 1e-9, path  # (before: stuck at the north-east corner)
    assert not any(crosses(a, b, INNER) for a, b in zip(path, path[1:])), path
    assert all(FENCE[0] <= x <= FENCE[2] and FENCE[1] <= y <= FENCE[3] for x, y in path), path


def test_a_straight_line_clear_of_the_zone_is_flown_straight():
    assert via((5.0, -8.0), (5.0, 8.0), ZONE, fence=FENCE) == (5.0, 8.0)
    assert via((0.0, 0.0), (0.0, -5.0), ZONE, fence=FENCE) == (0.0, -5.0)  # into it: drop's job


@pytest.mark.parametrize("target", [(8.0, 0.0), (8.0, -6.0), (6.0, 6.0)])
def test_a_drone_going_past_the_zone_does_not_squeeze_through_a_narrow_strip_at_the_edge(target):
    start = (-3.5, -8.0)  # a waiting spot west of the zone, by the field's south edge
    path = fly(start, target)
    assert math.dist(path[-1], target) < 1e-9, path
    assert not any(crosses(a, b, INNER) for a, b in zip(path, path[1:])), path
    assert all(y > ZONE[3] for _x, y in path[1:-1]), f"through the 0.5 m strip south of the zone: {path}"
