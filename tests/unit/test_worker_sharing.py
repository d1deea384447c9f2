"""The worker's sharing glue (fleet.worker.sharing) with an in-memory bus for the daemons."""

from __future__ import annotations

import msgspec

from fleet.wire import messages as m
from fleet.mission import fsm
from fleet.mission.commands import LaneDone
from fleet.mission.coverage import Lane
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan, mission_config
from fleet.mission.claims import Send
from fleet.wire.work import Adopt, Claim, Progress
from fleet.worker.sharing import CUT_BAND_M, WorkSharing, _seg_dist
from tests.sharing_check import owners

PLAN = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)],
                                 rectangle(15, 2.5, 4, 4)), 3)
ROSTER = [4, 7, 9]  # real ids need not be the plan's 1..n


class Bus:
    def __init__(self):
        self.clients: dict[int, "FakeClient"] = {}
        self.sent: list = []
        self.events: list = []
        self.side: dict[int, int] = {}  # a partition: messages stay within a side


class FakeClient:
    def __init__(self, bus: Bus, uav: int):
        self.bus, self.uav, self.inbox, self.view = bus, uav, [], None
        bus.clients[uav] = self

    def put_work(self, msg):
        self.bus.sent.append(msg)
        for u, c in self.bus.clients.items():
            side = self.bus.side
            if u != self.uav and side.get(u, 0) == side.get(self.uav, 0):
                c.inbox.append(msg)

    def work_nowait(self):
        out, self.inbox = self.inbox, []
        return out

    def latest_view(self):
        return self.view

    def put_event(self, kind, text="", data=None):
        self.bus.events.append((self.uav, kind, data))


def fleet():
    bus = Bus()
    ws = {}
    for i, u in enumerate(ROSTER):
        ws[u] = WorkSharing(u, PLAN, ROSTER, FakeClient(bus, u), mission_config(PLAN, i + 1))
    return bus, ws


def step_all(ws, states, now):
    return {u: w.inputs(states[u], (0.0, 0.0, 3.0), now) for u, w in ws.items()}


def test_lanes_are_the_plans_under_the_real_ids_and_discs_go_to_the_lanes_owner():
    _, ws = fleet()
    own = {u: list(w.core.own) for u, w in ws.items()}
    assert own == {ROSTER[i]: [ln.id for ln in PLAN.uavs[i].lanes] for i in range(3)}
    on4, on7 = (24.3, 6.0), (15.0, 21.9)  # on lanes 4 and 15, 7 m and more from the others'
    assert ws[4].mine(*on4) and not ws[7].mine(*on4) and not ws[9].mine(*on4)
    assert ws[7].mine(*on7) and not ws[4].mine(*on7) and not ws[9].mine(*on7)


def cut_fleet():
    """Two drones, each with two parallel lanes 4 m apart, the cut between them at x 8."""
    plan = build_plan(field_from_enu("cut", [(0, 0), (24, 0), (24, 30), (0, 30)],
                                     rectangle(20, 2, 3, 3)), 2)
    lanes = [Lane(k, (x, 6.0), (x, 28.0)) for k, x in enumerate((2.0, 6.0, 10.0, 14.0))]
    plan = msgspec.structs.replace(plan, uavs=tuple(
        msgspec.structs.replace(u, lanes=tuple(lanes[2 * i:2 * i + 2]))
        for i, u in enumerate(plan.uavs)))
    bus = Bus()
    return plan, {u: WorkSharing(u, plan, [4, 9], FakeClient(bus, u), mission_config(plan, i + 1))
                  for i, u in enumerate((4, 9))}


def test_a_disc_by_a_cut_is_someones_even_when_both_neighbours_misplace_it():
    """Each drone places a disc with its own estimate (1-2 m off): a disc by the cut between
    two drones' lanes, seen by each up to 0.9 m towards the other's lane, was nobody's (full
    stack, seeds 8 and 9, session 13).  Within the band both may take it; beyond, the owner."""
    _, ws = cut_fleet()
    for x in (7.0, 8.0, 9.0):  # the true place
        for off in (0.0, 0.5, 0.9):  # drone 4 sees it off towards drone 9's lane, 9 towards 4's
            assert ws[4].mine(x + off, 12.0) or ws[9].mine(x - off, 12.0), (x, off)
    assert ws[4].mine(8.9, 12.0) and ws[9].mine(7.1, 12.0), "both, within the band"
    assert not ws[4].mine(9.2, 12.0) and not ws[9].mine(6.8, 12.0), "beyond it, the owner's"
    assert ws[9].mine(9.2, 12.0) and ws[4].mine(6.8, 12.0)


def test_a_disc_by_a_cut_beside_a_peers_spot_is_still_mine():
    """Only a disc within PEERS_SPOT_M of a peer's spot is taken for it: telling two drones'
    estimates of one disc apart at 3 m left a second disc 2.7 m from the spot to nobody
    (bench/mission.py (b), layout 16, in this session's first try)."""
    _, ws = cut_fleet()
    for e in ws[9].core.hand_over((8.6, 20.0), 1.0):  # drone 9 found it, leaves it for later
        if isinstance(e, Send):
            ws[4].core.receive(e.msg, 1.5)
    assert ws[4].core.views[9].spots, "drone 4 heard of the spot"
    assert not ws[4].mine(8.3, 20.0), "drone 9's spot, seen 0.3 m off"
    assert ws[4].mine(8.6, 17.3), "2.7 m away: another disc, by the cut: mine too"


def test_every_point_of_the_field_is_someones_and_a_peers_lane_beyond_the_band_is_not_mine():
    _, ws = fleet()
    lanes = [(ln.id, ln.start, ln.end) for u in PLAN.uavs for ln in u.lanes]
    owner = {ln.id: ROSTER[i] for i, u in enumerate(PLAN.uavs) for ln in u.lanes}
    for x in range(1, 30, 2):
        for y in range(1, 24, 2):
            says = {u for u, w in ws.items() if w.mine(x, y)}
            assert says, f"({x}, {y}) is nobody's"
            ds = {ln: _seg_dist((x, y), a, b) for ln, a, b in lanes}
            nearest = min(ds.values())
            for u in says:
                own_d = min(d for ln, d in ds.items() if owner[ln] == u)
                assert own_d - nearest <= CUT_BAND_M + 1e-9, (x, y, u)


def test_a_drone_that_finished_claims_lanes_and_flies_them():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    step_all(ws, states, 0.0)
    for ln in PLAN.uavs[2].lanes:  # drone 9 flew all of its lanes
        ws[9].commands([LaneDone(ln.id)], 1.0)
    got = {}
    for k in range(2, 8):
        for u, (work, more, _delegate) in step_all(ws, states, float(k)).items():
            got[u] = work or got.get(u)
    assert any(isinstance(x, Claim) and x.claimer == 9 for x in bus.sent)
    new = [ln.id for ln in got[9].lanes]
    victim = 4 if any(ln.id in new for ln in PLAN.uavs[0].lanes) else 7
    assert new and set(new) <= {ln.id for ln in PLAN.for_uav(ROSTER.index(victim) + 1).lanes}
    assert not set(new) & {ln.id for ln in got[victim].lanes}, "a lane with two owners"
    assert (9, "work_taken", {"peer": victim, "lanes": new}) in bus.events
    assert (victim, "work_given", {"peer": 9, "lanes": new}) in bus.events
    mid = [(a + b) / 2 for a, b in zip(PLAN.lane(new[0]).start, PLAN.lane(new[0]).end)]
    assert ws[9].mine(*mid) and not ws[victim].mine(*mid)


def test_a_lost_drone_is_shared_out_once_and_a_retired_one_claims_nothing():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    step_all(ws, states, 0.0)
    view = m.FleetView(uav=0, stamp_s=0.0, members=[
        m.MemberView(uav=u, status="lost" if u == 9 else "alive") for u in ROSTER])
    for u in (4, 7):
        ws[u].client.view = view
    out = [step_all({u: ws[u] for u in (4, 7)}, states, 1.0 + k) for k in range(3)]
    adopts = [x for x in bus.sent if isinstance(x, Adopt)]
    assert {a.uav for a in adopts} == {4, 7} and all(a.lost == 9 for a in adopts)
    assert len(adopts) == 2, "peer_lost once per drone, not once per view"
    lanes9 = {ln.id for ln in PLAN.uavs[2].lanes}
    work = {u: next(o[u][0] for o in out if o[u][0] is not None) for u in (4, 7)}
    taken = {u: {ln.id for ln in w.lanes} & lanes9 for u, w in work.items()}
    assert taken[4] | taken[7] == lanes9 and not taken[4] & taken[7]
    assert {(u, k) for u, k, _d in bus.events} == {(4, "work_adopted"), (7, "work_adopted")}
    ws[7].core.own.clear()
    n = len(bus.sent)
    ws[7].inputs(fsm.MissionState(mode="go_home"), (0.0, 0.0, 3.0), 9.0)
    assert not [x for x in bus.sent[n:] if isinstance(x, Claim)]
    assert [x for x in bus.sent[n:] if isinstance(x, Progress) and x.uav == 7 and x.retired]
    assert ws[7].core.retired, "retired once, for good"


def worker_view(down: set[int]) -> m.FleetView:
    """Every daemon up; the workers of ``down`` not alive."""
    return m.FleetView(uav=0, stamp_s=0.0, members=[
        m.MemberView(uav=u, status="alive", worker_alive=u not in down) for u in ROSTER])


def run(ws, states, views, t0: float, t1: float, dt: float = 0.5):
    """Step the drones of ``ws`` from t0 to t1 with ``views(t)`` as every daemon's fleet view;
    the newest WorkUpdate per drone."""
    got, t = {}, t0
    while t <= t1 + 1e-9:
        for w in ws.values():
            w.client.view = views(t)
        for u, (work, _more, _d) in step_all(ws, states, t).items():
            got[u] = work or got.get(u)
        t += dt
    return got


def test_a_worker_gone_for_less_than_the_grace_period_is_not_lost():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    survivors = {u: ws[u] for u in (4, 7)}
    # 9's worker seen, then gone for 4.5 s (a restart by the service manager), then back
    run(survivors, states, lambda t: worker_view({9} if 1.0 <= t < 5.5 else set()), 0.0, 12.0)
    assert not [x for x in bus.sent if isinstance(x, Adopt)]
    assert all(9 in w.core.live for w in survivors.values())
    assert not bus.events


def test_a_worker_gone_past_the_grace_period_is_lost_once():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    survivors = {u: ws[u] for u in (4, 7)}
    got = run(survivors, states, lambda t: worker_view({9} if t >= 1.0 else set()), 0.0, 15.0)
    adopts = [x for x in bus.sent if isinstance(x, Adopt)]
    assert sorted(a.uav for a in adopts) == [4, 7] and all(a.lost == 9 for a in adopts)
    assert all(9 not in survivors[u].core.live for u in (4, 7))
    lanes9 = {ln.id for ln in PLAN.uavs[2].lanes}
    taken = {u: {ln.id for ln in got[u].lanes} & lanes9 for u in (4, 7)}
    assert taken[4] | taken[7] == lanes9 and not taken[4] & taken[7]
    assert [(u, k) for u, k, _d in bus.events] in ([(4, "work_adopted"), (7, "work_adopted")],
                                                   [(7, "work_adopted"), (4, "work_adopted")])


def test_the_grace_period_counts_from_the_first_view_without_the_worker():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    w4 = {4: ws[4]}
    run(w4, states, lambda t: worker_view({9} if t >= 1.0 else set()), 0.0, 5.5)
    assert 9 in ws[4].core.live, "4.5 s without its worker"
    run(w4, states, lambda t: worker_view({9}), 6.0, 6.0)
    assert 9 not in ws[4].core.live


def test_a_worker_never_seen_alive_is_not_lost():
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    run({4: ws[4]}, states, lambda t: worker_view({9}), 0.0, 20.0)
    assert 9 in ws[4].core.live and not [x for x in bus.sent if isinstance(x, Adopt)]


def restart(bus, ws, uav: int, epoch: int) -> WorkSharing:
    i = ROSTER.index(uav)
    bus.clients.pop(uav)
    ws[uav] = WorkSharing(uav, PLAN, ROSTER, FakeClient(bus, uav), mission_config(PLAN, i + 1),
                          epoch=epoch, rejoin=True)
    return ws[uav]


def check_restart(slow: bool):
    """9's worker restarts (slow: past the grace period, so the others adopted its lanes first);
    it starts empty with a new epoch, its plan lanes end with exactly one owner each."""
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    for w in ws.values():
        w.client.view = worker_view(set())
    step_all(ws, states, 0.0)
    old = ws.pop(9)
    back_at = 9.0 if slow else 3.0
    run(ws, states, lambda t: worker_view({9}), 1.0, back_at - 0.5)
    assert (9 in ws[4].core.live) is not slow
    new = restart(bus, ws, 9, epoch=old.core.epoch + 1)
    assert new.core.own == [] and new.core.epoch > old.core.epoch
    run(ws, states, lambda t: worker_view(set()), back_at, back_at + 6.0)
    lanes9 = [ln.id for ln in PLAN.uavs[2].lanes]
    own = owners(ws)
    assert all(len(own.get(ln, [])) == 1 for ln in lanes9), own
    assert all(len(v) == 1 for v in own.values()), "a lane with two owners"
    plan_lanes = {ln.id for u in PLAN.uavs for ln in u.lanes}
    assert set(own) == plan_lanes, "a lane nobody owns"
    assert all(9 in w.core.live and 9 in w.core.rejoined for u, w in ws.items() if u != 9)
    return bus, ws


def test_a_worker_restarted_within_the_grace_period_starts_empty_and_its_lanes_are_covered():
    bus, ws = check_restart(slow=False)
    assert [x for x in bus.sent if isinstance(x, Progress) and x.uav == 9 and x.rejoined]


def test_a_worker_restarted_past_the_grace_period_starts_empty_and_its_lanes_are_covered():
    check_restart(slow=True)


def test_a_restarted_worker_claims_work_from_the_busiest_peer():
    bus, ws = check_restart(slow=False)
    claims = [x for x in bus.sent if isinstance(x, Claim) and x.claimer == 9]
    assert claims and ws[9].core.own, "it took work like a drone that finished its area"
    assert not set(ws[9].core.own) & {ln for u in (4, 7) for ln in ws[u].core.own}


def view(down: set[int], attached_s: float, attaches: int, detached_s: float = 0.0
         ) -> m.FleetView:
    """Every daemon's view, with the attachment of its own worker as given."""
    return msgspec.structs.replace(worker_view(down), worker_attached_mono_s=attached_s,
                                   worker_attaches=attaches, worker_detached_s=detached_s)


def detachable_9():
    bus, ws = fleet()
    bus.clients.pop(9)
    ws[9] = WorkSharing(9, PLAN, ROSTER, FakeClient(bus, 9), mission_config(PLAN, 3), epoch=5,
                        started_mono_s=0.2)
    return bus, ws


def test_a_worker_detached_and_back_rejoins_and_its_lanes_end_with_one_owner_each():
    """9's worker hangs (SIGSTOP) for 9 s with its daemon up: the others see its worker gone
    past the grace period and adopt its lanes; when it resumes, its daemon shows a second
    attachment, so it rejoins (no lanes, next epoch) instead of flying the adopted lanes."""
    bus, ws = detachable_9()
    i9 = ROSTER.index(9)
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}

    run(ws, states, lambda t: view(set(), 0.5, 1), 0.0, 1.0)
    assert ws[9].counts["rejoins"] == 0 and ws[9].core.own, "its own attachment is no detach"
    others = {u: ws[u] for u in (4, 7)}
    run(others, states, lambda t: view({9}, 0.5, 1), 1.5, 10.0)  # 9 hung: it steps no more
    assert all(9 not in w.core.live for w in others.values()), "taken for lost"
    ws[9].client.view = view(set(), 10.4, 2, detached_s=9.3)  # resumed, and attached again
    work, _more, _d = ws[9].inputs(states[9], (0.0, 0.0, 3.0), 10.5)
    assert work is not None and work.lanes == (), "the FSM drops the lanes it was flying"
    assert ws[9].counts["rejoins"] == 1 and ws[9].core.epoch == 6 and ws[9].core.rejoin
    run(ws, states, lambda t: view(set(), 10.4, 2, detached_s=9.3), 11.0, 16.0)
    assert ws[9].counts["rejoins"] == 1, "once per attachment"
    assert [x for x in bus.sent if isinstance(x, Progress) and x.uav == 9 and x.rejoined]
    lanes9 = {ln.id for ln in PLAN.uavs[i9].lanes}
    own = owners(ws)
    assert all(len(v) == 1 for v in own.values()), f"a lane with two owners: {own}"
    assert set(own) >= lanes9, "a lane of 9's nobody owns"
    assert (9, "work_rejoined") in [(u, k) for u, k, _d in bus.events]
    # what it holds now it claimed from a peer (a transfer), after it rejoined
    assert not ws[9].core.own or any(isinstance(x, Claim) and x.claimer == 9 for x in bus.sent)


def test_a_retired_worker_detached_and_back_stays_retired():
    bus, ws = detachable_9()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    states[9] = fsm.MissionState(mode="go_home")
    views = [view(set(), 0.5, 1), view(set(), 8.0, 2, detached_s=7.0)]
    run(ws, states, lambda t: views[t >= 3.0], 0.0, 5.0)
    assert ws[9].core.retired and ws[9].counts["rejoins"] == 0 and ws[9].core.epoch == 5


def test_a_detachment_too_short_for_any_grace_period_keeps_the_lanes():
    bus, ws = detachable_9()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    mine = list(ws[9].core.own)
    views = [view(set(), 0.5, 1), view(set(), 3.2, 2, detached_s=2.0)]
    run(ws, states, lambda t: views[t >= 3.0], 0.0, 6.0)
    assert ws[9].counts["rejoins"] == 0 and ws[9].core.epoch == 5 and ws[9].core.own == mine
    assert not [x for x in bus.sent if isinstance(x, Progress) and x.rejoined]


def test_a_worker_whose_daemon_restarted_rejoins():
    """The daemon restarted under a running worker: it counts attachments from one again, and
    its peers saw the drone's liveliness go (lost at once, no grace period)."""
    bus, ws = detachable_9()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    views = [view(set(), 0.5, 1), view(set(), 4.0, 1)]
    run(ws, states, lambda t: views[t >= 3.0], 0.0, 6.0)
    assert ws[9].counts["rejoins"] == 1 and ws[9].core.rejoin and ws[9].core.epoch == 6
    assert (9, "work_rejoined") in [(u, k) for u, k, _d in bus.events]


def partition_views(side: dict[int, int]) -> dict[int, m.FleetView]:
    """Each daemon's view across a partition (uav -> side): the other sides lost."""
    def near(a: int, b: int) -> bool:
        return side.get(a, 0) == side.get(b, 0)

    return {me: m.FleetView(uav=me, stamp_s=0.0, members=[
        m.MemberView(uav=u, status="alive" if near(u, me) else "lost", worker_alive=near(u, me))
        for u in ROSTER]) for me in ROSTER}


def run_partition(bus, ws, states, side: dict[int, int], t0: float, t1: float, dt: float = 0.5):
    bus.side = dict(side)
    views = partition_views(side)
    t = t0
    while t <= t1 + 1e-9:
        for u, w in ws.items():
            w.client.view = views[u]
        step_all(ws, states, t)
        t += dt


def check_partition(seconds: float):
    """1 | 2 for ``seconds``, then healed: every lane ends with exactly one owner."""
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    run_partition(bus, ws, states, {}, 0.0, 1.0)
    lanes9 = {ln.id for ln in PLAN.uavs[2].lanes}
    run_partition(bus, ws, states, {9: 1}, 1.5, 1.5 + seconds)
    during = {u: set(w.core.own) for u, w in ws.items()}
    run_partition(bus, ws, states, {}, 2.0 + seconds, 12.0 + seconds)
    own = owners(ws)
    assert all(len(v) == 1 for v in own.values()), f"a lane with two owners: {own}"
    assert set(own) == {ln.id for u in PLAN.uavs for ln in u.lanes}, "a lane nobody owns"
    assert ws[9].counts["rejoins"] == 1 and ws[9].core.rejoin, "the cut-off drone rejoined"
    assert ws[4].counts["rejoins"] == ws[7].counts["rejoins"] == 0, "the majority did not"
    return bus, ws, during, lanes9


def test_a_drone_cut_off_from_the_majority_takes_no_lanes_and_rejoins_when_it_heals():
    bus, ws, during, lanes9 = check_partition(10.0)
    assert during[9] <= lanes9, "the cut-off drone adopted lanes of the majority"
    assert lanes9 <= during[4] | during[7], "the majority shared out the cut-off drone's lanes"


def test_a_drone_alone_past_the_minority_wait_adopts_and_still_rejoins_when_it_heals():
    bus, ws, during, lanes9 = check_partition(65.0)
    assert during[9] > lanes9, "alone for longer than the wait: it takes the others' lanes"


def test_three_drones_each_alone_past_the_wait_end_with_one_owner_per_lane():
    """1 | 1 | 1 for 65 s: each takes the others for lost and adopts everything; healed, the
    first told it was lost rejoin (which withdraws what they said of the others), and the
    lanes end with one owner each."""
    bus, ws = fleet()
    states = {u: fsm.MissionState(mode="search") for u in ROSTER}
    run_partition(bus, ws, states, {}, 0.0, 1.0)
    run_partition(bus, ws, states, {4: 1, 7: 2, 9: 3}, 1.5, 66.5)
    run_partition(bus, ws, states, {}, 67.0, 80.0)
    assert 1 <= sum(w.counts["rejoins"] for w in ws.values()) <= 3
    own = owners(ws)
    assert all(len(v) == 1 for v in own.values()), f"a lane with two owners: {own}"
    assert set(own) == {ln.id for u in PLAN.uavs for ln in u.lanes}, "a lane nobody owns"


def test_a_disc_at_a_spot_a_peer_holds_is_not_mine_to_pick_on_the_way_a_disc_beside_it_is():
    bus, ws = fleet()
    lane = PLAN.uavs[0].lanes[2]
    disc = ((lane.start[0] + lane.end[0]) / 2, (lane.start[1] + lane.end[1]) / 2)
    assert ws[4].mine(*disc), "in drone 4's area"
    ws[4].core.hand_over(disc, 1.0)  # drone 4 leaves it for later ...
    sid = next(ln for ln in ws[4].core.own if ln >= 4 * 1_000_000)
    claim = Claim(7, 0, 4, ws[4].core.version, (sid,))
    ws[4].core.receive(claim, 2.0)  # ... and grants it to drone 7
    assert sid not in ws[4].core.own and ws[4].core.given_to[sid] == 7
    assert not ws[4].mine(*disc), "granted to a live peer: drone 7 collects it"
    assert not ws[4].mine(disc[0] + 0.3, disc[1]), "the same disc, a noisy estimate"
    assert ws[4].mine(disc[0] + 2.0, disc[1]) or ws[4].mine(disc[0] - 2.0, disc[1]), \
        "a disc 2 m away (discs lie at least 2 m apart) is another one, still mine"
    ws[4].core.peer_lost(7, 3.0)
    assert ws[4].mine(*disc), "drone 7 lost: its spots are nobody's to skip"
