"""Field files, ENU conversion, equal-area partitions and the spots on them."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import Point, Polygon

from fleet.errors import ConfigError
from fleet.mission.field import field_from_enu, load, rectangle
from fleet.mission.plan import build_plan
from tests.conftest import ROOT

RECTS = [(90.0, 60.0), (40.0, 35.0), (30.0, 80.0)]
CONVEX = {
    "hexagon": [(30 * math.cos(k * math.pi / 3), 30 * math.sin(k * math.pi / 3)) for k in range(6)],
    "triangle": [(-40.0, -20.0), (40.0, -20.0), (5.0, 45.0)],
    "trapezoid": [(-50.0, -25.0), (50.0, -25.0), (25.0, 25.0), (-30.0, 25.0)],
    "rotated": [(0.0, 0.0), (60.0, 30.0), (40.0, 70.0), (-20.0, 40.0)],
}


def _fields():
    for w, h in RECTS:
        yield f"rect{w:g}x{h:g}-edge", field_from_enu("r", [(0, 0), (w, 0), (w, h), (0, h)],
                                                      rectangle(w / 2, 3.0, 4, 4))
        yield f"rect{w:g}x{h:g}-centre", field_from_enu("r", [(0, 0), (w, 0), (w, h), (0, h)],
                                                        rectangle(w / 3, h / 2, 5, 3, 20.0))
    for name, pts in CONVEX.items():
        c = Polygon(pts).centroid
        yield name, field_from_enu(name, pts, rectangle(c.x + 2, c.y - 3, 4, 4))


@pytest.mark.parametrize("name,field", list(_fields()), ids=lambda v: v if isinstance(v, str) else "")
@pytest.mark.parametrize("n", range(2, 9))
def test_partitions_have_equal_areas_within_one_percent(name, field, n):
    plan = build_plan(field, n)
    areas = [u.partition.area for u in plan.uavs]
    target = field.area.difference(field.drop_zone).area / n
    assert len(areas) == n
    for i, a in enumerate(areas):
        assert abs(a - target) / target < 0.01, f"{name} n={n}: partition {i} has {a:.2f} m², want {target:.2f}"


@pytest.mark.parametrize("name,field", list(_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_partitions_tile_the_field_without_overlap(name, field):
    plan = build_plan(field, 5)
    pieces = [u.partition for u in plan.uavs]
    for i, a in enumerate(pieces):
        assert a.is_valid and isinstance(a, Polygon), f"{name}: partition {i} is not one polygon"
        assert a.intersection(field.drop_zone).area < 1e-6, f"{name}: partition {i} covers the drop zone"
        for j in range(i + 1, 5):
            assert a.intersection(pieces[j]).area < 1e-6, f"{name}: partitions {i} and {j} overlap"
    total = sum(p.area for p in pieces)
    assert abs(total - field.area.difference(field.drop_zone).area) < 1e-6 * total


def test_paper_three_drone_rectangle_gives_a_trapezoid_between_two_mirror_trapezoids():
    w, h = 40.0, 35.0
    f = field_from_enu("paper", [(0, 0), (w, 0), (w, h), (0, h)], rectangle(w / 2, 2.0, 4, 4))
    plan = build_plan(f, 3)
    right, middle, left = (u.partition for u in plan.uavs)  # counter-clockwise from the south cut
    mid = [c for c in middle.simplify(1e-6).exterior.coords[:-1]]
    assert len(mid) == 4, f"middle partition has vertices {mid}"
    ys = sorted({round(y, 6) for _, y in mid})
    assert ys == [4.0, h], f"middle partition should run from the zone's top edge to the far side: {mid}"
    # mirror images of each other about the field's axis
    mirrored = Polygon([(w - x, y) for x, y in left.exterior.coords])
    assert right.symmetric_difference(mirrored).area < 1e-6
    for p in (right, middle, left):
        assert p.buffer(1e-6).intersects(f.drop_zone.exterior), "every partition borders the drop zone"
        assert max(y for _, y in p.exterior.coords) == pytest.approx(h), "every partition reaches the far side"
    # the side ones: the field's corner column from the south edge to the far side
    assert {(0.0, 0.0), (0.0, h)} <= {(round(x, 6), round(y, 6)) for x, y in left.exterior.coords}


@pytest.mark.parametrize("name,field", list(_fields()), ids=lambda v: v if isinstance(v, str) else "")
def test_waiting_spots_sit_just_outside_the_zone_inside_the_field_one_per_sector(name, field):
    plan = build_plan(field, 4)
    zone = field.drop_zone
    spots = [Point(u.wait_xy) for u in plan.uavs]
    for u, sp in zip(plan.uavs, spots):
        assert field.area.contains(sp), f"{name}: uav {u.uav} waits outside the field at {u.wait_xy}"
        assert not zone.buffer(0.4).contains(sp), f"{name}: uav {u.uav} waits in the zone at {u.wait_xy}"
        assert sp.distance(zone) <= field.mission.wait_offset_m * math.sqrt(2) + 1e-6  # ring corners
        assert field.area.contains(Point(u.home_xy))
    for i in range(4):
        for j in range(i + 1, 4):
            assert spots[i].distance(spots[j]) >= 2.5 - 1e-6, f"{name}: waiting spots {i} and {j} too close"
            assert Point(plan.uavs[i].home_xy).distance(Point(plan.uavs[j].home_xy)) >= 2.5 - 1e-6
    assert zone.contains(Point(plan.drop_xy))


def test_field_files_in_deploy_load_to_their_sizes():
    paper = load(ROOT / "deploy/field-paper.toml")
    minx, miny, maxx, maxy = paper.area.bounds
    assert maxx - minx == pytest.approx(40.0, abs=0.05) and maxy - miny == pytest.approx(35.0, abs=0.05)
    big = load(ROOT / "deploy/field-90x60.toml")
    minx, miny, maxx, maxy = big.area.bounds
    assert maxx - minx == pytest.approx(90.0, abs=0.05) and maxy - miny == pytest.approx(60.0, abs=0.05)
    assert big.drop_zone.area == pytest.approx(25.0, rel=1e-3)


def _write(tmp_path, text: str):
    p = tmp_path / "field.toml"
    p.write_text(text)
    return p


GOOD = """name = "t"
corners = [{lat_deg = 22.0, lon_deg = 39.0}, {lat_deg = 22.0, lon_deg = 39.0005},
           {lat_deg = 22.0004, lon_deg = 39.0005}, {lat_deg = 22.0004, lon_deg = 39.0}]
[drop_zone]
center = {lat_deg = 22.0001, lon_deg = 39.00025}
width_m = 4.0
length_m = 4.0
"""


def test_a_bad_field_file_names_the_bad_field(tmp_path):
    with pytest.raises(ConfigError, match=r"drop_zone.*\$\.drop_zone\.width_m|drop_zone\.width_m"):
        load(_write(tmp_path, GOOD.replace("width_m = 4.0", 'width_m = "wide"')))
    with pytest.raises(ConfigError, match="colour"):
        load(_write(tmp_path, GOOD + "colour = 3\n"))
    with pytest.raises(ConfigError, match="inside the field"):
        load(_write(tmp_path, GOOD.replace("lat_deg = 22.0001", "lat_deg = 22.01")))
    with pytest.raises(ConfigError, match="convex"):
        bow = GOOD.replace("{lat_deg = 22.0004, lon_deg = 39.0005}, {lat_deg = 22.0004, lon_deg = 39.0}",
                           "{lat_deg = 22.0004, lon_deg = 39.0}, {lat_deg = 22.0004, lon_deg = 39.0005}")
        load(_write(tmp_path, bow))
    f = load(_write(tmp_path, GOOD))
    assert f.area.area == pytest.approx(0.0004 * 110_760 * 0.0005 * 103_250, rel=0.02)
