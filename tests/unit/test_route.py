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


@pytest.mark.parametrize("start", [(0.75, -8.9), (-0.7, -8.9), (-0.1, -8.3), (-0.1, -8.65),
                                   (-2.1, -6.0)])
@pytest.mark.parametrize("target", [(0.0, 0.0), (1.23, -3.37), (-4.4, -8.1), (6.0, 6.0)])
def test_a_drone_in_the_strip_or_blown_into_the_zone_leaves_it_without_crossing_it(start, target):
    """A patch point of the 0.5 m strip south of the zone, and places a gust can push a drone
    flying it to (into the zone, 0.2 m in; its 0.3 m clearance; its west side): seen in a
    full-stack run, the survivor flew straight north across the zone from there while the zone
    was closed for a drone landed in it."""
    path = fly(start, target, hops=8)
    assert math.dist(path[-1], target) < 1e-9, path
    zone_legs = [(a, b) for a, b in zip(path, path[1:]) if crosses(a, b, ZONE)]
    assert len(zone_legs) <= 1 and all(a == start for a, _ in zone_legs), path  # out first
    out = path[1] if zone_legs else start
    assert math.dist(start, out) <= 0.5 + 0.3 + 0.5, path  # by the nearest side, not across
    assert not any(crosses(a, b, INNER) for a, b in zip(path[1:], path[2:])), path
    assert all(FENCE[0] <= x <= FENCE[2] and FENCE[1] <= y <= FENCE[3] for x, y in path), path


def test_a_drone_leaving_after_its_drop_goes_out_by_the_side_towards_its_way_on():
    centre = (0.0, -6.5)
    assert via(centre, (0.0, 0.0), ZONE, fence=FENCE) == pytest.approx((0.0, -3.9))
    assert via(centre, (8.0, -6.5), ZONE, fence=FENCE) == pytest.approx((2.6, -6.5))  # east
    assert via(centre, (8.0, -5.0), ZONE, fence=FENCE) == pytest.approx((2.6, -6.5))
    assert via((2.6, -6.5), (8.0, -5.0), ZONE, fence=FENCE) == (8.0, -5.0)  # then on, straight
