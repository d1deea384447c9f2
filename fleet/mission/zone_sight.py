"""Where the drop zone is in the drone's estimate frame, from the downward camera.

The plan puts the drop zone at its surveyed place in the field frame, but the drone flies on
its position estimate, whose GPS-like bias wanders by a metre or more: a drop aimed at the
surveyed centre with the estimate lands that far off (seed 1 of the full stack dropped a disc
0.47 m outside the 4 x 4 m zone).  The zone is a marker the camera sees (the paper detects it
like a disc colour), so the drone localises its centre in each frame that shows it whole
(:func:`fleet.worker.perception.locate_zone`, with the pose at the frame's capture instant):
that fix is ``zone + bias``, in the same frame the drone flies in.  This module keeps the
offset between those fixes and the surveyed centre, low-passed (``gain`` per fix), and says
where to drop: the surveyed centre plus the offset while a fix is newer than ``fresh_s`` (the
bias wanders with a time constant of about a minute: an older offset is no better than none),
else the surveyed centre.  A fix more than ``max_offset_m`` from the surveyed centre is not the
zone (or not a bias the estimate can have) and is counted and left out.  The lens model
under-reports large offsets a little; as the drone closes on the zone the offsets shrink and the
fixes converge on the zone's true centre.

Pure: fixes, instants and the surveyed centre in, data out.
"""

from __future__ import annotations

import math

import msgspec

Xy = tuple[float, float]


class ZoneSightConfig(msgspec.Struct, frozen=True):
    gain: float = 0.3  # of each new fix's offset (a few frames' low-pass)
    max_offset_m: float = 4.0  # a fix farther than this from the surveyed centre is refused
    fresh_s: float = 30.0  # an offset older than this is not used


class ZoneSight(msgspec.Struct, frozen=True):
    offset: Xy = (0.0, 0.0)  # the zone as seen minus the zone as surveyed (estimate frame)
    fixes: int = 0
    refused: int = 0
    last_s: float | None = None  # the capture instant of the newest fix folded in


def fold(s: ZoneSight, fix_xy: Xy, surveyed_xy: Xy, fix_s: float,
         cfg: ZoneSightConfig = ZoneSightConfig()) -> ZoneSight:
    """One more fix of the zone's centre (captured at ``fix_s``) into the offset; a repeated or
    older fix counts once."""
    if s.last_s is not None and fix_s <= s.last_s:
        return s
    de, dn = fix_xy[0] - surveyed_xy[0], fix_xy[1] - surveyed_xy[1]
    if math.hypot(de, dn) > cfg.max_offset_m:
        return msgspec.structs.replace(s, refused=s.refused + 1)
    if s.fixes == 0 or s.last_s is None or fix_s - s.last_s > cfg.fresh_s:
        off = (de, dn)  # the first fix, or the first after a stale offset, is taken whole
    else:
        off = (s.offset[0] + cfg.gain * (de - s.offset[0]),
               s.offset[1] + cfg.gain * (dn - s.offset[1]))
    return ZoneSight(off, s.fixes + 1, s.refused, fix_s)


def fresh(s: ZoneSight, now: float, cfg: ZoneSightConfig = ZoneSightConfig()) -> bool:
    return s.last_s is not None and now - s.last_s <= cfg.fresh_s


def drop_xy(s: ZoneSight, surveyed_xy: Xy, now: float,
            cfg: ZoneSightConfig = ZoneSightConfig()) -> Xy | None:
    """Where the zone's centre is in the estimate frame now, or None without a fresh fix (the
    caller then aims at the surveyed centre)."""
    if not fresh(s, now, cfg):
        return None
    return (surveyed_xy[0] + s.offset[0], surveyed_xy[1] + s.offset[1])


def box(s: ZoneSight, surveyed_box: tuple[float, float, float, float], now: float,
        cfg: ZoneSightConfig = ZoneSightConfig()) -> tuple[float, float, float, float]:
    """The zone's box (x0, y0, x1, y1) where the camera puts it (surveyed without a fresh fix):
    discs seen inside it are delivered ones."""
    if not fresh(s, now, cfg):
        return surveyed_box
    de, dn = s.offset
    x0, y0, x1, y1 = surveyed_box
    return (x0 + de, y0 + dn, x1 + de, y1 + dn)
