"""Zig-zag coverage: full coverage by area, even spacing, lanes kept off the drop zone."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Polygon

from fleet.mission.coverage import lanes, path_length_m, swept_area
from fleet.mission.field import MissionSpec, field_from_enu, footprint_m, rectangle
from fleet.mission.plan import build_plan

FIELDS = {
    "90x60": ([(0, 0), (90, 0), (90, 60), (0, 60)], (45, 3.0)),
    "40x35": ([(0, 0), (40, 0), (40, 35), (0, 35)], (20, 2.5)),
    "hexagon": ([(30 * math.cos(k * math.pi / 3), 30 * math.sin(k * math.pi / 3)) for k in range(6)], (3, -4)),
    "kite": ([(0, -30), (25, 0), (0, 40), (-25, 0)], (0, 0)),
}


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_lanes_cover_every_partition_by_area(name, n):
    pts, (cx, cy) = FIELDS[name]
    f = field_from_enu(name, pts, rectangle(cx, cy, 4, 4))
    plan = build_plan(f, n)
    avoid = f.drop_zone.buffer(0.5, join_style="mitre")  # lanes stay off the zone and its margin
    for u in plan.uavs:
        seen = swept_area(list(u.lanes), plan.footprint_m)
        left = u.partition.difference(avoid).difference(seen).area
        assert left < 1e-6 * u.partition.area, f"{name} n={n} uav {u.uav}: {left:.4f} m² never seen"
        for ln in u.lanes:
            assert not LineString([ln.start, ln.end]).crosses(f.drop_zone), f"lane {ln.id} crosses the zone"


def test_footprint_follows_altitude_and_field_of_view():
    f = field_from_enu("f", [(0, 0), (10, 0), (10, 10), (0, 10)], rectangle(5, 5, 1, 1),
                       MissionSpec(search_alt_m=4.0, camera_fov_deg=60.0))
    assert footprint_m(f) == pytest.approx(2 * 4.0 * math.tan(math.radians(30)))


@pytest.mark.parametrize("overlap", [0.0, 0.2, 0.3, 0.5])
def test_lines_are_evenly_spaced_no_wider_than_the_footprint_allows(overlap):
    piece = Polygon([(0, 0), (50, 0), (50, 37), (0, 37)])
    fp = 6.0
    ls = lanes(piece, fp, overlap)
    assert ls, "no lanes"
    ys = sorted({round(ln.start[1], 6) for ln in ls} if abs(ls[0].start[1] - ls[0].end[1]) < 1e-9
                else {round(ln.start[0], 6) for ln in ls})
    gaps = [b - a for a, b in zip(ys, ys[1:])]
    assert max(gaps) - min(gaps) < 1e-5, f"uneven spacing {gaps}"
    assert max(gaps) <= fp * (1 - overlap) + 1e-9
    # the first and last line half a spacing in from the edges
    assert ys[0] == pytest.approx(fp * (1 - overlap) / 2)
    assert 37 - ys[-1] == pytest.approx(fp * (1 - overlap) / 2)


def test_lanes_alternate_direction_and_start_near_the_given_point():
    piece = Polygon([(0, 0), (40, 0), (40, 30), (0, 30)])
    ls = lanes(piece, 6.0, 0.3, start_near=(40, 30))
    assert math.dist(ls[0].start, (40, 30)) < 5.0
    for a, b in zip(ls, ls[1:]):
        da = (a.end[0] - a.start[0], a.end[1] - a.start[1])
        db = (b.end[0] - b.start[0], b.end[1] - b.start[1])
        assert da[0] * db[0] + da[1] * db[1] < 0, "consecutive passes fly opposite ways"
    assert path_length_m(ls) > sum(ln.length_m for ln in ls)


def test_long_passes_are_cut_into_collinear_pieces_with_unique_ids():
    piece = Polygon([(0, 0), (60, 0), (60, 10), (0, 10)])
    whole = lanes(piece, 6.0, 0.3)
    cut = lanes(piece, 6.0, 0.3, first_id=100, max_lane_m=12.0)
    assert all(ln.length_m <= 12.0 + 1e-9 for ln in cut)
    assert sum(ln.length_m for ln in cut) == pytest.approx(sum(ln.length_m for ln in whole))
    assert [ln.id for ln in cut] == list(range(100, 100 + len(cut)))
    for a, b in zip(cut, cut[1:]):
        assert math.dist(a.end, b.start) < 10.0
