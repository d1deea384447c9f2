"""The zenoh callbacks of the daemon and the ground station: each copies key and payload out and
offers them to an inbox without waiting, then returns (STYLE.md point 3); each is direct
(:func:`fleet.peer.zconf.direct`), run on zenoh's receiving thread.  And the daemon's ring
subscribers (:func:`ring`), whose samples no Python touches until the owner takes them."""

from __future__ import annotations

import zenoh

from typing import Iterator

from fleet.peer import zconf
from fleet.peer.inbox import Inbox


def sample_offer(inbox: Inbox, tag: str):
    """A zenoh callback that copies key and payload out and offers them (never blocks)."""

    def cb(sample: zenoh.Sample) -> None:
        inbox.offer(tag, str(sample.key_expr), sample.payload.to_bytes())

    return zconf.direct(cb)


def ring(session: zenoh.Session, key: str, capacity: int) -> zenoh.Subscriber:
    """A subscriber to the other drones' ``key`` whose samples wait in zenoh's own ring (the
    oldest dropped past ``capacity``) until the owner thread takes them with :func:`drain` at
    its tick.  For the latest-value and low-rate streams (the peers' states and telemetry): no
    Python runs on zenoh's receiving thread per sample, which a daemon of a big fleet pays most
    for (docs/real-drones.md, section 10)."""
    return session.declare_subscriber(key, zenoh.handlers.RingChannel(capacity),
                                      allowed_origin=zenoh.Locality.REMOTE)


def drain(sub: zenoh.Subscriber | None) -> Iterator[tuple[str, bytes]]:
    """(key, payload) of every sample waiting in a :func:`ring` subscriber, oldest first."""
    while sub is not None and (sample := sub.try_recv()) is not None:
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
