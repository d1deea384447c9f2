"""NED/ENU conversions in all four quadrants, yaw both ways, PX4 custom modes."""

from __future__ import annotations

import math

import pytest

from fleet.px4 import frames, modes

# (east, north, up) -> (north, east, down) in each quadrant, plus above and below the plane.
QUADRANTS = [
    ((3.0, 4.0, 2.0), (4.0, 3.0, -2.0)),  # NE
    ((-3.0, 4.0, 2.0), (4.0, -3.0, -2.0)),  # NW
    ((-3.0, -4.0, -1.0), (-4.0, -3.0, 1.0)),  # SW
    ((3.0, -4.0, 0.5), (-4.0, 3.0, -0.5)),  # SE
]


@pytest.mark.parametrize("enu,ned", QUADRANTS)
def test_position_quadrants(enu, ned):
    assert tuple(frames.enu_to_ned(*enu)) == ned
    assert tuple(frames.ned_to_enu(*ned)) == enu


# ENU yaw (0 east, CCW) <-> NED yaw (0 north, CW), one heading per quadrant and the axes.
YAWS_DEG = [
    (0.0, 90.0),  # facing east
    (90.0, 0.0),  # north
    (180.0, -90.0),  # west
    (-90.0, 180.0),  # south
    (45.0, 45.0),  # north-east
    (135.0, -45.0),  # north-west
    (-135.0, -135.0),  # south-west
    (-45.0, 135.0),  # south-east
]


@pytest.mark.parametrize("enu_deg,ned_deg", YAWS_DEG)
def test_yaw_quadrants(enu_deg, ned_deg):
    ned = math.degrees(frames.yaw_enu_to_ned(math.radians(enu_deg)))
    assert math.isclose(abs(ned), abs(ned_deg), abs_tol=1e-9) if abs(ned_deg) == 180 else \
        math.isclose(ned, ned_deg, abs_tol=1e-9)
    back = math.degrees(frames.yaw_ned_to_enu(math.radians(ned_deg)))
    assert math.isclose(math.cos(math.radians(back - enu_deg)), 1.0, abs_tol=1e-12)


def test_yaw_agrees_with_the_position_frames():
    """Heading toward a point computed in ENU equals the NED heading to the same point."""
    for e, n in ((1, 2), (-2, 1), (-1, -3), (2, -1)):
        yaw_enu = math.atan2(n, e)
        nn, ee, _ = frames.enu_to_ned(e, n, 0)
        yaw_ned = math.atan2(ee, nn)
        assert math.isclose(frames.wrap_pi(frames.yaw_enu_to_ned(yaw_enu) - yaw_ned), 0,
                            abs_tol=1e-12)


def test_wrap_pi_range():
    for a in (-10.0, -math.pi, 0.0, math.pi, 3 * math.pi, 7.5):
        w = frames.wrap_pi(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


def test_geodetic_round_trip_and_direction():
    lat0, lon0, alt0 = 47.397742, 8.545594, 488.0
    lat, lon, alt = frames.enu_to_geodetic(100.0, -50.0, 10.0, lat0, lon0, alt0)
    assert lat < lat0 and lon > lon0 and alt == 498.0  # south and east of home
    e, n, u = frames.geodetic_to_enu(lat, lon, alt, lat0, lon0, alt0)
    assert (round(e, 6), round(n, 6), round(u, 6)) == (100.0, -50.0, 10.0)


def test_px4_custom_modes():
    assert modes.encode(modes.OFFBOARD) == 6 << 16
    assert modes.encode(modes.TAKEOFF) == (4 << 16) | (2 << 24)
    assert modes.encode(modes.HOLD) == (4 << 16) | (3 << 24)
    assert modes.encode(modes.RETURN) == (4 << 16) | (5 << 24)
    assert modes.encode(modes.LAND) == (4 << 16) | (6 << 24)
    for name in (modes.OFFBOARD, modes.TAKEOFF, modes.HOLD, modes.LAND, modes.RETURN,
                 modes.POSCTL, modes.MISSION):
        assert modes.decode(modes.encode(name)) == name
    assert modes.decode((9 << 16)) == "MODE(9,0)"
    assert modes.decode((6 << 16) | (3 << 24)) == modes.OFFBOARD  # sub ignored outside AUTO
