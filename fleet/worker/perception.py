"""From one camera frame's detections to the mission FSM's ``seen`` and ``object_xy``.

The vision thread localises every detection of a frame (:func:`localise`); the owner loop then
picks the object (:func:`choose`).  The detector returns discs sorted by distance to the image
centre; the closest disc whose
localised position is outside the drop zone (grown by ``zone_margin_m``) and that is this
drone's to pick (``mine(e, n)``: inside its own partition, :func:`partition_test`, or work
sharing's rule) is the object.  Discs in the drop zone
are delivered ones, never picked again; discs in a neighbour's partition (the wide lens sees
6 m around) are left to their owner, whose lanes cover them, so that two drones never come
down on one disc.  Localisation is the paper's
(:func:`fleet.vision.localise.locate`), with the camera's own model and size, except for a disc
big and near the centre (the last metres of a pick), measured by its own known size
(:func:`fleet.vision.localise.ruler_offset`); in the last half metre (a disc of 40 px radius
or more) wherever it is whole in the frame: there the fitted lens model placed a disc 10 cm
off 3 cm short (a third of its offset), the ruler within 1.6 cm, and a fix that switched
between the two as the drone crossed 5 cm off made the hover's offset jump.  The drop zone's centre is localised too
(:func:`locate_zone`) when the frame shows it whole: the drop aims at it
(:mod:`fleet.mission.zone_sight`).  Pure.
"""

from __future__ import annotations

import math
from typing import Callable

import msgspec

from fleet.vision.detection import Result
from fleet.vision.localise import locate, ruler_offset
from fleet.vision.model import GroundModel, body_to_enu
from fleet.vision.prior import DISC_DIAMETER_M

Box = tuple[float, float, float, float]
RULER_MIN_PX = 12.0  # a disc this big (radius, px) near the centre is measured by its own size
RULER_REACH = 0.6  # ... while wholly within this fraction of the half-frame from the centre
RULER_NEAR_PX = 40.0  # a disc this big (the last half metre of a pick) is measured by its size
RULER_NEAR_REACH = 0.95  # ... anywhere its measured size is whole (not cut by the frame's edge)
# A disc this far outside the drone's partition is its too: each drone places a disc with its
# own estimate, about 1 m off, so two neighbours could each put one by their border in the
# other's partition (as work sharing's CUT_BAND_M, fleet.worker.sharing; docs/mission.md)
PARTITION_MARGIN_M = 1.0


class Sight(msgspec.Struct, frozen=True):
    seen: bool
    object_xy: tuple[float, float] | None = None
    color: str = ""
    ignored: int = 0  # discs seen in the drop zone or in a neighbour's partition
    capture_s: float | None = None  # when the frame was exposed (the fix is the pose's then)


class Lens(msgspec.Struct, frozen=True):
    model: GroundModel
    width_px: int
    height_px: int


class Fix(msgspec.Struct, frozen=True):
    """One detection localised on the ground (field frame)."""

    e_m: float
    n_m: float
    color: str


def localise(result: Result | None, pose: tuple[float, float, float], yaw_rad: float, lens: Lens,
             object_height_m: float, min_height_m: float = 0.05) -> list[Fix]:
    """Every detection on the ground; ``pose`` is the camera's field-frame position (``u`` =
    height above the ground).  The vision thread's part: pure, no fleet state."""
    if result is None or pose[2] - object_height_m < min_height_m:
        return []
    out = []
    for det in result.detections:
        if _ruler_fits(det.x, det.y, det.radius, lens):
            xr, yf = ruler_offset(det.x, det.y, det.radius, DISC_DIAMETER_M / 2, lens.width_px,
                                  lens.height_px)
            de, dn = body_to_enu(xr, yf, yaw_rad)
            out.append(Fix(pose[0] + de, pose[1] + dn, det.color))
            continue
        fix = locate(det.x, det.y, pose[0], pose[1], pose[2], yaw_rad, lens.model, lens.width_px,
                     lens.height_px, object_height_m)
        out.append(Fix(fix.e_m, fix.n_m, det.color))
    return out


ZONE_EDGE_PX = 3.0  # a zone whose rectangle comes this close to the frame's edge is not whole
ZONE_SIZE_TOL = (0.5, 1.6)  # the located side over the zone's known side: what is the zone


def locate_zone(result: Result | None, pose: tuple[float, float, float], yaw_rad: float,
                lens: Lens, size_m: tuple[float, float] | None = None,
                min_height_m: float = 0.5) -> tuple[float, float] | None:
    """The drop zone's centre on the ground (field frame, the pose's), from a frame that shows
    it whole: the mean of its four corners, each localised through the lens model (the image of
    the rectangle's centre is not the centre's image off the axis of a wide lens).  None when
    the zone is not seen, touches the frame's edge, or (``size_m``: its known width and length)
    has sides unlike the zone's."""
    zd = None if result is None else result.drop_zone
    if zd is None or pose[2] < min_height_m:
        return None
    w, h = lens.width_px, lens.height_px
    if any(x < ZONE_EDGE_PX or y < ZONE_EDGE_PX or x > w - 1 - ZONE_EDGE_PX
           or y > h - 1 - ZONE_EDGE_PX for x, y in zd.corners):
        return None
    pts = [locate(x, y, pose[0], pose[1], pose[2], yaw_rad, lens.model, w, h, 0.0)
           for x, y in zd.corners]
    if size_m is not None:
        sides = [math.hypot(a.e_m - b.e_m, a.n_m - b.n_m) for a, b in zip(pts, pts[1:] + pts[:1])]
        known = math.sqrt(size_m[0] * size_m[1])
        lo, hi = ZONE_SIZE_TOL
        if not all(lo * known <= s <= hi * known for s in sides):
            return None
    return (sum(p.e_m for p in pts) / 4, sum(p.n_m for p in pts) / 4)


def _ruler_fits(x: float, y: float, r: float, lens: Lens) -> bool:
    """Is the disc big enough and near enough the centre for its own size to be the ruler."""
    half = min(lens.width_px, lens.height_px) / 2
    off = math.hypot(x - (lens.width_px - 1) / 2, y - (lens.height_px - 1) / 2)
    reach = RULER_NEAR_REACH if r >= RULER_NEAR_PX else RULER_REACH
    return r >= RULER_MIN_PX and off + r <= reach * half


def choose(fixes: list[Fix] | tuple[Fix, ...], zone_box: Box | None, zone_margin_m: float = 0.5,
           mine: Callable[[float, float], bool] | None = None) -> Sight:
    """The object among ``fixes``: the first outside the drop zone that is this drone's."""
    ignored = 0
    for fix in fixes:
        if (zone_box is not None and _inside(fix.e_m, fix.n_m, zone_box, zone_margin_m)) \
                or (mine is not None and not mine(fix.e_m, fix.n_m)):
            ignored += 1
            continue
        return Sight(True, (fix.e_m, fix.n_m), fix.color, ignored)
    return Sight(False, None, "", ignored)


def observe(result: Result | None, pose: tuple[float, float, float], yaw_rad: float, lens: Lens,
            zone_box: Box | None, object_height_m: float, zone_margin_m: float = 0.5,
            min_height_m: float = 0.05, mine: Callable[[float, float], bool] | None = None) -> Sight:
    """:func:`localise` then :func:`choose`, for one frame."""
    if result is None or pose[2] - object_height_m < min_height_m:
        return Sight(False)
    return choose(localise(result, pose, yaw_rad, lens, object_height_m, min_height_m),
                  zone_box, zone_margin_m, mine)


def partition_test(polygon, margin_m: float = PARTITION_MARGIN_M) -> Callable[[float, float], bool]:
    """``mine(e, n)`` of the partition strategies: inside ``polygon`` grown by ``margin_m``."""
    from shapely.geometry import Point
    from shapely.prepared import prep

    area = prep(polygon.buffer(margin_m))
    return lambda e, n: area.contains(Point(e, n))


def _inside(e: float, n: float, box: Box, margin: float) -> bool:
    return box[0] - margin <= e <= box[2] + margin and box[1] - margin <= n <= box[3] + margin
