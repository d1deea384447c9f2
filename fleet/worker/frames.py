"""Frames of the worker: the vehicle's local ENU (metres from its PX4 home) and the field's ENU
(metres from the mean of the field's corners, the mission plan's frame), and the carrot that
turns a far position target into a set-point the vehicle flies at the wanted speed.

Pure: numbers in, numbers out.  NED never appears here (it stays inside ``fleet.px4``).
"""

from __future__ import annotations

import math

import msgspec
import pymap3d

Xyz = tuple[float, float, float]


class HomeFrame(msgspec.Struct, frozen=True):
    """Where the vehicle's home (the origin of its local position) is in the field frame."""

    home_e_m: float
    home_n_m: float
    origin_lat_deg: float
    origin_lon_deg: float

    @classmethod
    def of(cls, home_lat_deg: float, home_lon_deg: float, origin_lat_deg: float,
           origin_lon_deg: float) -> "HomeFrame":
        e, n, _u = pymap3d.geodetic2enu(home_lat_deg, home_lon_deg, 0.0, origin_lat_deg,
                                        origin_lon_deg, 0.0)
        return cls(float(e), float(n), origin_lat_deg, origin_lon_deg)

    def to_field(self, local: Xyz) -> Xyz:
        return (local[0] + self.home_e_m, local[1] + self.home_n_m, local[2])

    def to_local(self, field: Xyz) -> Xyz:
        return (field[0] - self.home_e_m, field[1] - self.home_n_m, field[2])

    def latlon(self, field_e_m: float, field_n_m: float) -> tuple[float, float]:
        lat, lon, _h = pymap3d.enu2geodetic(field_e_m, field_n_m, 0.0, self.origin_lat_deg,
                                            self.origin_lon_deg, 0.0)
        return float(lat), float(lon)


def carrot(pos: Xyz, target: Xyz, speed_m_s: float, horizon_s: float = 1.0) -> Xyz:
    """A position set-point on the way to ``target``, at most ``speed_m_s * horizon_s`` ahead of
    ``pos``: PX4's position loop (P gain about 1/s) then flies at about ``speed_m_s`` instead of
    its own maximum.  The target itself once it is that close, so the drone settles on it."""
    d = math.dist(pos, target)
    reach = max(0.05, speed_m_s * horizon_s)
    if d <= reach:
        return target
    k = reach / d
    return tuple(p + (t - p) * k for p, t in zip(pos, target))  # type: ignore[return-value]
