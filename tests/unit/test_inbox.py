"""The daemon's inbox (fleet/peer/inbox.py): bounded offers, and lazy offers that wait for the
owner's tick instead of waking it."""

from __future__ import annotations

from fleet.peer.inbox import Inbox


def test_a_lazy_offer_does_not_wake_the_owner_and_waits_for_its_tick():
    box = Inbox()
    assert box.offer_lazy("uav", "k/telemetry", b"t1")
    assert box.offer_lazy("uav", "k/telemetry", b"t2")
    assert box.wait_get(0.05) is None  # nothing woke the owner
    assert box.offer("uav", "k/event", b"e")
    assert box.wait_get(0.05).payload == b"e"
    assert [i.payload for i in box.take_lazy()] == [b"t1", b"t2"]
    assert box.take_lazy() == []
    assert box.statistics() == {"received": 3, "dropped": 0, "queued": 0}


def test_lazy_and_woken_offers_share_the_bounds():
    box = Inbox(maxsize=3, max_bytes=1 << 20)
    assert box.offer_lazy("uav", "k", b"1") and box.offer("uav", "k", b"2")
    assert box.offer_lazy("uav", "k", b"3")
    assert not box.offer("uav", "k", b"4") and not box.offer_lazy("uav", "k", b"5")
    assert box.statistics()["dropped"] == 2
    box.take_lazy()
    assert box.offer("uav", "k", b"6")  # room again once the tick took them
    small = Inbox(max_bytes=10)
    assert small.offer_lazy("uav", "kk", b"12345678")
    assert not small.offer("uav", "kk", b"x")  # the bytes waiting lazily count too
    small.take_lazy()
    assert small.offer("uav", "kk", b"x")
