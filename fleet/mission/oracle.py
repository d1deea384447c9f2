"""The oracle: every disc's position known at the start, assigned and ordered as well as we can.

A lower bound for the strategies that must search (no scan at all, no detour to find anything).
The heuristic: a drone's work is a chain of round trips, home (its first) or waiting spot ->
disc -> waiting spot, then home; each disc costs its flight plus ``pick_s`` and the zone costs
``drop_s`` per disc, one drone at a time.  :func:`makespan` schedules the drops first come first
served (the lease) and returns when the last drone is home; :func:`assign` minimises it over
assignments, exhaustively when there are at most ``exhaustive_max`` of them (3 drones and 6
discs: 729), else greedily (each disc, farthest from the zone first, to the drone whose makespan
grows least) improved by single moves and pairwise swaps until neither helps.  The order on one
drone: round trips through the zone make every order cost the same but the first (from home) and
the last (to home), so the disc that saves most from home goes first and the rest follow nearest
first.  Pure and deterministic (ties by uav id, then disc index).

The simulator flies the result with the real FSMs and lease (:mod:`fleet.fastsim.strategy`,
strategy ``oracle``): the bound is measured, not estimated.
"""

from __future__ import annotations

import itertools
import math
from typing import Sequence

from fleet.mission.plan import Plan

Xy = tuple[float, float]
PICK_S = 20.0  # a first-attempt pick in the fast simulator (descend, grip, confirm, climb)
DROP_S = 10.0  # into the zone, down to the release height, release, out to the waiting spot


def order(home: Xy, wait: Xy, discs: Sequence[Xy]) -> list[Xy]:
    """The flying order of one drone's discs (see the module docstring)."""
    if not discs:
        return []
    rest = sorted(discs, key=lambda d: (math.dist(wait, d), d))
    first = min(rest, key=lambda d: (math.dist(home, d) - math.dist(wait, d), d))
    rest.remove(first)
    return [first] + rest


def trips(home: Xy, wait: Xy, discs: Sequence[Xy], speed_m_s: float, pick_s: float
          ) -> list[float]:
    """Times (from the start) at which the drone reaches its waiting spot with each disc."""
    t, at, out = 0.0, home, []
    for d in discs:
        t += (math.dist(at, d) + math.dist(d, wait)) / speed_m_s + pick_s
        at = wait
        out.append(t)
    return out


def makespan(plan: Plan, assignment: dict[int, list[Xy]], pick_s: float = PICK_S,
             drop_s: float = DROP_S) -> float:
    """When the last drone is home, with drops served one at a time in arrival order."""
    speed = plan.field.mission.speed_m_s
    arrivals: list[tuple[float, int, int]] = []
    for u in plan.uavs:
        ds = assignment.get(u.uav, [])
        for k, t in enumerate(trips(u.home_xy, u.wait_xy, ds, speed, pick_s)):
            arrivals.append((t, u.uav, k))
    arrivals.sort()
    delay = {u.uav: 0.0 for u in plan.uavs}  # a drone's waits so far push its later trips
    free = 0.0
    for t, uav, _k in arrivals:
        start = max(t + delay[uav], free)
        delay[uav] += start - (t + delay[uav])
        free = start + drop_s
    end = 0.0
    for u in plan.uavs:
        ds = assignment.get(u.uav, [])
        if not ds:
            continue
        last = trips(u.home_xy, u.wait_xy, ds, speed, pick_s)[-1]
        end = max(end, last + delay[u.uav] + drop_s + math.dist(u.wait_xy, u.home_xy) / speed)
    return end


def _plan_of(plan: Plan, groups: dict[int, list[Xy]]) -> dict[int, list[Xy]]:
    return {u.uav: order(u.home_xy, u.wait_xy, groups.get(u.uav, [])) for u in plan.uavs}



def _cost(plan: Plan, groups: dict[int, list[Xy]], pick_s: float, drop_s: float) -> tuple:
    a = _plan_of(plan, groups)
    return (round(makespan(plan, a, pick_s, drop_s), 6), round(sum(
        trips(u.home_xy, u.wait_xy, a[u.uav], 1.0, 0.0)[-1] for u in plan.uavs if a[u.uav]), 6))


def assign(plan: Plan, discs: Sequence[Xy], pick_s: float = PICK_S, drop_s: float = DROP_S,
           exhaustive_max: int = 5000, without: int | None = None) -> dict[int, list[Xy]]:
    """uav -> its discs in flying order (see the module docstring); ``without``: a drone the
    oracle knows will be lost, given nothing."""
    ids = [u.uav for u in plan.uavs if u.uav != without]
    discs = list(discs)
    if not discs or not ids:
        return {u: [] for u in ids}
    if len(ids) ** len(discs) <= exhaustive_max:
        best = None
        for combo in itertools.product(ids, repeat=len(discs)):
            groups = {u: [d for d, c in zip(discs, combo) if c == u] for u in ids}
            cost = _cost(plan, groups, pick_s, drop_s)
            if best is None or cost < best[0]:
                best = (cost, groups)
        return _plan_of(plan, best[1])
    drop = plan.drop_xy
    groups: dict[int, list[Xy]] = {u: [] for u in ids}
    for d in sorted(discs, key=lambda d: (-math.dist(d, drop), d)):
        u = min(ids, key=lambda u: (_cost(plan, {**groups, u: groups[u] + [d]}, pick_s, drop_s), u))
        groups[u].append(d)
    cost = _cost(plan, groups, pick_s, drop_s)
    improved = True
    while improved:
        improved = False
        for u, v in itertools.permutations(ids, 2):
            for d in list(groups[u]):
                moved = {**groups, u: [x for x in groups[u] if x != d], v: groups[v] + [d]}
                c = _cost(plan, moved, pick_s, drop_s)
                if c < cost:
                    groups, cost, improved = moved, c, True
                    break
                for e in list(groups[v]):
                    swapped = {**groups, u: [x for x in groups[u] if x != d] + [e],
                               v: [x for x in groups[v] if x != e] + [d]}
                    c = _cost(plan, swapped, pick_s, drop_s)
                    if c < cost:
                        groups, cost, improved = swapped, c, True
                        break
                if improved:
                    break
            if improved:
                break
    return _plan_of(plan, groups)
