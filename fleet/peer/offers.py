"""The zenoh callbacks of the daemon and the ground station: each copies key and payload out and
offers them to an inbox (or a latest-value slot) without waiting, then returns (STYLE.md point
3); each is direct (:func:`fleet.peer.zconf.direct`), run on zenoh's receiving thread.  And the
big fleet's queued subscriber (:func:`queued`): no Python touches its samples until the owner
drains them."""

from __future__ import annotations

from typing import Iterator

import zenoh

from fleet.peer import zconf
from fleet.peer.inbox import Inbox
from fleet.peer.latest import LatestStates


def sample_offer(inbox: Inbox, tag: str):
    """A zenoh callback that copies key and payload out and offers them (never blocks)."""

    def cb(sample: zenoh.Sample) -> None:
        inbox.offer(tag, str(sample.key_expr), sample.payload.to_bytes())

    return zconf.direct(cb)


def uav_offer(inbox: Inbox, latest: LatestStates):
    """The fleet's ``uav/*/*`` samples as they come: compact states to their latest-value slot,
    telemetry to the inbox without waking the owner (it takes them at its next tick), the rest
    to the inbox."""

    def cb(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.endswith("/state"):
            latest.offer(key, sample.payload.to_bytes())
        elif key.endswith("/telemetry"):
            inbox.offer_lazy("uav", key, sample.payload.to_bytes())
        else:
            inbox.offer("uav", key, sample.payload.to_bytes())

    return zconf.direct(cb)


def queued(session: zenoh.Session, key: str, capacity: int) -> zenoh.Subscriber:
    """A subscriber to the other drones' ``key`` whose samples wait in zenoh's own bounded FIFO
    until the owner thread takes them with :func:`drain` at its tick: no Python runs per sample
    on zenoh's receiving thread, which is what a daemon of a big fleet pays most for
    (docs/real-drones.md, section 10).  Nothing is dropped unseen: a full FIFO holds zenoh's
    receiving thread back (flow control to the sender) until the owner drains it, so every
    sample is still verified, and counted when bad, in the order it came."""
    return session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity),
                                      allowed_origin=zenoh.Locality.REMOTE)


def drain(sub: zenoh.Subscriber | None, limit: int) -> Iterator[tuple[str, bytes]]:
    """(key, payload) of the samples waiting in a :func:`queued` subscriber, oldest first, at
    most ``limit`` of them (the owner's other work waits for no longer than that)."""
    for _ in range(limit if sub is not None else 0):
        sample = sub.try_recv()
        if sample is None:
            return
        yield str(sample.key_expr), sample.payload.to_bytes()


def token_offer(inbox: Inbox, tag: str):
    def cb(sample: zenoh.Sample) -> None:
        inbox.offer(tag, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    return zconf.direct(cb)


def query_offer(inbox: Inbox, tag: str):
    def cb(query: zenoh.Query) -> None:
        if not inbox.offer(tag, str(query.key_expr), query):
            query.drop()

    return zconf.direct(cb)
