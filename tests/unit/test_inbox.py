"""The daemon's inbox (fleet/peer/inbox.py): offers never wait, and past its bounds (items or
payload bytes) an offer is dropped and counted."""

from __future__ import annotations

from fleet.peer.inbox import Inbox


def test_offers_wake_the_owner_in_order():
    box = Inbox()
    assert box.wait_get(0.01) is None
    assert box.offer("uav", "k/event", b"e1") and box.offer("uav", "k/event", b"e2")
    assert [box.wait_get(0.05).payload for _ in range(2)] == [b"e1", b"e2"]
    assert box.statistics() == {"received": 2, "dropped": 0, "queued": 0}


def test_an_offer_past_the_bounds_is_dropped_and_counted():
    box = Inbox(maxsize=2, max_bytes=1 << 20)
    assert box.offer("uav", "k", b"1") and box.offer("uav", "k", b"2")
    assert not box.offer("uav", "k", b"3")
    assert box.statistics() == {"received": 2, "dropped": 1, "queued": 2}
    box.wait_get(0)
    assert box.offer("uav", "k", b"4")  # room again once the owner took one
    small = Inbox(max_bytes=10)
    assert small.offer("uav", "kk", b"12345678")
    assert not small.offer("uav", "kk", b"x")  # the bytes waiting count
    small.wait_get(0)
    assert small.offer("uav", "kk", b"x")
