"""Where the mission FSM flies: its set-points, its arrival tests, and the drop zone and the
waiting spot where the camera last saw them (the estimate's bias moves them).  Pure."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import msgspec

from fleet.mission import route
from fleet.mission.commands import GotoEnu, Inputs, Xy

if TYPE_CHECKING:
    from fleet.mission.fsm import MissionConfig


def at(inp: Inputs, xy: Xy, z: float, cfg: MissionConfig) -> bool:
    return (math.hypot(inp.pos[0] - xy[0], inp.pos[1] - xy[1]) <= cfg.arrive_tol_m
            and abs(inp.pos[2] - z) <= cfg.alt_tol_m)


def passed(inp: Inputs, lane, cfg: MissionConfig) -> bool:
    """Beyond the lane's end along it, near its line and at height: flown, even if not within
    ``arrive_tol_m`` of the end (a collinear join aims through the end; in wind and with the
    estimate's drift the drone can pass it a metre aside, then turned back, aimed through again,
    and hovered there: a demo's drone did so for seven minutes)."""
    (x0, y0), (x1, y1) = lane.start, lane.end
    length = math.hypot(x1 - x0, y1 - y0)
    if length < 1e-6 or abs(inp.pos[2] - cfg.search_alt_m) > cfg.alt_tol_m:
        return False
    ux, uy = (x1 - x0) / length, (y1 - y0) / length
    dx, dy = inp.pos[0] - x0, inp.pos[1] - y0
    return dx * ux + dy * uy >= length and abs(dx * uy - dy * ux) <= cfg.lookahead_m


def ring(lane, cfg: MissionConfig) -> tuple[Xy, ...]:
    """The square a spot's look goes on to when its dwell over the point saw nothing: corners
    ``spot_ring_m`` out (north-east first, anticlockwise), inside the field, none in or by the
    drop zone.  The point is where the finder's estimate put the disc, and two drones'
    estimates differ by up to 2 m or more; from the top layer (4.6 m) the detector finds a disc
    0.5 m off the image centre in 79 % of frames, 2 m off in 13 % (docs/mission.md).  It is
    flown at the drone's own layer: coming down for a look put a drone in a lower one's layer."""
    r, (x, y) = cfg.spot_ring_m, lane.end
    out = []
    for dx, dy in ((r, r), (-r, r), (-r, -r), (r, -r)):
        c = (x + dx, y + dy)
        if cfg.fence is not None:
            f = cfg.fence
            c = (min(max(c[0], f[0]), f[2]), min(max(c[1], f[1]), f[3]))
        k = cfg.keep_out
        if k is not None and k[0] - 1.0 <= c[0] <= k[2] + 1.0 and k[1] - 1.0 <= c[1] <= k[3] + 1.0:
            continue
        out.append(c)
    return tuple(out)


def goto(xy: Xy, z: float, cfg: MissionConfig) -> GotoEnu:
    return GotoEnu(xy[0], xy[1], z, cfg.speed_m_s)


def seen_shift(inp: Inputs, cfg: MissionConfig) -> Xy:
    """The drop zone as the camera last saw it (``Inputs.drop_xy``, fresh fixes only) minus as
    planned, in the estimate's frame; (0, 0) without a fix."""
    if inp.drop_xy is None:
        return (0.0, 0.0)
    return (inp.drop_xy[0] - cfg.drop_xy[0], inp.drop_xy[1] - cfg.drop_xy[1])


def keep_out(inp: Inputs, cfg: MissionConfig):
    """The drop zone's box where the camera last put it, else where the plan has it: the
    estimate's bias (a metre or more) would otherwise let a drone that rounds the zone 0.3 m off
    in its estimate cut a corner of the real one (a drone just back from its drop was 0.35 s in
    the zone while the next one dropped)."""
    box = cfg.keep_out
    if box is None:
        return None
    de, dn = seen_shift(inp, cfg)
    return (box[0] + de, box[1] + dn, box[2] + de, box[3] + dn)


def wait_at(inp: Inputs, cfg: MissionConfig) -> Xy:
    """The waiting spot, 2 m off the zone's edge, moved with the zone as seen: a lease is
    released there, so it must be outside the real zone whatever the estimate's bias."""
    de, dn = seen_shift(inp, cfg)
    return (cfg.wait_xy[0] + de, cfg.wait_xy[1] + dn)


def reach(inp: Inputs, xy: Xy, cfg: MissionConfig, clear_m: float = 0.35) -> Xy:
    """A search or transit target, moved just out of the drop zone as the camera last saw it
    (fresh fixes only) when it falls in it or within ``clear_m`` of it: the plan's lanes pass
    0.3 m from the surveyed zone, and flown on an estimate a metre off they can lead into the
    real one (a drone in its lanes clipped the zone's corner while another dropped).  The
    nearest side the field leaves room past; unchanged without a fix or such a side."""
    box = keep_out(inp, cfg)
    if box is None or inp.drop_xy is None:
        return xy
    x0, y0, x1, y1 = box[0] - clear_m, box[1] - clear_m, box[2] + clear_m, box[3] + clear_m
    if not (x0 < xy[0] < x1 and y0 < xy[1] < y1):
        return xy
    f = cfg.fence
    sides = sorted([(xy[0] - x0, (x0, xy[1])), (x1 - xy[0], (x1, xy[1])),
                    (xy[1] - y0, (xy[0], y0)), (y1 - xy[1], (xy[0], y1))])
    for _d, c in sides:
        if f is None or (f[0] <= c[0] <= f[2] and f[1] <= c[1] <= f[3]):
            return c
    return xy


def arrived(inp: Inputs, xy: Xy, cfg: MissionConfig) -> bool:
    """At a search or transit target at the drone's layer, as :func:`transit` flies it."""
    return at(inp, reach(inp, xy, cfg), cfg.search_alt_m, cfg)


CLIMB_FIRST_M = 0.4  # half the layers' spacing: below its altitude by more, a drone climbs first


def transit(inp: Inputs, xy: Xy, z: float, cfg: MissionConfig) -> GotoEnu:
    """A set-point towards ``xy`` that goes around the drop zone (everywhere but in ``drop``).
    A drone well below ``z`` (after a pick) climbs where it is first: on a diagonal to a far
    spot the climb spread over 18 m, through the lower layers, and the demo had a drone climb
    through another's layer 0.36 m from it."""
    if inp.pos[2] < z - CLIMB_FIRST_M:
        return GotoEnu(inp.pos[0], inp.pos[1], z, cfg.speed_m_s)
    xy = reach(inp, xy, cfg)
    box = keep_out(inp, cfg)
    if box is not None:
        xy = route.via((inp.pos[0], inp.pos[1]), xy, box, fence=cfg.fence)
    return GotoEnu(xy[0], xy[1], z, cfg.speed_m_s)


def drop_at(inp: Inputs, cfg: MissionConfig) -> Xy:
    """The zone's centre as seen, else as planned."""
    return inp.drop_xy if inp.drop_xy is not None else cfg.drop_xy


OVER_M = 0.6  # a pick from a higher layer comes down once this near above its disc


def over_first(cmd: GotoEnu, inp: Inputs, cfg: MissionConfig) -> GotoEnu:
    """A pick's set-point, flown above the picking's top (a higher layer) at the drone's own
    altitude until it is over the disc, so that its descent is vertical: coming down on the way
    put two drones 0.23 m apart at 3 m, both going for one disc (the view had not yet told the
    later one that the other was picking it)."""
    top = cfg.pick.top_alt_m + cfg.alt_tol_m
    if inp.pos[2] <= top or math.hypot(inp.pos[0] - cmd.x_m, inp.pos[1] - cmd.y_m) <= OVER_M:
        return cmd
    return msgspec.structs.replace(cmd, z_m=max(cmd.z_m, min(inp.pos[2], cfg.search_alt_m)))
