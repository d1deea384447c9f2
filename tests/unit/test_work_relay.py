"""The work-sharing relay's checks, without a network: the intake's ``work`` family (peer
messages) and :class:`fleet.peer.work.WorkRelay` (the worker's messages)."""

from __future__ import annotations

import logging
from types import SimpleNamespace

from fleet.wire import messages as m
from fleet.keys import Keys
from fleet.wire import work as sm
from fleet.wire.checks import speaker
from fleet.peer.inbox import Item
from fleet.peer.intake import Intake
from fleet.peer.work import WorkRelay

K = Keys("t")
PROGRESS_2 = sm.Progress(2, 0, 3, 7, (4, 5))
CLAIM_3 = sm.Claim(3, 0, 1, 0, (2,))
REPLY_2 = sm.ClaimReply(2, 4, 3, (5,), True)
ADOPT_3 = sm.Adopt(3, 2, 3, (4, 5))


def intake():
    return Intake(K, [1, 2, 3], b"k" * 32, logging.getLogger("fleet.test"), me=1)


def test_sender_is_the_drone_each_message_speaks_for():
    assert [speaker(x) for x in (PROGRESS_2, CLAIM_3, REPLY_2, ADOPT_3)] == [2, 3, 2, 3]


def test_peer_messages_are_accepted_only_from_their_senders_key(caplog):
    it = intake()
    for msg in (PROGRESS_2, CLAIM_3, REPLY_2, ADOPT_3):
        acc = it.accept(K.uav(speaker(msg), "work"), sm.encode(msg), 1.8e9)
        assert acc is not None and acc.family == "work" and acc.msg == msg
    assert not it.counts
    cases = [
        (K.uav(3, "work"), sm.encode(PROGRESS_2), "work/id_mismatch"),  # 3 speaking for 2
        (K.uav(2, "work"), sm.encode(CLAIM_3), "work/id_mismatch"),
        (K.uav(1, "work"), sm.encode(sm.Progress(1, 0, 0, 1, ())), "work/spoofed"),  # my key
        (K.uav(2, "work"), b"\xc1\x00garbage", "work/bad_payload"),
        (K.uav(2, "work"), m.encode(m.Telemetry(uav=2, stamp_s=0.0)), "work/wrong_schema"),
        (K.uav(9, "work"), sm.encode(PROGRESS_2), "work/unknown_uav"),
    ]
    with caplog.at_level(logging.WARNING, logger="fleet.test"):
        for _ in range(3):
            for key, payload, _kind in cases:
                assert it.accept(key, payload, 1.8e9) is None
    assert dict(it.counts) == {"work/id_mismatch": 6, "work/spoofed": 3, "work/bad_payload": 3,
                               "work/wrong_schema": 3, "work/unknown_uav": 3}
    assert len(caplog.records) == len(cases)  # once per kind and sender


class FakePub:
    def __init__(self):
        self.puts: list[bytes] = []

    def put(self, payload):
        self.puts.append(payload)


class FakeLocal:
    def __init__(self):
        self.puts: list[tuple[str, bytes]] = []

    def put(self, key, payload, **kw):
        self.puts.append((key, payload))


def relay(me=2):
    r = WorkRelay(me, "t")
    r.d = SimpleNamespace(intake=Intake(K, [1, 2, 3], b"k" * 32, logging.getLogger("fleet.test"),
                                        me=me), local=FakeLocal(), families={})
    r._pub = FakePub()
    return r


def test_the_workers_messages_are_published_only_when_they_speak_for_this_drone(caplog):
    r = relay(me=2)
    good = [sm.encode(PROGRESS_2), sm.encode(REPLY_2)]
    bad = [(sm.encode(CLAIM_3), "local/wrong_sender"), (b"\xc1junk", "local/bad_payload"),
           (m.encode(m.Event(uav=2, stamp_s=0.0, kind="x")), "local/wrong_schema")]
    with caplog.at_level(logging.WARNING, logger="fleet.test"):
        for payload in good + [p for p, _ in bad] * 2:
            r.handle(Item("work_local", "local/worker/work", payload, 0.0), 0.0)
    assert r._pub.puts == good  # as they came, and nothing else
    assert dict(r.d.intake.counts) == {kind: 2 for _p, kind in bad}
    assert len(caplog.records) == len(bad)
    assert r.status() == {"work.out": 2}


def test_a_peer_message_goes_to_the_worker_on_the_local_key():
    r = relay(me=1)
    acc = intake().accept(K.uav(2, "work"), sm.encode(PROGRESS_2), 1.8e9)
    r.from_peer(acc, 0.0)
    assert r.d.local.puts == [("local/fleet/work", sm.encode(PROGRESS_2))]
    assert r.status() == {"work.in": 1}
