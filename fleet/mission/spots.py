"""Who collects which handed-on disc: one assignment that every drone computes alike; pure.

A spot lane (a disc seen and left for later, :mod:`fleet.mission.discs`) is owned by one drone
at a time, and only its owner gives it away (:mod:`fleet.mission.claims`).  *Which* drone should
fly it is decided here, from what every drone's ``Progress`` says (its lanes, spots, position
and ``busy_s``), the way the records' lanes are split (:mod:`fleet.mission.gone`): every drone
that knows the same computes the same answer, and a drone with nothing left claims from their
owners the spots the assignment gives it, all of one owner in one claim.  Before, an idle drone
claimed the spot nearest to it, one claim at a time, and a drone flying its last spot far away
kept the fleet waiting (docs/mission.md, "Where scan-first beats the paper").

:func:`assign`: the spots farthest from the drop zone first (ties: lower spot id), each to the
drone that would deliver it soonest (ties: lower uav): when it is free of its own lanes and of
the spot it is flying (never claimable), plus the flight there and to the zone, plus
``spot_cost_s`` for the pick and the drop; that drone is then free at the zone.  The same greedy
rule as ``scan-first``'s central assignment, here computed by each drone from shared data, then
improved by single moves and swaps (:func:`improve`) against :func:`finish_s`, which flies each
drone's spots in the order :func:`plan` gives them: the one with the least :func:`first_cost`
first, the rest round trips from the zone.  An idle drone claims first from the owner of the
spot it flies first.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import msgspec

from fleet.wire.work import SPOT_BASE, Progress, Xy


def free_at(pos: Xy, lanes_left_m: float, lane_end: Xy | None, busy_s: float,
            flying_spot: Xy | None, drop_xy: Xy, speed_m_s: float,
            spot_cost_s: float) -> tuple[float, Xy]:
    """(seconds from now, where) a drone is free for spots: after ``busy_s`` off its lanes, its
    lanes (``lanes_left_m`` long, the last ending at ``lane_end``), then the spot it is flying
    (committed: never claimable) delivered at the drop zone."""
    t = busy_s + lanes_left_m / speed_m_s
    at = lane_end if lane_end is not None else pos
    if flying_spot is not None:
        t += (math.dist(at, flying_spot) + math.dist(flying_spot, drop_xy)) / speed_m_s + spot_cost_s
        at = drop_xy
    return t, at


def assign(spots: Mapping[int, Xy], free: Mapping[int, tuple[float, Xy]], drop_xy: Xy,
           speed_m_s: float, spot_cost_s: float) -> dict[int, int]:
    """Spot id -> the drone that collects it.  ``free[uav]`` is :func:`free_at`'s answer for each
    drone that may collect spots.  :func:`greedy`, then :func:`improve`.  Deterministic in its
    inputs (no order of the mappings matters)."""
    return improve(greedy(spots, free, drop_xy, speed_m_s, spot_cost_s), spots, free, drop_xy,
                   speed_m_s, spot_cost_s)


def greedy(spots: Mapping[int, Xy], free: Mapping[int, tuple[float, Xy]], drop_xy: Xy,
           speed_m_s: float, spot_cost_s: float) -> dict[int, int]:
    """The farthest spot first, each to the drone that would deliver it soonest."""
    if not free:
        return {}
    load = {u: free[u] for u in sorted(free)}
    out: dict[int, int] = {}
    order: Sequence[int] = sorted(spots, key=lambda s: (-math.dist(spots[s], drop_xy), s))
    for sid in order:
        xy = spots[sid]

        def done_s(u: int) -> float:
            t, at = load[u]
            return t + (math.dist(at, xy) + math.dist(xy, drop_xy)) / speed_m_s + spot_cost_s

        best = min(load, key=lambda u: (round(done_s(u), 6), u))
        out[sid] = best
        load[best] = (done_s(best), drop_xy)
    return out


IMPROVE_ROUNDS = 50  # passes of the local search (each one move or swap); ends sooner when none helps
IMPROVE_MAX = 240  # spots x drones above which the greedy answer stands (a big fleet's tick: each
# pass scores every move and swap, and every drone calls this on its ticks while idle)


def finish_s(sids, spots: Mapping[int, Xy], free_uav: tuple[float, Xy], drop_xy: Xy,
             speed_m_s: float, spot_cost_s: float) -> float:
    """When a drone free at ``free_uav`` (seconds, where) has delivered the spots ``sids``: the
    best first (:func:`first_cost`), the rest round trips from the zone."""
    t, at = free_uav
    if not sids:
        return t
    trips = sum(2.0 * math.dist(spots[s], drop_xy) for s in sids)
    first = min(first_cost(at, spots[s], drop_xy) for s in sids)
    return t + (trips + first) / speed_m_s + spot_cost_s * len(sids)


def makespan(out: Mapping[int, int], spots: Mapping[int, Xy], free: Mapping[int, tuple[float, Xy]],
             drop_xy: Xy, speed_m_s: float, spot_cost_s: float) -> tuple[float, float]:
    """(the last drone's finish, the sum of the finishes) of the assignment ``out``."""
    f = [finish_s([s for s in sorted(out) if out[s] == u], spots, free[u], drop_xy, speed_m_s,
                  spot_cost_s) for u in sorted(free)]
    return round(max(f), 6), round(sum(f), 6)


def improve(out: dict[int, int], spots: Mapping[int, Xy], free: Mapping[int, tuple[float, Xy]],
            drop_xy: Xy, speed_m_s: float, spot_cost_s: float) -> dict[int, int]:
    """The greedy answer of :func:`assign` improved by moving one spot to another drone or
    swapping two, while that lowers (the last drone's finish, the sum of the finishes), the
    same local search as the oracle's (:mod:`fleet.mission.oracle`).  Deterministic: the
    moves are tried in id order and the first that helps is taken.  The greedy rule alone
    sent a drone from one side of the field to a spot on the other while a drone there took one
    on this side (docs/mission.md)."""
    uavs = sorted(free)
    out = dict(out)
    if not out or len(out) * len(uavs) > IMPROVE_MAX:
        return out

    def score(o: dict[int, int]) -> tuple[float, float]:
        return makespan(o, spots, free, drop_xy, speed_m_s, spot_cost_s)

    def neighbours(o: dict[int, int]):
        """Every single move, then every swap of two spots held by different drones."""
        for s in sids:
            yield from ({**o, s: u} for u in uavs if u != o[s])
        for i, s in enumerate(sids):
            yield from ({**o, s: o[t], t: o[s]} for t in sids[i + 1:] if o[s] != o[t])

    best = score(out)
    sids = sorted(out)
    for _ in range(IMPROVE_ROUNDS):
        found = next(((sc, c) for c in neighbours(out) if (sc := score(c)) < best), None)
        if found is None:
            break
        best, out = found
    return out


def first_cost(at: Xy, xy: Xy, drop_xy: Xy) -> float:
    """What collecting the spot at ``xy`` first, from ``at``, adds over leaving it for a round
    trip from the zone: the way there and on to the zone, less the round trip it saves.  The
    spot with the least goes first; after it every spot is a round trip from the zone, in any
    order.  Before, the spot nearest ``at`` went first, which from the far end of a drone's
    lanes could be a disc near the zone while the far one was left for the round trip."""
    return math.dist(at, xy) + math.dist(xy, drop_xy) - 2.0 * math.dist(xy, drop_xy)


def open_from(lanes: Sequence[int], carrying: bool) -> int:
    """Where a drone's open spots begin in its list: after the first, which it is flying, but a
    drone carrying a disc to the zone flies none yet, so a spot first in its list is open too."""
    return 0 if carrying and lanes and lanes[0] >= SPOT_BASE else 1


def free_of(v: Progress, lane_ends: Mapping[int, tuple[Xy, Xy]], drop_xy: Xy, speed_m_s: float,
            spot_cost_s: float) -> tuple[float, Xy]:
    """:func:`free_at` for the drone whose last ``Progress`` is ``v`` (its plan lanes, then its
    spots; a spot first in its list is the one it is flying)."""
    plan = [ln for ln in v.lanes if ln < SPOT_BASE and ln in lane_ends]
    flying = lane_ends[v.lanes[0]][0] if open_from(v.lanes, v.carrying) == 1 and v.lanes \
        and v.lanes[0] >= SPOT_BASE and v.lanes[0] in lane_ends else None
    length = sum(math.dist(*lane_ends[ln]) for ln in plan)
    end = lane_ends[plan[-1]][1] if plan else (drop_xy if v.carrying else None)
    return free_at((v.x_m, v.y_m), length, end, v.busy_s, flying, drop_xy, speed_m_s, spot_cost_s)


def plan(me: Progress, peers: Sequence[Progress], lane_ends: Mapping[int, tuple[Xy, Xy]],
         drop_xy: Xy, speed_m_s: float, spot_cost_s: float, first_open: bool = False
         ) -> tuple[tuple[int, tuple[int, ...]] | None, tuple[int, ...]]:
    """One drone's part of the common assignment: (claim, order).  ``claim`` is (owner, spot
    lanes) of the peers' open spots :func:`assign` gives ``me``, all from the owner holding most
    of them (ties: lower uav), nearest first, or None.  ``order`` is my own open spots, the ones
    given to me first (nearest first), then the ones given to peers (left for them to claim).
    Open: a spot past the first of a list (the first is being flown), or my first too when
    ``first_open`` (my last plan lane just ended: I am not flying it yet)."""
    holder = {sid: v.uav for v in peers for sid in v.lanes[open_from(v.lanes, v.carrying):]
              if sid >= SPOT_BASE and sid in lane_ends}
    k = 0 if first_open else 1
    own = [sid for sid in me.lanes[k:] if sid >= SPOT_BASE and sid in lane_ends]
    holder.update(dict.fromkeys(own, me.uav))
    if not holder:
        return None, ()
    where = {sid: lane_ends[sid][0] for sid in holder}
    free = {v.uav: free_of(v, lane_ends, drop_xy, speed_m_s, spot_cost_s) for v in peers}
    rest = tuple(ln for ln in me.lanes if ln not in own)
    free[me.uav] = free_of(msgspec.structs.replace(me, lanes=rest), lane_ends, drop_xy, speed_m_s,
                           spot_cost_s)
    at = free[me.uav][1]
    to = assign(where, free, drop_xy, speed_m_s, spot_cost_s)
    got = [sid for sid, u in to.items() if u == me.uav and holder[sid] != me.uav]
    order = tuple(sorted(own, key=lambda s: (to[s] != me.uav, first_cost(at, where[s], drop_xy), s)))
    if not got:
        return None, order
    first = min(got, key=lambda s: (first_cost(at, where[s], drop_xy), s))  # the one I fly first
    victim = holder[first]
    take = sorted((s for s in got if holder[s] == victim),
                  key=lambda s: (first_cost(at, where[s], drop_xy), s))
    return (victim, tuple(take)), order
