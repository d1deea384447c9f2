"""Who picks a found disc (fleet.mission.discs) and what happens to it when its finder is lost;
the oracle's assignment.  Seeded random schedules: the seed is in every failure message."""

from __future__ import annotations

import heapq
import math
import random

import pytest

from fleet.mission import discs, oracle, spots
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan
from fleet.mission.claims import SPOT_BASE, Send, SharingCore
from fleet.fastsim.strategy import Sim
from fleet.wire.work import Progress

LANES = {1: tuple(range(0, 10)), 2: tuple(range(10, 20)), 3: tuple(range(20, 30))}
ENDS = {ln: ((float(ln), 0.0), (float(ln), 20.0)) for u in LANES for ln in LANES[u]}
SMALL = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)], rectangle(15, 2.5, 4, 4)), 3)


class Bus:
    """Every Send to every other live core, each copy with its own seeded delay (so reordered)."""

    def __init__(self, cs: dict[int, SharingCore], rng: random.Random) -> None:
        self.cs, self.rng, self.heap, self.seq, self.up = cs, rng, [], 0, set(cs)

    def post(self, src: int, effects, now: float) -> None:
        for e in effects:
            if isinstance(e, Send):
                for dst in self.up - {src}:
                    self.seq += 1
                    heapq.heappush(self.heap, (now + self.rng.uniform(0.01, 0.3), self.seq, dst, e.msg))

    def run(self, until_s: float) -> float:
        now = 0.0
        for _ in range(100_000):  # bounded: the protocol goes quiet long before
            if not self.heap or self.heap[0][0] > until_s:
                return now
            now, _, dst, msg = heapq.heappop(self.heap)
            if dst in self.up:
                self.post(dst, self.cs[dst].receive(msg, now), now)
                self.post(dst, self.cs[dst].tick(now), now)
        raise AssertionError("the bus never went quiet")


def test_a_disc_near_the_drop_zone_is_picked_at_once_and_a_far_one_handed_on():
    drop = (0.0, 0.0)
    assert not discs.hand_on((3.0, 4.0), drop)
    assert not discs.hand_on((discs.PICK_NOW_WITHIN_M, 0.0), drop), "the limit itself: picked at once"
    assert discs.hand_on((discs.PICK_NOW_WITHIN_M + 0.01, 0.0), drop)
    assert discs.hand_on((9.0, 12.0), drop, pick_now_within_m=14.0)
    assert not discs.hand_on((9.0, 12.0), drop, pick_now_within_m=16.0)


@pytest.mark.parametrize("seed", range(6))
def test_a_handed_on_disc_is_collected_by_exactly_one_drone(seed):
    rng = random.Random(seed)
    lanes = {1: (0,), 2: (10,), 3: (20,)}  # nothing worth claiming but the spots
    cs = {u: SharingCore(u, lanes, ENDS) for u in lanes}
    bus = Bus(cs, rng)
    idle = rng.sample([2, 3], rng.randint(0, 2))  # peers that finished their lanes
    for u in idle:
        for ln in list(cs[u].own):
            bus.post(u, cs[u].lane_done(ln, 0.0), 0.0)
    for u in LANES:
        bus.post(u, cs[u].report((rng.uniform(0, 30), rng.uniform(0, 20)), False, 0.1), 0.1)
    bus.run(1.0)
    spots = [(rng.uniform(0, 30), rng.uniform(0, 20)) for _ in range(rng.randint(1, 3))]
    for k, xy in enumerate(spots):
        bus.post(1, cs[1].hand_over(xy, 1.0 + k), 1.0 + k)
    t = bus.run(30.0)
    for u in LANES:  # a few report cycles for late claims
        bus.post(u, cs[u].report(cs[u].pos, False, t + 1.0), t + 1.0)
    bus.run(60.0)
    ids = [cs[1].me * SPOT_BASE + k + 1 for k in range(len(spots))]
    where = f"seed {seed}: idle {idle}, spots {spots}"
    for sid in ids:
        owners = [u for u in LANES if sid in cs[u].own]
        assert len(owners) == 1, f"{where}: spot {sid} owned by {owners}"
        own = cs[owners[0]].own
        assert all(own.index(ln) < own.index(sid) for ln in own if ln < SPOT_BASE), \
            f"{where}: uav {owners[0]} collects spot {sid} after its lanes: {own}"
    if idle:
        assert any(sid in cs[u].own for sid in ids for u in idle), f"{where}: no idle peer took one"
        assert all(cs[u].own for u in idle) or all(sid not in cs[1].own for sid in ids[1:]), \
            f"{where}: a peer stayed idle while the finder kept spots it is not flying"


@pytest.mark.parametrize("seed", range(6))
def test_a_disc_handed_on_by_a_finder_that_is_lost_goes_to_exactly_one_survivor(seed):
    rng = random.Random(seed)
    cs = {u: SharingCore(u, LANES, ENDS) for u in LANES}
    bus = Bus(cs, rng)
    finder = rng.choice(list(LANES))
    flown = rng.randint(0, 5)
    for ln in LANES[finder][:flown]:
        bus.post(finder, cs[finder].lane_done(ln, 0.0), 0.0)
    spots = [(rng.uniform(0, 30), rng.uniform(0, 20)) for _ in range(rng.randint(1, 3))]
    for k, xy in enumerate(spots):
        bus.post(finder, cs[finder].hand_over(xy, 0.5 + k), 0.5 + k)
    bus.run(10.0)
    bus.up.discard(finder)  # powered off: the survivors notice at different moments
    survivors = sorted(bus.up)
    for k, u in enumerate(survivors):
        t = 10.0 + rng.uniform(0.0, 2.0)
        bus.post(u, cs[u].peer_lost(finder, t), t)
    bus.run(60.0)
    where = f"seed {seed}: finder {finder} lost after {flown} lanes and {len(spots)} spots"
    ids = [finder * SPOT_BASE + k + 1 for k in range(len(spots))]
    for sid in ids:
        owners = [u for u in survivors if sid in cs[u].own]
        assert len(owners) == 1, f"{where}: spot {sid} owned by {owners}"
        assert cs[owners[0]].lane_ends[sid][0] == pytest.approx(spots[ids.index(sid)]), where
    left = [ln for ln in LANES[finder][flown:] if not any(ln in cs[u].own for u in survivors)]
    assert not left, f"{where}: its lanes {left} with nobody"


def test_in_the_simulator_a_disc_left_by_a_lost_finder_is_still_delivered():
    seed, uav, t = 1, 1, 50.0  # on this layout uav 1 has handed a disc on by 50 s
    before = Sim(SMALL, "shared", seed, n_discs=4, max_time_s=t)
    before.run()
    assert any(ln >= SPOT_BASE for ln in before.by_uav[uav].core.own), \
        f"seed {seed}: uav {uav} holds no handed-on disc at {t} s (the layout changed?)"
    r = Sim(SMALL, "shared", seed, n_discs=4, lose_at_s=t, lose_uav=uav).run()
    assert r.completed and r.all_delivered, f"seed {seed}: uav {uav} lost at {t} s holding a spot: {r}"
    assert r.zone_overlap_s == 0.0 and r.ungranted_s == 0.0


def test_the_oracle_balances_discs_and_orders_each_drone_from_home():
    plan = SMALL
    rng = random.Random(5)
    pts = [(rng.uniform(1, 29), rng.uniform(8, 23)) for _ in range(6)]
    got = oracle.assign(plan, pts)
    flat = sorted(p for ps in got.values() for p in ps)
    assert flat == sorted(pts), "every disc once"
    best = oracle.makespan(plan, got)
    for u in plan.uavs:  # no single move makes the makespan shorter
        for p in got[u.uav]:
            for v in plan.uavs:
                if v.uav != u.uav:
                    moved = {**got, u.uav: [x for x in got[u.uav] if x != p], v.uav: got[v.uav] + [p]}
                    moved = {k: oracle.order(plan.for_uav(k).home_xy, plan.for_uav(k).wait_xy, ps)
                             for k, ps in moved.items()}
                    assert oracle.makespan(plan, moved) >= best - 1e-6
    assert oracle.assign(plan, pts, without=2)[2] == [], "a drone known lost gets nothing"
    home, wait = (0.0, 0.0), (10.0, 0.0)
    first = oracle.order(home, wait, [(11.0, 1.0), (1.0, 1.0)])[0]
    assert first == (1.0, 1.0), "the disc that saves most from home goes first"
    assert math.isclose(oracle.makespan(plan, {}), 0.0)


# ---- the common assignment of handed-on discs (fleet.mission.spots) ----------------------------

def test_the_assignment_sends_the_farthest_disc_to_the_drone_free_first_and_ignores_input_order():
    drop = (0.0, 0.0)
    where = {SPOT_BASE + 1: (40.0, 0.0), SPOT_BASE + 2: (10.0, 0.0), SPOT_BASE + 3: (0.0, 30.0)}
    free = {1: (0.0, (0.0, 0.0)), 2: (50.0, (0.0, 0.0)), 3: (200.0, (0.0, 0.0))}
    got = spots.assign(where, free, drop, 2.0, 20.0)
    assert got[SPOT_BASE + 1] == 1, got  # 40 m: 40 s there and back + 20, done at 60
    assert got[SPOT_BASE + 3] == 2, got  # 30 m: drone 1 done at 110, drone 2 at 100
    assert got[SPOT_BASE + 2] == 1, got  # 10 m: drone 1 at 90, drone 2 at 130
    rng = random.Random(4)
    for _ in range(5):  # the same answer whatever order the mappings come in
        w = dict(rng.sample(list(where.items()), len(where)))
        f = dict(rng.sample(list(free.items()), len(free)))
        assert spots.assign(w, f, drop, 2.0, 20.0) == got


def test_an_idle_drone_claims_every_disc_given_it_from_one_owner_a_busy_one_none():
    ends = {**ENDS, 2 * SPOT_BASE + 1: ((25.0, 5.0),) * 2, 3 * SPOT_BASE + 1: ((26.0, 5.0),) * 2}
    from fleet.wire.work import Progress
    # drone 2 is searching on (long lanes left), holding its own spot and one it took from 3
    peer = Progress(2, 0, 5, 9, (*range(10, 30), 2 * SPOT_BASE + 1, 3 * SPOT_BASE + 1), 10.0, 0.0)
    idle = Progress(1, 0, 2, 4, (), 25.0, 20.0)
    claim, order = spots.plan(idle, [peer], ends, (0.0, 0.0), 2.0, 40.0)
    assert claim == (2, (3 * SPOT_BASE + 1, 2 * SPOT_BASE + 1)) and order == (), \
        f"an idle drone takes every spot given it, from one owner, the best first first: {claim}"
    lanes = {1: (9,), 2: tuple(range(10, 30))}
    core = SharingCore(1, lanes, ends, drop_xy=(0.0, 0.0))
    core.receive(peer, 1.0)
    core.report((25.0, 20.0), False, 1.5)
    assert not any(isinstance(e, Send) and type(e.msg).__name__ == "Claim" for e in core.tick(2.0)), \
        "a drone on its last lane claims nothing"
    out = core.lane_done(9, 3.0)
    claims = [e.msg for e in out if isinstance(e, Send) and type(e.msg).__name__ == "Claim"]
    assert [(c.victim, c.lanes) for c in claims] == [(2, (3 * SPOT_BASE + 1, 2 * SPOT_BASE + 1))], \
        f"idle, it claims both spots in one claim: {claims}"


@pytest.mark.parametrize("seed", range(8))
def test_idle_drones_share_a_busy_finders_discs_by_the_assignment_each_owned_once(seed):
    rng = random.Random(100 + seed)
    lanes = {1: (0,), 2: (10,), 3: (20,)}  # the finder's one lane is long, and never claimable
    ends = {**ENDS, 0: ((0.0, 0.0), (0.0, 200.0))}
    cs = {u: SharingCore(u, lanes, ends, drop_xy=(15.0, -5.0)) for u in lanes}
    bus = Bus(cs, rng)
    for u in (2, 3):  # both finish their one lane: idle
        bus.post(u, cs[u].lane_done(lanes[u][0], 0.0), 0.0)
    for u in lanes:
        bus.post(u, cs[u].report((rng.uniform(0, 30), rng.uniform(0, 20)), False, 0.1), 0.1)
    bus.run(1.0)
    n = rng.randint(2, 4)
    for k in range(n):  # the finder has 100 s of lane left: its discs are the idle drones'
        bus.post(1, cs[1].hand_over((rng.uniform(0, 30), rng.uniform(0, 20)), 1.0 + 0.1 * k), 1.0 + 0.1 * k)
    t = bus.run(30.0)
    for u in lanes:
        bus.post(u, cs[u].report(cs[u].pos, False, t + 1.0), t + 1.0)
    bus.run(60.0)
    ids = [SPOT_BASE + k + 1 for k in range(n)]
    where = f"seed {seed}: {n} spots"
    for sid in ids:
        owners = [u for u in lanes if sid in cs[u].own]
        assert len(owners) == 1, f"{where}: spot {sid} owned by {owners}"
    assert all(sid not in cs[1].own[1:] for sid in ids), f"{where}: the busy finder kept {cs[1].own}"
    taken = {u: [s for s in ids if s in cs[u].own] for u in (2, 3)}
    assert taken[2] and taken[3], f"{where}: one idle drone got every spot: {taken}"


@pytest.mark.parametrize("seed", range(6))
def test_discs_an_idle_drone_claimed_go_to_exactly_one_survivor_when_it_is_lost(seed):
    rng = random.Random(200 + seed)
    lanes = {1: (0,), 2: (10,), 3: (20,)}
    ends = {**ENDS, 0: ((0.0, 0.0), (0.0, 200.0))}  # the finder is busy 100 s on its one lane
    cs = {u: SharingCore(u, lanes, ends, drop_xy=(15.0, -5.0)) for u in lanes}
    bus = Bus(cs, rng)
    for u in (2, 3):
        bus.post(u, cs[u].lane_done(lanes[u][0], 0.0), 0.0)
    for u in lanes:
        bus.post(u, cs[u].report((rng.uniform(0, 30), rng.uniform(0, 20)), False, 0.1), 0.1)
    bus.run(1.0)
    n = rng.randint(2, 4)
    for k in range(n):
        bus.post(1, cs[1].hand_over((rng.uniform(0, 30), rng.uniform(0, 20)), 1.0 + 0.1 * k), 1.0 + 0.1 * k)
    t = bus.run(30.0)
    ids = [SPOT_BASE + k + 1 for k in range(n)]
    gone = next((u for u in (2, 3) if any(s in cs[u].own for s in ids)), None)
    where = f"seed {seed}: {n} spots, {[(u, cs[u].own) for u in lanes]}"
    assert gone is not None, f"{where}: no idle drone claimed a spot"
    bus.up.discard(gone)  # powered off holding spots it claimed; the others notice at different times
    survivors = sorted(bus.up)
    for u in survivors:
        tu = t + rng.uniform(0.0, 2.0)
        bus.post(u, cs[u].peer_lost(gone, tu), tu)
    bus.run(90.0)
    for sid in ids:
        owners = [u for u in survivors if sid in cs[u].own]
        assert len(owners) == 1, f"{where}: uav {gone} lost, spot {sid} owned by {owners}"


def test_a_drone_carrying_a_disc_to_the_zone_lets_the_spot_it_would_fly_next_go():
    lanes = {1: (0,), 2: (10,)}
    core = SharingCore(1, lanes, ENDS, drop_xy=(15.0, -5.0))
    core.lane_done(0, 0.0)
    core.hand_over((20.0, 10.0), 1.0)  # its only lane now: the spot it would fly next
    sid = core.own[0]
    assert spots.open_from(core.own, carrying=False) == 1 and spots.open_from(core.own, True) == 0
    from fleet.wire.work import Claim
    out = core.receive(Claim(2, 0, 1, core.version, (sid,)), 2.0)
    assert sid in core.own and not out[0].msg.accepted, "searching for it: never given away"
    core.report((5.0, 5.0), True, 3.0, busy_s=20.0)  # picked another disc: delivering it first
    out = core.receive(Claim(2, 0, 1, core.version, (sid,)), 4.0)
    assert out[0].msg.accepted and sid not in core.own, "carrying: the spot is open to a claim"


# ---- the order of a drone's spots, the local search, whom an idle drone claims from ------------

def test_from_the_far_end_the_spot_that_saves_its_round_trip_most_goes_first():
    drop, at = (0.0, 0.0), (40.0, 40.0)
    near, far = (20.0, 20.0), (25.0, 45.0)  # near: nearer the zone; far: nearer the drone too
    assert spots.first_cost(at, far, drop) < spots.first_cost(at, near, drop)
    me = Progress(1, 0, 1, 1, (SPOT_BASE + 1, SPOT_BASE + 2), *at)
    ends = {SPOT_BASE + 1: (near, near), SPOT_BASE + 2: (far, far)}
    claim, order = spots.plan(me, [], ends, drop, 2.0, 20.0, first_open=True)
    assert claim is None and order == (SPOT_BASE + 2, SPOT_BASE + 1), order
    # flown that way: there, on to the zone, then the near one's round trip
    t_best = spots.finish_s([SPOT_BASE + 1, SPOT_BASE + 2], {SPOT_BASE + 1: near, SPOT_BASE + 2: far},
                            (0.0, at), drop, 2.0, 0.0)
    assert math.isclose(t_best, (math.dist(at, far) + math.dist(far, drop) + 2 * math.dist(near, drop)) / 2.0)


@pytest.mark.parametrize("seed", range(12))
def test_the_local_search_never_does_worse_than_the_greedy_rule_and_is_a_local_optimum(seed):
    rng = random.Random(700 + seed)
    drop = (0.0, -27.0)
    where = {SPOT_BASE * u + k: (rng.uniform(-45, 45), rng.uniform(-30, 30))
             for u in (1, 2, 3) for k in range(1, rng.randint(1, 4))}
    free = {u: (rng.uniform(0, 80), rng.choice([drop, (rng.uniform(-45, 45), 29.0)])) for u in (1, 2, 3)}
    args = (where, free, drop, 2.0, 20.0)
    g, got = spots.greedy(*args), spots.assign(*args)
    assert sorted(got) == sorted(where), f"seed {seed}: every spot once"
    assert spots.makespan(got, *args) <= spots.makespan(g, *args), f"seed {seed}: worse than greedy"
    best = spots.makespan(got, *args)
    for s in where:  # no single move helps any more
        for u in free:
            assert spots.makespan({**got, s: u}, *args) >= best, f"seed {seed}: moving {s} to {u}"
    shuffled = dict(rng.sample(list(where.items()), len(where)))
    assert spots.assign(shuffled, dict(reversed(list(free.items()))), drop, 2.0, 20.0) == got, \
        f"seed {seed}: the answer depends on the order of the mappings"


def test_the_local_search_undoes_a_crossing_the_greedy_rule_makes():
    # session 18's case (a) layout 5 as drone 3 saw it when idle: the greedy rule sent drone 1
    # from the north-east corner to two discs in the west and drone 3 from the north-west to one
    # in the east
    drop = (0.0, -27.0)
    where = {1000002: (26.28, -20.78), 1000001: (22.09, 9.01), 2000004: (-7.73, 17.98),
             2000001: (-11.42, -4.25), 2000003: (-10.73, 16.14)}
    free = {1: (11.64, (42.9, 29.1)), 2: (69.39, drop), 3: (11.64, (-42.9, 29.1))}
    args = (where, free, drop, 2.0, 40.0)
    g, got = spots.greedy(*args), spots.assign(*args)
    assert g[2000003] == 1 and g[1000002] == 3, g
    assert spots.makespan(got, *args) < spots.makespan(g, *args), (g, got)


def test_an_idle_drone_claims_first_from_the_owner_of_the_spot_it_flies_first():
    drop = (0.0, 0.0)
    east, west = (40.0, 10.0), (-30.0, 30.0)
    ends = {**ENDS, 2 * SPOT_BASE + 1: (east, east), 3 * SPOT_BASE + 1: (west, west)}
    busy = tuple(range(0, 30))  # both owners have long lanes left: every spot is given to me
    p2 = Progress(2, 0, 5, 9, (*busy[:15], 2 * SPOT_BASE + 1), 10.0, 0.0, busy_s=500.0)
    p3 = Progress(3, 0, 5, 9, (*busy[15:], 3 * SPOT_BASE + 1), -10.0, 0.0, busy_s=500.0)
    me = Progress(1, 0, 2, 4, (), -40.0, 40.0)  # idle in the north-west
    claim, _ = spots.plan(me, [p2, p3], ends, drop, 2.0, 20.0)
    assert claim == (3, (3 * SPOT_BASE + 1,)), \
        f"one spot from each owner: the claim goes to the owner of the west one, mine first: {claim}"
    me_e = Progress(1, 0, 2, 4, (), 50.0, 20.0)  # the same, idle in the east
    claim, _ = spots.plan(me_e, [p2, p3], ends, drop, 2.0, 20.0)
    assert claim == (2, (2 * SPOT_BASE + 1,)), claim


def test_a_big_fleet_keeps_the_greedy_answer_so_a_tick_stays_cheap():
    rng = random.Random(9)
    drop = (0.0, 0.0)
    where = {SPOT_BASE + k: (rng.uniform(-80, 80), rng.uniform(-80, 80)) for k in range(40)}
    free = {u: (rng.uniform(0, 60), drop) for u in range(1, 25)}
    assert len(where) * len(free) > spots.IMPROVE_MAX
    assert spots.assign(where, free, drop, 2.0, 20.0) == spots.greedy(where, free, drop, 2.0, 20.0)
