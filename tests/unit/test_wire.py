"""One wire layer: every fleet message in ``fleet.wire``, one codec, and the identity and replay
checks (``fleet.wire.checks``) that every family gets, in the daemon's intake and in the lease
core alike."""

from __future__ import annotations

import inspect
import logging

import msgspec
import pytest

from fleet.clock import HybridClock
from fleet.errors import DecodeError
from fleet.keys import Keys
from fleet.peer.intake import Intake
from fleet.wire import codec, messages as m, work as sm, zone as zm
from fleet.wire.checks import HLC_ORDERED, WALL_ORDERED, Freshness, speaker

WALL = 1.8e9
K = Keys("t")


def _tagged(module) -> list[type]:
    return [c for _n, c in inspect.getmembers(module, inspect.isclass)
            if c.__module__ == module.__name__ and issubclass(c, msgspec.Struct)
            and c.__struct_config__.tag is not None]


def _hlc(wall_s: float = WALL) -> int:
    return HybridClock().now(wall_s).pack()


def test_every_family_decodes_through_the_one_codec_with_the_same_error_kinds():
    ref = zm.ReqRef(_hlc(), 2)
    samples = [m.Telemetry(uav=2, stamp_s=WALL), m.Event(uav=2, stamp_s=WALL, kind="x"),
               zm.Ask("drop", 2, 1, ref.stamp, ref, 1), zm.Clear("drop", 0, 0, ref.stamp, 3),
               sm.Progress(2, 5, 1, 1, (1, 2)), sm.Claim(3, 5, 2, 1, (2,))]
    for msg in samples:
        kind = (zm.ZoneMsg if type(msg) in HLC_ORDERED or type(msg) is zm.Clear
                else sm.Message if type(msg) in (sm.Progress, sm.Claim) else type(msg))
        assert codec.decode(codec.encode(msg), kind) == msg
    assert zm.decode(zm.encode(samples[2])) == samples[2]
    assert sm.decode(sm.encode(samples[4])) == samples[4]
    for decode in (lambda b: m.decode(b, m.Telemetry), zm.decode, sm.decode):
        with pytest.raises(DecodeError) as bad:
            decode(b"\xc1")
        assert bad.value.kind == "bad_payload"
        with pytest.raises(DecodeError) as wrong:
            decode(msgspec.msgpack.encode({"type": "nothing of ours", "uav": "x"}))
        assert wrong.value.kind == "wrong_schema"


def test_every_message_that_crosses_the_fleet_names_who_it_speaks_for():
    # the local interface's messages speak for the socket's own worker (no uav); every other
    # tagged message of every family says which drone (or 0, the operator) it speaks for
    local = {m.LeaseRequest, m.LeaseUpdate, m.WorkerAck, m.WorkerReport, m.WorkerEvent,
             m.ZoneView, m.MemberView, m.Msg}  # (Msg: their common base)
    fleetwide = [c for mod in (m, zm, sm) for c in _tagged(mod) if c not in local]
    assert {c.__name__ for c in fleetwide} >= {
        "Telemetry", "Event", "FleetView", "Command", "CommandAck", "Ask", "Vote", "Held",
        "Released", "Yielded", "Clear", "Progress", "Claim", "ClaimReply", "Adopt"}
    ref = zm.ReqRef(_hlc(), 2)
    assert speaker(sm.Claim(claimer=3, epoch=1, victim=2, victim_version=1, lanes=())) == 3
    assert speaker(sm.ClaimReply(victim=2, version=1, claimer=3, lanes=(), accepted=True)) == 2
    assert speaker(sm.Adopt(uav=3, lost=2, base_version=1, base=())) == 3
    assert speaker(m.Command(verb="hold", stamp_s=WALL, uav=2)) == 0  # for 2, from the operator
    assert speaker(zm.Vote("drop", 3, 1, ref.stamp, 2, 1, ref, True, "granted")) == 3
    assert speaker(m.Telemetry(uav=2, stamp_s=WALL)) == 2
    assert all("uav" in c.__struct_fields__ or c in (sm.Claim, sm.ClaimReply, m.Command)
               for c in fleetwide)
    assert speaker(m.WorkerEvent(stamp_s=WALL, kind="x")) is None
    assert speaker(m.WorkerAck(cmd_id="c", verb="hold", result="accepted")) is None


def test_freshness_orders_each_kind_by_its_own_counter():
    f = Freshness([1, 2, 3], max_ahead_s=0.5)
    s1 = _hlc(WALL)
    ref = zm.ReqRef(s1, 2)
    ask = zm.Ask("drop", 2, 1, s1, ref, 1)
    assert f.check(ask, 2, WALL) is None
    assert f.check(ask, 2, WALL) == "replay"  # the same stamp again
    assert f.check(zm.Ask("drop", 2, 1, s1 + 1, ref, 2), 2, WALL) is None
    assert f.check(zm.Released("drop", 2, 1, s1, ref), 2, WALL) is None  # its own kind's counter
    ahead = _hlc(WALL + 3600)  # an hour ahead
    assert f.check(zm.Ask("drop", 3, 1, ahead, zm.ReqRef(ahead, 3), 1), 3, WALL) == "future"

    p = sm.Progress(2, 100, 1, 7, (1,))
    assert f.check(p, 2, WALL) is None
    assert f.check(p, 2, WALL) == "replay"
    assert f.check(sm.Progress(2, 100, 1, 6, (1,)), 2, WALL) == "replay"
    assert f.check(sm.Progress(2, 101, 0, 1, ()), 2, WALL) is None  # a restart: a new epoch

    t = m.Telemetry(uav=2, stamp_s=WALL)
    assert f.check(t, 2, WALL) is None
    assert f.check(t, 2, WALL) is None  # a wall stamp is a clock: equal passes
    assert f.check(m.Telemetry(uav=2, stamp_s=WALL - 1), 2, WALL) == "replay"
    assert f.check(m.Telemetry(uav=3, stamp_s=WALL - 1), 3, WALL) is None  # per sender
    assert f.check(sm.Claim(3, 1, 2, 1, ()), 3, WALL) is None  # no order: always fresh
    assert f.check(sm.Claim(3, 1, 2, 1, ()), 3, WALL) is None
    assert WALL_ORDERED >= {m.Telemetry, m.Event, m.FleetView}


def test_freshness_remembers_no_stranger():
    f = Freshness([1, 2])
    for u in range(100, 1100):
        assert f.check(m.Telemetry(uav=u, stamp_s=WALL), u, WALL) is None
    assert len(f._last) == 0


def test_the_daemons_intake_counts_replays_of_every_family():
    it = Intake(K, [1, 2, 3], b"k" * 32, logging.getLogger("fleet.test"), me=1)
    tel = m.encode(m.Telemetry(uav=2, stamp_s=WALL))
    old_tel = m.encode(m.Telemetry(uav=2, stamp_s=WALL - 10))
    ev = m.encode(m.Event(uav=2, stamp_s=WALL, kind="x"))
    old_ev = m.encode(m.Event(uav=2, stamp_s=WALL - 10, kind="x"))
    prog = sm.encode(sm.Progress(2, 100, 1, 7, (1,)))
    for key, payload in ((K.uav(2, "telemetry"), tel), (K.uav(2, "event"), ev),
                         (K.uav(2, "work"), prog)):
        assert it.accept(key, payload, WALL) is not None
    assert it.accept(K.uav(2, "telemetry"), tel, WALL) is not None  # the same clock reading
    assert it.accept(K.uav(2, "telemetry"), old_tel, WALL) is None
    assert it.accept(K.uav(2, "event"), old_ev, WALL) is None
    assert it.accept(K.uav(2, "work"), prog, WALL) is None
    assert dict(it.counts) == {"telemetry/replay": 1, "event/replay": 1, "work/replay": 1}
    assert it.accepted == {"telemetry": 2, "event": 1, "work": 1}
