"""The zenoh callbacks of the daemon and the ground station: each copies key and payload out and
offers them to an inbox (or a latest-value slot) without waiting, then returns (STYLE.md point
3); each is direct (:func:`fleet.peer.zconf.direct`), run on zenoh's receiving thread."""

from __future__ import annotations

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
    """The fleet's ``uav/*/*`` samples: compact states to their latest-value slot, telemetry to
    the inbox without waking the owner (it takes them at its next tick), the rest to the
    inbox."""

    def cb(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.endswith("/state"):
            latest.offer(key, sample.payload.to_bytes())
        elif key.endswith("/telemetry"):
            inbox.offer_lazy("uav", key, sample.payload.to_bytes())
        else:
            inbox.offer("uav", key, sample.payload.to_bytes())

    return zconf.direct(cb)


def token_offer(inbox: Inbox, tag: str):
    def cb(sample: zenoh.Sample) -> None:
        inbox.offer(tag, str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

    return zconf.direct(cb)


def query_offer(inbox: Inbox, tag: str):
    def cb(query: zenoh.Query) -> None:
        if not inbox.offer(tag, str(query.key_expr), query):
            query.drop()

    return zconf.direct(cb)
