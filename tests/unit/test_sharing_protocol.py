"""The work-sharing protocol core: claims, races, lost drones, spots; seeded random schedules."""

from __future__ import annotations

import heapq
import random

import pytest

from fleet.mission.field import load
from fleet.mission.plan import build_plan
from fleet.mission.claims import (SPOT_BASE, Adopt, Claim, ClaimReply, Progress, Send, SharingCore,
                                  Work)
from fleet.mission.gone import split_by_length
from fleet.fastsim.strategy import Sim
from tests.conftest import ROOT

LANES = {1: tuple(range(0, 10)), 2: tuple(range(10, 20)), 3: tuple(range(20, 30)),
         4: tuple(range(30, 40))}
ENDS = {ln: ((float(ln), 0.0), (float(ln), 20.0)) for u in LANES for ln in LANES[u]}


def cores(n: int = 3) -> dict[int, SharingCore]:
    lanes = {u: LANES[u] for u in range(1, n + 1)}
    return {u: SharingCore(u, lanes, ENDS) for u in lanes}


def sends(effects) -> list:
    return [e.msg for e in effects if isinstance(e, Send)]


def works(effects) -> list[Work]:
    return [e for e in effects if isinstance(e, Work)]


def finish_all(c: SharingCore, now: float = 0.0) -> list:
    out = []
    for ln in list(c.own):
        out += c.lane_done(ln, now)
    return out


def test_a_finished_drone_claims_the_tail_of_the_busiest_and_the_victim_grants_it():
    cs = cores()
    for m in sends(cs[2].report((12.0, 0.0), False, 0.0, busy_s=50.0)):
        cs[1].receive(m, 0.0)
    effects = finish_all(cs[1], 1.0)
    claims = [m for m in sends(effects) if isinstance(m, Claim)]
    assert len(claims) == 1 and claims[0].victim == 2, "the drone expected to finish last"
    claim = claims[0]
    assert claim.lanes == LANES[2][-len(claim.lanes):] and 10 not in claim.lanes, "tail only, never current"
    reply_effects = cs[2].receive(claim, 1.1)
    reply = next(m for m in sends(reply_effects) if isinstance(m, ClaimReply))
    assert reply.accepted and reply.version == cs[2].version
    assert works(reply_effects)[0].lanes == tuple(ln for ln in LANES[2] if ln not in claim.lanes)
    got = cs[1].receive(reply, 1.2)
    assert set(works(got)[0].lanes) == set(claim.lanes)
    assert not set(cs[1].own) & set(cs[2].own)


def test_a_grant_that_comes_after_the_claim_timed_out_is_still_taken_once():
    cs = cores()
    for m in sends(cs[2].report((12.0, 0.0), False, 0.0, busy_s=50.0)):
        cs[1].receive(m, 0.0)
    claim = next(m for m in sends(finish_all(cs[1], 1.0)) if isinstance(m, Claim))
    granted = sends(cs[2].receive(claim, 1.1))
    reply = next(m for m in granted if isinstance(m, ClaimReply))
    for m in granted:
        if isinstance(m, Progress):
            cs[1].receive(m, 1.2)  # the victim's shorter list comes, its reply does not (yet)
    cs[1].tick(1.0 + cs[1].claim_timeout_s + 0.1)  # the claim times out; a new one may go out
    assert cs[1].pending is None or cs[1].pending[0] != claim
    got = cs[1].receive(reply, 6.0)  # late, but the victim has let the lanes go
    assert set(claim.lanes) <= set(works(got)[0].lanes) and cs[1].stats["late"] == 1
    assert not set(cs[1].own) & set(cs[2].own)
    for ln in claim.lanes:
        cs[1].lane_done(ln, 7.0)
    assert not works(cs[1].receive(reply, 8.0)), "a duplicate of a flown grant is not taken again"


def test_two_drones_claiming_at_the_same_moment_get_disjoint_work():
    cs = cores()
    busy = sends(cs[2].report((12.0, 0.0), False, 0.0, busy_s=80.0))[0]
    cs[1].receive(busy, 0.1)
    cs[3].receive(busy, 0.1)
    c1 = [m for m in sends(finish_all(cs[1], 1.0)) if isinstance(m, Claim)]
    c2 = []
    for m in sends(finish_all(cs[3], 1.0)):
        if isinstance(m, Claim):
            c2.append(m)
    assert c1 and c2 and c1[0].victim == c2[0].victim == 2 and c1[0].victim_version == c2[0].victim_version
    r1 = next(m for m in sends(cs[2].receive(c1[0], 1.1)) if isinstance(m, ClaimReply))
    r2 = next(m for m in sends(cs[2].receive(c2[0], 1.1)) if isinstance(m, ClaimReply))
    assert r1.accepted and not r2.accepted, "the second claim names a version that is gone"
    assert cs[2].stats["refused"] == 1
    cs[1].receive(r1, 1.2)
    cs[3].receive(r2, 1.2)
    assert cs[3].pending is None and not cs[3].own
    owned = cs[1].own + cs[2].own + cs[3].own
    assert len(owned) == len(set(owned)) and set(owned) == set(LANES[2])


def test_stale_and_duplicate_progress_is_ignored():
    cs = cores()
    p_old = sends(cs[2].report((0, 0), False, 0.0))[0]
    cs[2].lane_done(10, 1.0)
    p_new = sends(cs[2].report((0, 0), False, 2.0))[0]
    cs[1].receive(p_new, 2.0)
    cs[1].receive(p_old, 2.1)
    cs[1].receive(p_new, 2.2)
    assert cs[1].views[2] == p_new and cs[1].stats["stale"] == 2


def test_a_lost_drones_lanes_are_split_the_same_way_by_every_survivor():
    cs = cores()
    cs[3].lane_done(20, 0.0)
    last = sends(cs[3].report((21.0, 5.0), True, 0.5))[0]
    for u in (1, 2):
        cs[u].receive(last, 0.6)
    e1 = cs[1].peer_lost(3, 5.0)
    e2 = cs[2].peer_lost(3, 5.0)
    a1 = next(m for m in sends(e1) if isinstance(m, Adopt))
    s1 = set(cs[1].own) - set(LANES[1])
    s2 = set(cs[2].own) - set(LANES[2])
    assert s1 and s2 and not s1 & s2 and s1 | s2 == set(range(21, 30))
    assert a1.base_version == last.version and a1.spot == (21.0, 5.0)
    assert cs[1].spots == [(21.0, 5.0)] and cs[2].spots == [], "the lowest survivor searches for the lost disc"
    assert split_by_length(list(range(21, 30)), [1, 2], cs[1].length_m) == {1: tuple(sorted(s1)), 2: tuple(sorted(s2))}


def test_survivors_with_different_last_views_converge_through_adopt():
    cs = cores()
    early = sends(cs[3].report((0, 0), False, 0.0))[0]
    cs[3].lane_done(20, 1.0)
    cs[3].lane_done(21, 2.0)
    late = sends(cs[3].report((0, 0), False, 3.0))[0]
    cs[1].receive(early, 0.1)
    cs[2].receive(late, 3.1)  # uav 1 missed the later report
    a1 = next(m for m in sends(cs[1].peer_lost(3, 6.0)) if isinstance(m, Adopt))
    a2 = next(m for m in sends(cs[2].peer_lost(3, 6.0)) if isinstance(m, Adopt))
    cs[1].receive(a2, 6.1)
    cs[2].receive(a1, 6.1)
    s1 = set(cs[1].own) - set(LANES[1])
    s2 = set(cs[2].own) - set(LANES[2])
    assert not s1 & s2 and s1 | s2 == set(range(22, 30)), (s1, s2)


def test_lanes_granted_away_just_before_a_loss_are_not_shared_out_again():
    cs = cores()
    claim = next(m for m in sends(finish_all(cs[1], 1.0)) if isinstance(m, Claim) and m.victim == 2)
    reply_effects = cs[2].receive(claim, 1.1)
    reply = next(m for m in sends(reply_effects) if isinstance(m, ClaimReply))
    cs[1].receive(reply, 1.2)
    cs[3].receive(reply, 1.2)  # the grant was seen, the victim's next progress was not
    cs[1].peer_lost(2, 5.0)
    cs[3].peer_lost(2, 5.0)
    owned = cs[1].own + cs[3].own
    assert len(owned) == len(set(owned)), f"a lane owned twice: {owned}"
    assert set(LANES[2]) <= set(owned)


def test_a_disc_handed_over_becomes_a_spot_that_an_idle_peer_claims():
    lanes = {1: (0,), 2: (10,)}
    cs = {u: SharingCore(u, lanes, ENDS) for u in lanes}
    assert not [m for m in sends(finish_all(cs[2], 0.0)) if isinstance(m, Claim)], "nothing worth claiming"
    for m in sends(cs[2].report((0, 0), False, 0.0)):
        cs[1].receive(m, 0.0)
    assert cs[1].idle_peers() == 1
    effects = cs[1].hand_over((3.0, 4.0), 1.0)
    sid = next(ln for ln in cs[1].own if ln >= SPOT_BASE)
    assert works(effects)[-1].lanes[-1] == sid
    prog = next(m for m in sends(effects) if isinstance(m, Progress))
    assert prog.spots == ((sid, 3.0, 4.0),)
    assert cs[1].idle_peers() == 0, "one spot already waits for the one idle peer"
    claim = next(m for m in sends(cs[2].receive(prog, 1.1) + cs[2].tick(1.2)) if isinstance(m, Claim))
    assert claim.lanes == (sid,)
    reply = next(m for m in sends(cs[1].receive(claim, 1.3)) if isinstance(m, ClaimReply))
    cs[2].receive(reply, 1.4)
    assert cs[2].own == [sid] and sid not in cs[1].own
    assert cs[2].lane_ends[sid] == ((3.0, 4.0), (3.0, 4.0))


class Bus:
    """Seeded delays, reordering and duplicates; every message is delivered at least once."""

    def __init__(self, rng: random.Random, cs: dict[int, SharingCore]) -> None:
        self.rng, self.cs, self.q, self.n = rng, cs, [], 0
        self.alive = set(cs)

    def post(self, src: int, effects, now: float) -> None:
        for e in effects:
            if isinstance(e, Send):
                for dst in self.cs:
                    if dst != src:
                        for _ in range(2 if self.rng.random() < 0.1 else 1):
                            self.n += 1
                            heapq.heappush(self.q, (now + self.rng.uniform(0.01, 0.8), self.n, dst, e.msg))

    def deliver(self, now: float) -> None:
        while self.q and self.q[0][0] <= now:
            _t, _n, dst, msg = heapq.heappop(self.q)
            if dst in self.alive:
                self.post(dst, self.cs[dst].receive(msg, now), now)


@pytest.mark.parametrize("seed", range(40))
def test_random_schedules_cover_every_lane_and_no_live_drone_flies_one_twice(seed):
    rng = random.Random(seed)
    n = rng.choice([2, 3])
    cs = cores(n)
    bus = Bus(rng, cs)
    all_lanes = {ln for u in cs for ln in LANES[u]}
    speed = {u: rng.uniform(0.5, 2.0) for u in cs}  # lanes per 10 s: some drones are much busier
    lose = rng.choice([None] + list(cs)) if n == 3 else None
    lose_at = rng.uniform(5.0, 60.0)
    done_by: dict[int, list[int]] = {}
    progress = {u: 0.0 for u in cs}
    t = 0.0
    while t < 2000.0 and not all_lanes <= set(done_by):
        t += 0.1
        bus.deliver(t)
        if lose is not None and lose in bus.alive and t >= lose_at:
            bus.alive.discard(lose)
            for u in bus.alive:
                bus.post(u, cs[u].peer_lost(lose, t + 2.0), t + 2.0)
        for u in sorted(bus.alive):
            c = cs[u]
            if c.own:
                progress[u] += speed[u] * 0.01
                if progress[u] >= 1.0:
                    progress[u] = 0.0
                    ln = c.own[0]
                    done_by.setdefault(ln, []).append(u)
                    bus.post(u, c.lane_done(ln, t), t)
            if round(t * 10) % 10 == u:
                bus.post(u, c.report((0.0, 0.0), False, t), t)
        flying = [cs[u].own[0] for u in bus.alive if cs[u].own]
        assert len(flying) == len(set(flying)), f"seed {seed}: two drones on one lane at t={t:.1f}"
    assert all_lanes <= set(done_by), f"seed {seed}: lanes never flown {sorted(all_lanes - set(done_by))}"
    twice = {ln: us for ln, us in done_by.items() if len([u for u in us if u != lose]) > 1}
    assert not twice, f"seed {seed}: lanes flown twice by live drones {twice}"


def flood(cs: dict[int, SharingCore], out: list[tuple[int, object]], now: float, up=None,
          drop=lambda src, dst, msg: False) -> None:
    """Deliver ``(sender, effects)`` to every drone in ``up`` (default all) but the sender, and
    what they send in turn, until nothing is left; ``drop`` says which messages never arrive."""
    up = set(cs) if up is None else set(up)
    queue = [(src, m) for src, effects in out for m in sends(effects)]
    while queue:
        src, msg = queue.pop(0)
        for dst in sorted(up - {src}):
            if not drop(src, dst, msg):
                queue += [(dst, m) for m in sends(cs[dst].receive(msg, now))]


def owners(cs: dict[int, SharingCore], lanes, among) -> dict[int, list[int]]:
    return {ln: [u for u in among if ln in cs[u].own] for ln in lanes}


def test_a_retired_drone_hands_its_lanes_back_and_gets_none_of_a_later_loss():
    cs = cores(4)
    for ln in LANES[3][:8]:
        cs[3].lane_done(ln, 1.0)
    flood(cs, [(2, cs[2].report((12.0, 0.0), False, 1.0))], 1.0)
    flood(cs, [(3, cs[3].retire(2.0))], 2.0)  # battery low with 28, 29 left
    assert cs[3].retired and cs[3].retire(2.1) == []
    assert all(cs[u].records.retired_of == {3: 0} for u in (1, 2, 4))
    assert [u for ln in (28, 29) for u in (1, 2, 4) if ln in cs[u].own] != [], "handed back"
    frozen = list(cs[3].own)
    flood(cs, [(u, cs[u].peer_lost(2, 5.0)) for u in (1, 3, 4)], 5.0, up=(1, 3, 4))
    assert cs[3].own == frozen, "a retired drone takes nothing"
    left = set(LANES[2]) | {28, 29}
    got = owners(cs, left, (1, 4))
    assert all(len(us) == 1 for us in got.values()), f"each lane one live, not retired owner: {got}"
    assert not cs[1].more_work_expected() or cs[4].own, "a retired drone's list is not work"


def test_survivors_that_disagree_about_who_retired_converge_through_adopt():
    cs = cores(4)
    for ln in LANES[3]:
        cs[3].lane_done(ln, 1.0)
    flood(cs, [(3, cs[3].retire(2.0))], 2.0, drop=lambda src, dst, msg: dst == 2)  # 2 never hears it
    assert 3 in cs[1].records.retired_of and 3 not in cs[2].records.retired_of
    e1, e2 = cs[1].peer_lost(4, 5.0), cs[2].peer_lost(4, 5.0)  # the same moment
    before = owners(cs, LANES[4], (1, 2))
    assert any(len(us) != 1 for us in before.values()), "2 left a chunk to the retired drone"
    flood(cs, [(1, e1), (2, e2)], 5.1, up=(1, 2, 3), drop=lambda src, dst, msg: src == 3 and dst == 2)
    assert 3 in cs[2].records.retired_of, "learnt from uav 1's Adopt, not from uav 3"
    assert not cs[3].own, "the retired drone adopted nothing"
    got = owners(cs, LANES[4], (1, 2))
    assert all(len(us) == 1 for us in got.values()), got
    assert cs[1].shares() == cs[2].shares()


def test_a_drone_that_retires_with_adopted_lanes_hands_them_back_and_the_others_keep_theirs():
    cs = cores(4)
    flood(cs, [(u, cs[u].peer_lost(4, 1.0)) for u in (1, 2, 3)], 1.0, up=(1, 2, 3))
    first = {u: set(cs[u].own) & set(LANES[4]) for u in (1, 2, 3)}
    assert all(first.values())
    flood(cs, [(3, cs[3].retire(2.0))], 2.0, up=(1, 2, 3))
    for u in (1, 2):
        assert first[u] <= set(cs[u].own), "a survivor's share stays its own"
    got = owners(cs, set(LANES[4]) | set(LANES[3]), (1, 2))
    assert all(len(us) == 1 for us in got.values()), got


def test_a_grant_that_reaches_a_retired_drone_is_handed_back():
    cs = cores(3)
    for m in sends(cs[2].report((12.0, 0.0), False, 0.0, busy_s=50.0)):
        cs[1].receive(m, 0.0)
    claim = next(m for m in sends(finish_all(cs[1], 1.0)) if isinstance(m, Claim))
    granted = cs[2].receive(claim, 1.1)
    reply = next(m for m in sends(granted) if isinstance(m, ClaimReply))
    flood(cs, [(1, cs[1].retire(1.2))], 1.2)  # gone home before the grant came
    flood(cs, [(2, granted)], 1.3)
    assert set(claim.lanes) <= set(cs[1].own), "the late grant grows the frozen list"
    got = owners(cs, claim.lanes, (2, 3))
    assert all(len(us) == 1 for us in got.values()), got
    assert reply.accepted


FIELD_90X60 = build_plan(load(ROOT / "deploy/field-90x60.toml"), 3)


@pytest.mark.parametrize("seed", range(24))
def test_random_losses_and_retirements_in_the_simulator_leave_no_lane_unflown_or_owned_twice(seed):
    rng = random.Random(seed)
    lose_uav, home_uav = rng.sample([1, 2, 3], 2)
    home_uav = home_uav if rng.random() < 0.5 else None  # else it retires when its area is done
    lose_at, home_at = rng.uniform(10.0, 300.0), rng.uniform(10.0, 300.0)
    cut_s = rng.choice([2400.0, rng.uniform(min(lose_at, home_at), 600.0)])
    sim = Sim(FIELD_90X60, "shared", seed, lose_at_s=lose_at, lose_uav=lose_uav, go_home_at_s=home_at,
              go_home_uav=home_uav, max_time_s=cut_s)
    res = sim.run()
    sim.settle()
    up = {a.uav: a.core for a in sim.agents if a.drone.alive}
    flying = [u for u, c in up.items() if not c.retired]
    flown = set().union(*(a.core.done for a in sim.agents))
    every = {ln.id for u in FIELD_90X60.uavs for ln in u.lanes}
    where = (f"seed {seed}: lose uav {lose_uav} at {lose_at:.0f} s, uav {home_uav} home at "
             f"{home_at:.0f} s, cut at {cut_s:.0f} s")
    twice = {ln: us for ln in every if len(us := [u for u in flying if ln in up[u].own]) > 1}
    assert not twice, f"{where}: lanes owned twice {twice}"
    left = {ln for ln in every - flown if not any(ln in up[u].own for u in flying)}
    assert not left, f"{where}: lanes neither flown nor owned by a live, not retired drone {sorted(left)}"
    again = {ln: us for ln in every if len(us := [u for u in up if ln in up[u].done]) > 1}
    assert not again, f"{where}: lanes flown twice by drones still up {again}"
    if home_uav in up and cut_s > home_at + 1.0:
        assert up[home_uav].retired, f"{where}: sent home, not retired"
    if cut_s == 2400.0:
        assert res.completed, where


def test_a_drone_lost_again_after_rejoining_leaves_no_lane_with_nobody():
    """Records per drone and epoch: drone 3 is lost, rejoins (epoch 1), claims lanes, and is
    lost again; what it claimed since goes to the survivors, who agree, and nothing is owned
    twice (one record per drone, before, left those lanes with nobody)."""
    cs = cores(3)
    flood(cs, [(u, cs[u].peer_lost(3, 1.0)) for u in (1, 2)], 1.0, up=(1, 2))
    assert all(len(us) == 1 for us in owners(cs, LANES[3], (1, 2)).values())
    cs[3] = SharingCore(3, {u: LANES[u] for u in (1, 2, 3)}, ENDS, epoch=1, rejoin=True)
    flood(cs, [(3, cs[3].report((5.0, 0.0), False, 2.0))], 2.0)
    flood(cs, [(u, cs[u].report((float(u), 0.0), False, 2.1)) for u in (1, 2)], 2.1)
    flood(cs, [(3, cs[3].report((5.0, 0.0), False, 2.2))], 2.2)
    assert 3 in cs[1].live and 3 in cs[2].live and cs[3].own, "it claimed work on rejoining"
    claimed = list(cs[3].own)
    flood(cs, [(u, cs[u].peer_lost(3, 3.0)) for u in (1, 2)], 3.0, up=(1, 2))
    left = set(LANES[1]) | set(LANES[2]) | set(LANES[3])
    got = owners(cs, left, (1, 2))
    assert all(len(us) == 1 for us in got.values()), {ln: us for ln, us in got.items()
                                                      if len(us) != 1}
    assert all(got[ln] for ln in claimed)
    assert cs[1].shares() == cs[2].shares()
    assert (3, 0) in cs[1].records.past and cs[1].records.gone[3].epoch == 1


def test_adopt_names_the_epoch_of_its_record():
    cs = cores(3)
    out = cs[1].peer_lost(3, 1.0)
    (adopt,) = [m for m in sends(out) if isinstance(m, Adopt)]
    assert adopt.lost == 3 and adopt.lost_epoch == 0



@pytest.mark.parametrize("seed", range(20))
def test_random_repeated_losses_and_rejoins_leave_every_lane_flown(seed):
    """The sharing nemesis under a seeded fake clock: drones lost (their peers see it at once)
    and back with a new epoch, again and again, messages delayed, reordered and duplicated;
    every lane ends flown.  Lanes flown twice are printed, not failed (see docs/faults.md,
    "Work sharing under the nemesis")."""
    rng = random.Random(1000 + seed)
    n = rng.choice([3, 4])
    cs = cores(n)
    lanes = {u: LANES[u] for u in cs}
    bus = Bus(rng, cs)
    all_lanes = {ln for u in cs for ln in LANES[u]}
    epoch = dict.fromkeys(cs, 0)
    down: dict[int, float] = {}  # lost drone -> when it comes back
    losses = 0
    done_by: dict[int, list[tuple[int, float]]] = {}
    progress = dict.fromkeys(cs, 0.0)
    next_loss = rng.uniform(3.0, 20.0)
    t = 0.0
    while t < 3000.0 and not all_lanes <= set(done_by):
        t += 0.1
        bus.deliver(t)
        if t >= next_loss and t < 200.0 and len(bus.alive) > 2:
            u = rng.choice(sorted(bus.alive))
            bus.alive.discard(u)
            losses += 1
            down[u] = t + rng.uniform(3.0, 25.0)
            for v in bus.alive:
                bus.post(v, cs[v].peer_lost(u, t), t)
            next_loss = t + rng.uniform(3.0, 20.0)
        for u, back in list(down.items()):
            if t >= back:  # a restart: the next epoch, no lanes of its own
                del down[u]
                epoch[u] += 1
                cs[u] = SharingCore(u, lanes, ENDS, epoch=epoch[u], rejoin=True)
                bus.alive.add(u)
                bus.post(u, cs[u].report((0.0, 0.0), False, t), t)
        for u in sorted(bus.alive):
            c = cs[u]
            if c.own:
                progress[u] += 0.02
                if progress[u] >= 1.0:
                    progress[u] = 0.0
                    ln = c.own[0]
                    done_by.setdefault(ln, []).append((u, round(t, 1)))
                    bus.post(u, c.lane_done(ln, t), t)
            if round(t * 10) % 10 == u:
                bus.post(u, c.report((0.0, 0.0), False, t), t)
    assert all_lanes <= set(done_by), (f"seed {seed}: {losses} losses; lanes never flown "
                                       f"{sorted(all_lanes - set(done_by))}")
    twice = {ln: fl for ln, fl in done_by.items() if len(fl) > 1}
    print(f"seed {seed}: n={n}, {losses} losses, {len(twice)} lanes flown twice: {twice}")


def test_an_adopt_naming_a_spot_this_drone_never_placed_is_left_and_counted_not_a_crash():
    lanes = {1: (0,), 2: (10,)}
    cs = {u: SharingCore(u, lanes, ENDS) for u in lanes}
    prog = next(m for m in sends(cs[1].hand_over((3.0, 4.0), 1.0)) if isinstance(m, Progress))
    sid = next(ln for ln in prog.lanes if ln >= SPOT_BASE)
    # uav 2 never heard that Progress; a survivor that did tells it uav 1's last lanes
    cs[2].peer_lost(1, 5.0)
    effects = cs[2].receive(Adopt(3, 1, prog.version, prog.lanes), 5.1)  # was a KeyError
    effects += cs[2].report((0.0, 0.0), False, 6.0)
    assert sid not in cs[2].own and 0 in cs[2].own, "the lane it can place is flown"
    assert cs[2].stats["unplaced"] == 1
    assert all(ln in cs[2].lane_ends for w in works(effects) for ln in w.lanes)
