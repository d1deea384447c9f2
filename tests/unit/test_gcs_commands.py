"""Operator commands, pure parts: the worker's judgement, the daemon's command desk (applied
once per id, every copy answered, timeouts) and the ground station's alerts."""

from __future__ import annotations

from types import SimpleNamespace

import msgspec

from fleet.wire import messages as m
from fleet.gcs.alerts import Alerts
from fleet.mission import fsm
from fleet.peer.commands import WORKER_ANSWER_S, CommandDesk
from fleet.worker.operator import judge


def state(mode: str, **kw) -> fsm.MissionState:
    return msgspec.structs.replace(fsm.MissionState(), mode=mode, **kw)


def test_judge_answers_each_verb_in_each_state():
    assert judge("start", None, waiting_start=True) == ("accepted", "arming and taking off")
    assert judge("hold", None, waiting_start=True) == ("not_applicable", "waiting for start")
    assert judge("start", state("search"))[0] == "not_applicable"
    assert judge("hold", state("search")) == ("accepted", "")
    assert judge("hold", state("hold", held="search")) == ("not_applicable", "already holding")
    assert judge("resume", state("hold", held="search")) == ("accepted", "back to search")
    assert judge("resume", state("search"))[0] == "not_applicable"
    assert judge("go_home", state("drop", has_lease=True)) == ("accepted",
                                                              "after leaving the drop zone")
    assert judge("go_home", state("hold", held="search"), offboard=False)[0] == "refused"
    refused = judge("land", state("drop", has_lease=True))
    assert refused == ("refused", "holding the drop-zone lease: land once out of the zone")
    assert judge("land", state("search")) == ("accepted", "landing where it is")
    assert judge("abort", state("done")) == ("not_applicable", "landed: mission over")
    assert judge("fly", state("search")) == ("refused", "unknown verb 'fly'")


def test_fsm_lands_on_an_operator_land_and_ends_done():
    from fleet.mission.commands import Inputs, Land

    cfg = fsm.MissionConfig(wait_xy=(0, 0), drop_xy=(0, 0), home_xy=(0, 0))
    s, out = fsm.step(state("search"), Inputs(pos=(1.0, 1.0, 3.0), operator="land"), 1.0, cfg)
    assert s.mode == "land" and any(isinstance(c, Land) for c in out)
    s, _ = fsm.step(s, Inputs(pos=(1.0, 1.0, 0.0), landed=True), 2.0, cfg)
    assert s.mode == "done"


class Desk:
    def __init__(self):
        self.acks, self.forwarded, self.bad = [], [], []
        self.desk = CommandDesk(1, self.acks.append, self.forwarded.append, lambda: 100.0)

    def cmd(self, verb="hold", cid="a", alive=True, now=0.0, **kw):
        c = m.Command(verb=verb, stamp_s=0.0, cmd_id=cid, **kw)
        self.desk.on_command(c, m.encode(c), alive, m.MissionState.SEARCH, now)

    def worker(self, cid="a", result="accepted", why=""):
        wa = m.WorkerAck(cmd_id=cid, verb="hold", result=result, why=why)
        self.desk.on_worker_ack(m.encode(wa), lambda *a: self.bad.append(a))


def test_desk_applies_an_id_once_and_answers_every_copy():
    d = Desk()
    d.cmd()
    d.cmd()  # a copy while the worker has not answered: nothing
    assert len(d.forwarded) == 1 and d.acks == []
    d.worker()
    assert [(a.result, a.duplicate) for a in d.acks] == [("accepted", False)]
    d.cmd()
    d.cmd()
    assert len(d.forwarded) == 1  # never applied again
    assert [(a.result, a.duplicate) for a in d.acks] == [("accepted", False), ("accepted", True),
                                                         ("accepted", True)]
    assert d.desk.statistics()["commands.duplicates"] == 3


def test_desk_addresses_timeouts_and_no_worker():
    d = Desk()
    d.cmd(cid="x", uav=2)
    d.cmd(cid="y", uavs=[2, 3])
    assert d.forwarded == [] and d.acks == []  # not ours
    d.cmd(cid="n", alive=False)
    assert (d.acks[-1].result, d.acks[-1].why) == ("not_applicable", "no worker attached")
    d.cmd(cid="t", uavs=[1, 3], now=1.0)
    d.desk.tick(1.0 + WORKER_ANSWER_S - 0.1, 3)
    assert d.acks[-1].cmd_id == "n"
    d.desk.tick(1.0 + WORKER_ANSWER_S, 3)
    assert (d.acks[-1].cmd_id, d.acks[-1].result) == ("t", "refused")
    d.worker("t")  # too late: already answered
    assert d.desk.counts["late_worker_acks"] == 1 and len(d.acks) == 2
    d.worker("z", result="maybe")
    assert d.bad and d.bad[-1][1] == "wrong_schema"
    d.cmd(cid="w")
    d.desk.worker_lost(0)
    assert (d.acks[-1].cmd_id, d.acks[-1].why) == ("w", "worker lost")
    d.cmd(cid="")  # no id: forwarded each time, never answered
    d.cmd(cid="")
    assert len(d.acks) == 3 and d.forwarded[-2:] == [d.forwarded[-1]] * 2


def drone(uav, status="alive", worker=True, batt=80.0, bad=None):
    return {"uav": uav, "status": status, "worker_alive": worker, "battery_pct": batt,
            "bad_input": bad or {}, "age_s": 0.1}


def test_alerts_for_links_workers_battery_bad_input_and_commands():
    a = Alerts([1, 2], low_battery_pct=25.0, ack_deadline_s=3.0)
    a.on_drone(drone(1), 0.0)
    a.on_drone(drone(2), 0.0)
    assert a.recent() == []
    a.on_drone(drone(1, "stale"), 1.0)
    a.on_drone(drone(1, "lost"), 2.0)
    a.on_drone(drone(2, worker=False, batt=20.0, bad={"state/bad_signature": 3}), 2.0)
    a.on_drone(drone(2, worker=False, batt=19.0, bad={"state/bad_signature": 3}), 2.5)
    kinds = [(x["kind"], x["uav"]) for x in a.recent()]
    assert kinds == [("drone_stale", 1), ("drone_lost", 1), ("worker_lost", 2),
                     ("bad_input", 2), ("low_battery", 2)]
    a.on_command("hold", "c1", [1, 2], 10.0)
    a.on_ack(m.CommandAck(uav=2, cmd_id="c1", verb="hold", result="refused", stamp_s=10.1,
                          why="no"), 10.1)
    a.tick(12.9)
    assert a.recent()[-1]["kind"] == "command_refused"
    a.tick(13.0)
    assert (a.recent()[-1]["kind"], a.recent()[-1]["uav"]) == ("command_unanswered", 1)
    a.on_command("zone_clear", "z1", [], 14.0)
    a.on_ack(m.CommandAck(uav=2, cmd_id="z1", verb="zone_clear", result="accepted",
                          stamp_s=14.0), 14.0)
    assert [x["kind"] for x in a.recent()].count("zone_override") == 1
    a.on_event(SimpleNamespace(kind="worker_lost", uav=1, text="worker process gone"), 15.0)
    assert a.recent()[-1]["kind"] == "worker_lost"
