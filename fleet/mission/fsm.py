"""The mission state machine of one drone: ``step(state, inputs, now) -> (state, commands)``.

The paper's states (take off and go to start, object search, object picking, go to drop, waiting
to drop, drop, go home and land) plus what reliability needs: ``hold`` (operator command or loss
of OFFBOARD; ``resume`` goes back), ``go_home`` on low battery or operator command, ``aborted``
(land where it is; ``land`` lands there too, but ends ``done``), ``return`` (back to where the object was found after a drop or a failed pick)
and ``await_work`` (area done, but the sharing protocol or the strategy may still hand out work).
A drone goes home when its area and the fleet's shared work are done, or, searching and empty-
handed, as soon as ``fleet_done`` says the fleet delivered every disc the operator expects.

The drop aims at the zone's centre as the camera sees it (``Inputs.drop_xy``, in the estimate's
frame: :mod:`fleet.mission.zone_sight`) when the worker has a fresh fix of it, else at the
plan's ``drop_xy``: the estimate's bias would put the drop that far off.
The drop zone is entered only with a lease granted with at least ``enter_margin_s`` left; inside,
the lease is renewed below ``renew_below_s`` and the zone is left at once when less than
``exit_margin_s`` is left or the lease is lost.  Pure: no clock, no I/O.
"""

from __future__ import annotations

import math

import msgspec

from fleet.mission import aim, picking
from fleet.mission.commands import (Command, Delivered, Grip, HandOver, Inputs, Land, LaneDone, Picked,
                                    Release, ReleaseLease, RenewLease, RequestLease, Sighting,
                                    StateChanged, GotoEnu, Xy)
from fleet.mission.coverage import Lane

AIRBORNE = {"takeoff", "go_to_start", "search", "picking", "go_to_drop", "waiting", "drop",
            "return", "await_work", "go_home"}


class MissionConfig(msgspec.Struct, frozen=True):
    wait_xy: Xy
    drop_xy: Xy
    home_xy: Xy
    search_alt_m: float = 3.0
    release_alt_m: float = 2.0
    speed_m_s: float = 2.0
    arrive_tol_m: float = 0.5
    lookahead_m: float = 2.0
    alt_tol_m: float = 0.3
    battery_low_frac: float = 0.2
    enter_margin_s: float = 15.0
    renew_below_s: float = 10.0
    exit_margin_s: float = 3.0
    lease_retry_s: float = 2.0
    release_confirm_s: float = 0.5
    release_retry_s: float = 2.0
    release_timeout_s: float = 6.0
    # Without a fresh sight of the zone the drop stays at search altitude over the surveyed
    # centre for this long, looking, before it comes down and releases there: it came straight
    # down on the surveyed centre from a waiting spot whose view of the zone was stale, its
    # estimate 1.6 m off, released 2.08 m west of the centre while still closing at 1 m/s,
    # and the disc lay 8 cm outside the 4 x 4 m zone (bench/mission_sim.py seed 9, session 14).
    drop_look_s: float = 3.0
    release_speed_m_s: float = 0.5  # ... and releases only this slow (horizontal)
    skip_radius_m: float = 1.0
    # a disc picked this close to a spot lane's point ends that lane: the point is where the
    # finder's estimate put the disc, a minute or more ago, and two drones' estimates drift
    # apart by a metre or more (the full stack's GPS: est_err_m 1.2 m); at 1.0 m a courier
    # flew back to where it picked, then on to the stale point, before its next work
    spot_radius_m: float = 2.5
    spot_ring_m: float = 1.5  # a spot's look: then a square this far out around the point (0: none)
    keep_out: tuple[float, float, float, float] | None = None  # the drop zone's box (x0, y0, x1, y1)
    fence: tuple[float, float, float, float] | None = None  # the field's bounding box
    pick: picking.PickConfig = picking.PickConfig()


class MissionState(msgspec.Struct, frozen=True):
    mode: str = "takeoff"
    lanes: tuple[Lane, ...] = ()
    lane_phase: int = 0  # 0: to the lane's start, 1: along it, 2: dwelling at its end, 3+: a spot's ring
    pick_on_sight: bool = True
    since_s: float = 0.0
    anchor: tuple[float, float, float] | None = None  # takeoff / hold / await position
    resume_xy: Xy | None = None
    pick: picking.PickState | None = None
    held: str | None = None
    skip: tuple[Xy, ...] = ()  # objects given up after failed picks
    handed: tuple[Xy, ...] = ()  # objects handed over (left for a spot search)
    drop_phase: str = "enter"  # enter | look | release | exit
    drop_result: str = ""  # delivered | lease | gripper
    lease_sent_s: float = -1e9
    release_sent_s: float = -1e9
    has_lease: bool = False
    carrying: bool = False
    home_after: bool = False
    delivered: int = 0
    reason: str = ""


def initial(lanes: tuple[Lane, ...], pick_on_sight: bool = True) -> MissionState:
    return MissionState(lanes=lanes, pick_on_sight=pick_on_sight)


def _to(s: MissionState, mode: str, reason: str, now: float, out: list[Command], **kw) -> MissionState:
    out.append(StateChanged(s.mode, mode, reason))
    return msgspec.structs.replace(s, mode=mode, since_s=now, reason=reason, **kw)


def step(s: MissionState, inp: Inputs, now: float, cfg: MissionConfig) -> tuple[MissionState, list[Command]]:
    out: list[Command] = []
    if s.mode == "takeoff" and s.anchor is None:
        s = msgspec.structs.replace(s, anchor=inp.pos, since_s=now)
    if inp.work is not None and s.mode not in ("go_home", "land", "done", "aborted"):
        s = _take_work(s, inp)
    op = inp.operator
    if op == "abort" and s.mode not in ("done", "aborted"):
        if s.has_lease:
            out.append(ReleaseLease())
        s = _to(s, "aborted", "operator abort", now, out, has_lease=False)
    if op == "land" and s.mode in AIRBORNE | {"hold"} and not s.has_lease:
        if s.mode == "waiting" or s.held == "waiting":
            out.append(ReleaseLease())  # withdraw the request
        s = _to(s, "land", "operator land", now, out, held=None)  # here (refused by the
    if s.mode in ("aborted", "land"):                              # worker with the lease)
        return _landing(s, inp, now, out)
    if s.mode == "done":
        return s, out
    if s.mode == "hold":
        return _hold(s, inp, now, cfg, out)
    if not inp.offboard or op == "hold":
        why = "offboard lost" if not inp.offboard else "operator hold"
        s = _to(s, "hold", why, now, out, held=s.mode, anchor=inp.pos)
        return _hold(s, inp, now, cfg, out)
    low = inp.battery_frac < cfg.battery_low_frac
    if (low or op == "go_home") and s.mode != "go_home":
        why = "battery low" if low else "operator go home"
        if s.mode == "drop" or s.has_lease:
            s = msgspec.structs.replace(s, home_after=True, reason=why)
        else:
            if s.mode == "waiting":
                out.append(ReleaseLease())  # withdraw the request
            s = _to(s, "go_home", why, now, out)
    if inp.fleet_done and s.mode in _SEARCHING and not s.carrying:
        s = _to(s, "go_home", "the fleet delivered every disc expected", now, out)
    handler = _HANDLERS[s.mode]
    return handler(s, inp, now, cfg, out)


_SEARCHING = ("go_to_start", "search", "await_work", "return")


def _take_work(s: MissionState, inp: Inputs) -> MissionState:
    w = inp.work
    assert w is not None
    same = bool(s.lanes and w.lanes and s.lanes[0].id == w.lanes[0].id)
    return msgspec.structs.replace(s, lanes=w.lanes, pick_on_sight=w.pick_on_sight,
                                   lane_phase=s.lane_phase if same else 0)


def _landing(s, inp, now, out):
    if s.mode == "land" and inp.landed:
        return _to(s, "done", "landed", now, out), out
    out.append(Land())
    return s, out


def _hold(s, inp, now, cfg, out):
    if s.has_lease and inp.lease.state == "granted" and inp.lease.remaining_s < cfg.renew_below_s \
            and now - s.lease_sent_s >= cfg.lease_retry_s:
        out.append(RenewLease())
        s = msgspec.structs.replace(s, lease_sent_s=now)
    if inp.operator == "go_home" and inp.offboard and not s.has_lease:
        return _to(s, "go_home", "operator go home", now, out, held=None), out
    if inp.operator == "resume" and inp.offboard and s.held is not None:
        s = _to(s, s.held, "resume", now, out, held=None)
        return _HANDLERS[s.mode](s, inp, now, cfg, out)
    if inp.offboard and s.anchor is not None:
        out.append(GotoEnu(s.anchor[0], s.anchor[1], s.anchor[2], cfg.speed_m_s))
    return s, out


def _takeoff(s, inp, now, cfg, out):
    ax, ay, _ = s.anchor
    if inp.pos[2] >= cfg.search_alt_m - cfg.alt_tol_m:
        return _to(s, "go_to_start", "at search altitude", now, out), out + [Grip()]
    out.append(GotoEnu(ax, ay, cfg.search_alt_m, cfg.speed_m_s))
    return s, out


def _go_to_start(s, inp, now, cfg, out):
    if not s.lanes:
        return _search(s, inp, now, cfg, out)
    target = s.lanes[0].start
    if aim.arrived(inp, target, cfg):
        s = _to(s, "search", "at start", now, out, lane_phase=1)
        return _search(s, inp, now, cfg, out)
    out.append(aim.transit(inp, target, cfg.search_alt_m, cfg))
    return s, out


def _skipped(s: MissionState, xy: Xy, cfg: MissionConfig) -> bool:
    return any(math.dist(xy, k) <= cfg.skip_radius_m for k in s.skip)


def leaves(s: MissionState, xy: Xy, cfg: MissionConfig) -> bool:
    """Would the search leave an object seen at ``xy`` alone: given up after failed picks, or
    handed on (unless this drone is on a spot, as a courier)?  Perception passes over such an
    object to the next in the frame: a disc handed on, nearer the image centre all along, hid
    a disc 2.3 m from it for a whole pass, and nobody came back for that one
    (``bench/mission_sim.py`` seed 4, session 14)."""
    if _skipped(s, xy, cfg):
        return True
    on_spot = bool(s.lanes) and s.lanes[0].dwell_s > 0
    return not on_spot and any(math.dist(xy, k) <= cfg.skip_radius_m for k in s.handed)


def _spot_later(s: MissionState, xy: Xy, cfg: MissionConfig) -> bool:
    """Is ``xy`` the disc of a spot further down my lanes (say, adopted from a lost finder)?"""
    return any(ln.dwell_s > 0 and math.dist(xy, ln.start) <= cfg.skip_radius_m for ln in s.lanes[1:])


def _search(s, inp, now, cfg, out):
    obj = inp.object_xy if inp.seen else None
    if obj is not None and not _skipped(s, obj, cfg):
        on_spot = bool(s.lanes) and s.lanes[0].dwell_s > 0  # a courier picks what it came for
        handed = any(math.dist(obj, k) <= cfg.skip_radius_m for k in s.handed)
        if not handed or on_spot:
            out.append(Sighting(obj[0], obj[1]))
        if s.pick_on_sight and s.mode == "search" and inp.delegate and not on_spot and not handed:
            if not _spot_later(s, obj, cfg):  # else that spot is this disc: one spot, one courier
                out.append(HandOver(obj[0], obj[1]))
            s = msgspec.structs.replace(s, handed=s.handed + (obj,))
        elif s.pick_on_sight and s.mode == "search" and (on_spot or not handed):
            pk = picking.start(obj, inp.pos, cfg.pick, inp.fix_s)
            out.append(Grip())  # ready the magnet again: the last drop fired the release
            s = _to(s, "picking", "object seen", now, out, pick=pk, resume_xy=(inp.pos[0], inp.pos[1]))
            return _picking(s, inp, now, cfg, out)
    while s.lanes:
        lane = s.lanes[0]
        if s.lane_phase == 0:
            if aim.arrived(inp, lane.start, cfg):
                s = msgspec.structs.replace(s, lane_phase=1)
                continue
            out.append(aim.transit(inp, lane.start, cfg.search_alt_m, cfg))
            return s, out
        if s.lane_phase == 1:
            if aim.arrived(inp, lane.end, cfg) or lane.dwell_s == 0 and aim.passed(inp, lane, cfg):
                s = msgspec.structs.replace(s, lane_phase=2, since_s=now)
                continue
            to = lane.end
            if lane.dwell_s == 0 and len(s.lanes) > 1 and math.dist(s.lanes[1].start, lane.end) < 1e-3 \
                    and math.dist((inp.pos[0], inp.pos[1]), lane.end) < cfg.lookahead_m:
                to = s.lanes[1].end  # a collinear join: fly straight through it
            out.append(aim.transit(inp, to, cfg.search_alt_m, cfg))
            return s, out
        if s.lane_phase == 2 and now - s.since_s < lane.dwell_s:
            out.append(aim.goto(lane.end, cfg.search_alt_m, cfg))
            return s, out
        corners = aim.ring(lane, cfg) if lane.dwell_s > 0 and cfg.spot_ring_m > 0 else ()
        k = s.lane_phase - 2  # 2: the dwell is over; 3 and on: corner k - 1 reached
        if k < len(corners):
            if aim.arrived(inp, corners[k], cfg):
                s = msgspec.structs.replace(s, lane_phase=s.lane_phase + 1)
                continue
            out.append(aim.transit(inp, corners[k], cfg.search_alt_m, cfg))
            return s, out
        out.append(LaneDone(lane.id))
        s = msgspec.structs.replace(s, lanes=s.lanes[1:], lane_phase=0)
    if inp.more_work_expected:
        return _to(s, "await_work", "area done, waiting for work", now, out, anchor=inp.pos), out
    return _to(s, "go_home", "area done", now, out), out


def _await_work(s, inp, now, cfg, out):
    if s.lanes:
        return _to(s, "go_to_start", "new work", now, out), out
    if not inp.more_work_expected:
        return _to(s, "go_home", "no more work", now, out), out
    out.append(aim.transit(inp, cfg.home_xy, cfg.search_alt_m, cfg))  # wait above home
    return s, out


def _picking(s, inp, now, cfg, out):
    if inp.pick_taken:  # a peer keeps the disc: back up to my layer now, not on down onto it
        # (the pick went on blind for 4.5 s, from 3.8 m down to 3.0 m, 0.28 m from the peer
        # that kept it: bench/mission_sim.py seed 7, session 14); not skipped: it may fail
        s = _to(s, "return", "the disc is a peer's", now, out)
        return _return(s, inp, now, cfg, out)
    frame = picking.Frame(now, inp.pos, inp.vel, inp.seen, inp.object_xy, inp.gripper_picked,
                          inp.fix_s)
    pk, cmd = picking.step(s.pick, frame, cfg.pick)
    s = msgspec.structs.replace(s, pick=pk)
    if pk.phase == "picked":
        out.append(Picked(pk.object_xy[0], pk.object_xy[1], pk.attempts + 1))
        if s.lanes and s.lanes[0].dwell_s > 0 and math.dist(s.lanes[0].start, pk.object_xy) < cfg.spot_radius_m:
            out.append(LaneDone(s.lanes[0].id))  # the spot search found what it was looking for
            s = msgspec.structs.replace(s, lanes=s.lanes[1:], lane_phase=0, resume_xy=None)
        s = _to(s, "go_to_drop", "picked", now, out, carrying=True)
        return _go_to_drop(s, inp, now, cfg, out)
    if pk.phase == "failed":
        s = _to(s, "return", f"pick failed after {pk.attempts} attempts", now, out,
                skip=s.skip + (pk.object_xy,))
        return _return(s, inp, now, cfg, out)
    out.append(aim.over_first(cmd, inp, cfg))
    return s, out


def _go_to_drop(s, inp, now, cfg, out):
    if aim.at(inp, aim.wait_at(inp, cfg), cfg.search_alt_m, cfg):
        out.append(RequestLease())
        return _to(s, "waiting", "at waiting spot", now, out, lease_sent_s=now), out
    out.append(aim.transit(inp, aim.wait_at(inp, cfg), cfg.search_alt_m, cfg))
    return s, out


def _waiting(s, inp, now, cfg, out):
    lease = inp.lease
    if lease.state == "granted" and lease.remaining_s >= cfg.enter_margin_s:
        s = _to(s, "drop", "lease granted", now, out, has_lease=True, drop_phase="enter")
        return _drop(s, inp, now, cfg, out)
    if now - s.lease_sent_s >= cfg.lease_retry_s:
        out.append(RenewLease() if lease.state == "granted" else RequestLease())
        s = msgspec.structs.replace(s, lease_sent_s=now)
    out.append(aim.goto(aim.wait_at(inp, cfg), cfg.search_alt_m, cfg))
    return s, out


def _drop(s, inp, now, cfg, out):
    lease = inp.lease
    if s.drop_phase != "exit":
        if lease.state != "granted" or lease.remaining_s < cfg.exit_margin_s:
            s = msgspec.structs.replace(s, drop_phase="exit", drop_result="lease")
        elif lease.remaining_s < cfg.renew_below_s and now - s.lease_sent_s >= cfg.lease_retry_s:
            out.append(RenewLease())
            s = msgspec.structs.replace(s, lease_sent_s=now)
    if s.drop_phase in ("enter", "look"):
        drop = aim.drop_at(inp, cfg)
        blind = s.drop_phase == "look" and now - s.since_s >= cfg.drop_look_s
        if inp.drop_xy is None and not blind:  # the zone not seen lately: look from above first
            if s.drop_phase == "enter" and aim.at(inp, drop, cfg.search_alt_m, cfg):
                s = msgspec.structs.replace(s, drop_phase="look", since_s=now)
            out.append(aim.goto(drop, cfg.search_alt_m, cfg))
            return s, out
        if aim.at(inp, drop, cfg.release_alt_m, cfg) \
                and math.hypot(inp.vel[0], inp.vel[1]) <= cfg.release_speed_m_s:
            out.append(Release())
            s = msgspec.structs.replace(s, drop_phase="release", since_s=now, release_sent_s=now)
        out.append(aim.goto(drop, cfg.release_alt_m, cfg))
        return s, out
    if s.drop_phase == "release":
        return _releasing(s, inp, now, cfg, out)
    if aim.at(inp, aim.wait_at(inp, cfg), cfg.search_alt_m, cfg):
        out.append(ReleaseLease())
        s = msgspec.structs.replace(s, has_lease=False)
        if s.home_after:
            return _to(s, "go_home", s.reason or "go home after drop", now, out, home_after=False), out
        if s.drop_result == "delivered":
            return _to(s, "return", "delivered", now, out), out
        if s.drop_result == "gripper":
            return _to(s, "go_home", "gripper did not release", now, out), out
        out.append(RequestLease())
        return _to(s, "waiting", "left the zone before the lease ran out", now, out, lease_sent_s=now), out
    out.append(aim.goto(aim.wait_at(inp, cfg), cfg.search_alt_m, cfg))
    return s, out


def _releasing(s, inp, now, cfg, out):
    if not inp.gripper_picked:
        if now - s.since_s >= cfg.release_confirm_s and s.carrying:
            out.append(Delivered())
            s = msgspec.structs.replace(s, drop_phase="exit", drop_result="delivered", carrying=False,
                                        delivered=s.delivered + 1)
            out.append(aim.goto(aim.wait_at(inp, cfg), cfg.search_alt_m, cfg))
            return s, out
    else:
        if now - s.since_s >= cfg.release_timeout_s:
            s = msgspec.structs.replace(s, drop_phase="exit", drop_result="gripper")
        elif now - s.release_sent_s >= cfg.release_retry_s:
            out.append(Release())
            s = msgspec.structs.replace(s, release_sent_s=now)
    out.append(aim.goto(aim.drop_at(inp, cfg), cfg.release_alt_m, cfg))
    return s, out


def _return(s, inp, now, cfg, out):
    xy = s.resume_xy or (inp.pos[0], inp.pos[1])
    if aim.arrived(inp, xy, cfg):
        return _to(s, "search", "back where the object was", now, out, pick=None), out
    out.append(aim.transit(inp, xy, cfg.search_alt_m, cfg))
    return s, out


def _go_home(s, inp, now, cfg, out):
    if aim.at(inp, cfg.home_xy, cfg.search_alt_m, cfg):
        out.append(Land())
        return _to(s, "land", "at home", now, out), out
    out.append(aim.transit(inp, cfg.home_xy, cfg.search_alt_m, cfg))
    return s, out


_HANDLERS = {
    "takeoff": _takeoff, "go_to_start": _go_to_start, "search": _search, "picking": _picking,
    "go_to_drop": _go_to_drop, "waiting": _waiting, "drop": _drop, "return": _return,
    "await_work": _await_work, "go_home": _go_home,
}
