"""The worker's sharing glue (fleet.worker.sharing) with an in-memory bus for the daemons."""

from __future__ import annotations

from fleet import messages as m
from fleet.mission import fsm
from fleet.mission.commands import LaneDone
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan, mission_config
from fleet.mission.sharing_messages import Adopt, Claim, Progress
from fleet.worker.sharing import WorkSharing

PLAN = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)],
                                 rectangle(15, 2.5, 4, 4)), 3)
ROSTER = [4, 7, 9]  # real ids need not be the plan's 1..n


class Bus:
    def __init__(self):
        self.clients: dict[int, "FakeClient"] = {}
        self.sent: list = []
        self.events: list = []


class FakeClient:
    def __init__(self, bus: Bus, uav: int):
        self.bus, self.uav, self.inbox, self.view = bus, uav, [], None
        bus.clients[uav] = self

    def put_work(self, msg):
        self.bus.sent.append(msg)
        for u, c in self.bus.clients.items():
            if u != self.uav:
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
    lane4, lane7 = PLAN.uavs[0].lanes[0], PLAN.uavs[1].lanes[0]
    assert ws[4].mine(*lane4.end) and not ws[4].mine(*lane7.end)
    assert ws[7].mine(*lane7.end) and not ws[9].mine(*lane7.end)
    assert sum(w.mine(*lane7.start) for w in ws.values()) == 1  # a join: one owner still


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
