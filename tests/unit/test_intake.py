import logging

from fleet.wire import messages as m
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.peer.intake import Intake

KEY = b"k" * 32
K = Keys("t")


def intake():
    return Intake(K, [1, 2, 3], KEY, logging.getLogger("fleet.test"), me=1)


def test_good_messages_are_accepted():
    it = intake()
    f = StateEncoder(2, KEY, 1.8e9).encode(CompactState(2, 3), 1.8e9)
    assert it.accept(K.uav(2, "state"), f, 1.8e9).msg.state == 3
    tel = m.encode(m.Telemetry(uav=3, stamp_s=1.0))
    assert it.accept(K.uav(3, "telemetry"), tel, 1.8e9).msg.uav == 3
    cmd = m.encode(m.Command(verb="hold", stamp_s=1.0))
    assert it.accept(K.command("hold"), cmd, 1.8e9).msg.verb == "hold"
    assert not it.counts


def test_each_bad_kind_is_counted_and_logged_once_per_sender(caplog):
    it = intake()
    tel_of_2 = m.encode(m.Telemetry(uav=2, stamp_s=1.0))
    cases = [
        (K.uav(2, "state"), b"\x00\x01garbage", "state/not_mavlink"),
        (K.uav(9, "state"), b"x", "state/unknown_uav"),
        (K.uav("abc", "telemetry"), b"x", "telemetry/unknown_uav"),
        (K.uav(2, "telemetry"), b"\xc1", "telemetry/bad_payload"),
        (K.uav(2, "telemetry"), m.encode(m.Event(uav=2, stamp_s=0, kind="x")),
         "telemetry/wrong_schema"),
        (K.uav(3, "telemetry"), tel_of_2, "telemetry/id_mismatch"),
        (K.uav(2, "event"), b"\xde", "event/bad_payload"),
        (K.uav(2, "nonsense"), b"", "other/bad_key"),  # an unknown family counts as other
        (K.command("hold"), m.encode(m.Command(verb="abort", stamp_s=0)), "command/id_mismatch"),
        ("fleet/t/strange", b"", "other/bad_key"),
        (K.uav(1, "telemetry"), m.encode(m.Telemetry(uav=1, stamp_s=0)), "telemetry/spoofed"),
    ]
    with caplog.at_level(logging.WARNING, logger="fleet.test"):
        for _ in range(3):
            for key, payload, _kind in cases:
                assert it.accept(key, payload, 1.8e9) is None
    expected = {}
    for _k, _p, kind in cases:
        expected[kind] = expected.get(kind, 0) + 3
    assert dict(it.counts) == expected
    assert len(caplog.records) == len(cases)  # once per kind and sender, not per message
