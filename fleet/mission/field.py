"""The field file and its conversion to the local ENU frame.

A field file is TOML: the field's corners (latitude/longitude, any order around the polygon), the
drop-zone rectangle (centre, size, yaw) and optional mission numbers.  Everything downstream works
in metres in a local East-North-Up frame whose origin is the mean of the corners (pymap3d).
This module only reads and converts; it never plans.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import pymap3d
from shapely.geometry import Polygon

from fleet.errors import ConfigError
from fleet.mission.errors import GeometryError


class LatLon(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    lat_deg: float
    lon_deg: float


class DropZoneSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A rectangle ``width_m`` along its own east axis, ``length_m`` along its north axis, turned
    counter-clockwise by ``yaw_deg`` about its centre."""

    center: LatLon
    width_m: float
    length_m: float
    yaw_deg: float = 0.0


class MissionSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    search_alt_m: float = 3.0
    release_alt_m: float = 2.0
    speed_m_s: float = 2.0
    camera_fov_deg: float = 90.0  # usable detection cone of the downward camera
    overlap: float = 0.3  # fraction of the footprint shared by neighbouring lines
    wait_offset_m: float = 2.0  # waiting spots this far outside the drop-zone edge
    home_offset_m: float = 4.0  # default homes this far beyond the waiting spots
    max_lane_m: float = 12.0  # lanes are cut into pieces this long (the unit of shared work)


class FieldFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    name: str
    corners: list[LatLon]
    drop_zone: DropZoneSpec
    mission: MissionSpec = MissionSpec()
    homes: list[LatLon] = []  # optional, one per uav; default: computed beside the waiting spots


class Field(msgspec.Struct, frozen=True):
    """The field in local ENU metres, ready for planning."""

    name: str
    origin: LatLon
    area: Polygon
    drop_zone: Polygon
    mission: MissionSpec
    homes_enu: tuple[tuple[float, float], ...] = ()


def load(path: str | Path) -> Field:
    """Read and check a field file; a bad one raises :class:`ConfigError` naming the field."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError("field", f"cannot read: {exc.strerror}", str(p)) from exc
    try:
        spec = msgspec.toml.decode(raw, type=FieldFile)
    except msgspec.ValidationError as exc:
        raise ConfigError(_path_of(str(exc)), str(exc), str(p)) from exc
    except msgspec.DecodeError as exc:
        raise ConfigError("field", f"not valid TOML: {exc}", str(p)) from exc
    try:
        return to_enu(spec)
    except GeometryError as exc:
        raise ConfigError(exc.what, exc.problem, str(p)) from exc


def _path_of(message: str) -> str:
    marker = "at `$."
    if marker in message:
        return message.split(marker, 1)[1].split("`", 1)[0]
    return "field"


def to_enu(spec: FieldFile) -> Field:
    if len(spec.corners) < 3:
        raise GeometryError("corners", f"need at least 3 corners, got {len(spec.corners)}")
    lat0 = sum(c.lat_deg for c in spec.corners) / len(spec.corners)
    lon0 = sum(c.lon_deg for c in spec.corners) / len(spec.corners)
    origin = LatLon(lat0, lon0)

    def enu(c: LatLon) -> tuple[float, float]:
        e, n, _u = pymap3d.geodetic2enu(c.lat_deg, c.lon_deg, 0.0, lat0, lon0, 0.0)
        return (float(e), float(n))

    pts = [enu(c) for c in spec.corners]
    hull = Polygon(pts).convex_hull
    area = Polygon(pts)
    if not area.is_valid or area.area <= 0 or abs(hull.area - area.area) > 1e-6 * hull.area:
        raise GeometryError("corners", "the field must be a convex polygon in corner order")
    area = hull  # counter-clockwise, first point not repeated twice
    dz = spec.drop_zone
    if dz.width_m <= 0 or dz.length_m <= 0:
        raise GeometryError("drop_zone", f"size must be positive, got {dz.width_m} x {dz.length_m} m")
    ce, cn = enu(dz.center)
    zone = rectangle(ce, cn, dz.width_m, dz.length_m, dz.yaw_deg)
    if not area.buffer(1e-6).contains(zone):
        raise GeometryError("drop_zone", "the drop zone must lie inside the field")
    m = spec.mission
    if not 0.0 <= m.overlap < 0.9:
        raise GeometryError("mission.overlap", f"expected 0 <= overlap < 0.9, got {m.overlap}")
    if not 1.0 <= m.camera_fov_deg < 170.0:
        raise GeometryError("mission.camera_fov_deg", f"expected 1..170, got {m.camera_fov_deg}")
    if m.search_alt_m <= 0 or m.speed_m_s <= 0:
        raise GeometryError("mission", "search_alt_m and speed_m_s must be positive")
    return Field(spec.name, origin, area, zone, m, tuple(enu(h) for h in spec.homes))


def rectangle(e_m: float, n_m: float, width_m: float, length_m: float, yaw_deg: float = 0.0) -> Polygon:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    corners = [(-width_m / 2, -length_m / 2), (width_m / 2, -length_m / 2),
               (width_m / 2, length_m / 2), (-width_m / 2, length_m / 2)]
    return Polygon([(e_m + c * x - s * y, n_m + s * x + c * y) for x, y in corners])


def from_enu(field: Field, e_m: float, n_m: float) -> LatLon:
    """ENU metres back to latitude/longitude (for the shell and the GCS map)."""
    lat, lon, _h = pymap3d.enu2geodetic(e_m, n_m, 0.0, field.origin.lat_deg, field.origin.lon_deg, 0.0)
    return LatLon(float(lat), float(lon))


def footprint_m(field: Field) -> float:
    """Width of the camera's usable ground footprint at search altitude."""
    m = field.mission
    return 2.0 * m.search_alt_m * math.tan(math.radians(m.camera_fov_deg) / 2.0)


def field_from_enu(name: str, corners_enu: list[tuple[float, float]], zone: Polygon,
                   mission: MissionSpec = MissionSpec()) -> Field:
    """A field given directly in ENU metres (tests, the fast simulator)."""
    return Field(name, LatLon(0.0, 0.0), Polygon(corners_enu).convex_hull, zone, mission)
