"""The one place where NED meets ENU.

PX4 speaks NED on the wire (x north, y east, z down; yaw from north, clockwise); the rest of
fleet uses ENU (x east, y north, z up; yaw from east, counter-clockwise).  Every conversion
goes through these functions, which are pure and exact up to float rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Enu(NamedTuple):
    e: float
    n: float
    u: float


class Ned(NamedTuple):
    n: float
    e: float
    d: float


def wrap_pi(a_rad: float) -> float:
    """Wrap an angle into (-pi, pi]."""
    a = math.fmod(a_rad + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


def enu_to_ned(e: float, n: float, u: float) -> Ned:
    return Ned(n, e, -u)


def ned_to_enu(n: float, e: float, d: float) -> Enu:
    return Enu(e, n, -d)


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """ENU yaw (0 = east, CCW positive) to NED yaw (0 = north, CW positive)."""
    return wrap_pi(math.pi / 2 - yaw_enu_rad)


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    return wrap_pi(math.pi / 2 - yaw_ned_rad)


# Flat-earth conversion between geodetic and a local tangent plane, as PX4's map projection
# does for the short distances of a field (azimuthal equidistant would differ by < 1 mm/km).
EARTH_RADIUS_M = 6_371_000.0


def geodetic_to_enu(lat_deg: float, lon_deg: float, alt_m: float,
                    lat0_deg: float, lon0_deg: float, alt0_m: float) -> Enu:
    n = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    e = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return Enu(e, n, alt_m - alt0_m)


def enu_to_geodetic(e: float, n: float, u: float,
                    lat0_deg: float, lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    lat = lat0_deg + math.degrees(n / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat, lon, alt0_m + u
