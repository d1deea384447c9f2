"""Wire messages of the drop-zone lease protocol (msgspec, tagged; :mod:`fleet.wire.codec`).

Every message names its ``zone``, its sender ``uav`` (0 is the operator / ground station), the
sender's ``epoch`` and its hybrid-logical-clock ``stamp`` (:meth:`fleet.clock.Hlc.pack`).
A request is identified and ordered by :class:`ReqRef` ``(stamp, uav)``: the HLC stamp taken
when the request was made, then the uav id to break ties.

Key families (see ``fleet/consensus/__init__.py`` for the full shell contract):

- ``Ask`` is the payload of a get on ``fleet/<fleet>/zone/<zone>/vote/*``;
- ``Vote`` is a voter's reply on its own key ``fleet/<fleet>/zone/<zone>/vote/<uav>``;
- ``Held``, ``Released``, ``Yielded`` are put on ``fleet/<fleet>/zone/<zone>/lease/<uav>``;
- ``Clear`` is the operator's command (ground station) that ends a lost drone's claim.

New fields must get defaults so that older peers still decode.  This module does no I/O.
"""

from __future__ import annotations

from typing import Union

import msgspec

from fleet.errors import DecodeError
from fleet.wire import codec


class ReqRef(msgspec.Struct, frozen=True, order=True, array_like=True):
    """One request: ordered by HLC stamp first, then uav id (fields compare in this order)."""

    stamp: int
    uav: int


class Ask(msgspec.Struct, frozen=True, tag="ask"):
    """A requester asks every voter for its vote (also used to renew a held lease)."""

    zone: str
    uav: int
    epoch: int  # the epoch the requester proposes for its lease
    stamp: int
    req: ReqRef
    round: int  # the requester's round counter; echoed in every Vote


class Vote(msgspec.Struct, frozen=True, tag="vote"):
    """A voter's answer to one Ask.  ``granted`` means: promised to ``req`` at ``epoch``."""

    zone: str
    uav: int
    epoch: int  # the highest epoch this voter has promised
    stamp: int
    to_uav: int
    round: int
    req: ReqRef
    granted: bool
    reason: str  # granted | busy | not_first | occupied | stale_epoch | stale_request | recovering
    promised: ReqRef | None = None  # whom the voter's vote is promised to now
    promised_epoch: int = 0
    head: ReqRef | None = None  # the earliest pending request this voter knows
    occupied: tuple[int, ...] = ()  # uavs whose last known position is inside the zone
    # how long, on the voter's clock, until it may vote for someone else: its promise's expiry
    # (or the end of its recovery wait); 0 when free.  A waiter asks again right then.
    free_in_s: float = 0.0


class Held(msgspec.Struct, frozen=True, tag="held"):
    """A requester announces that it holds the lease (for waiters and the ground station)."""

    zone: str
    uav: int
    epoch: int
    stamp: int
    req: ReqRef
    remaining_s: float


class Released(msgspec.Struct, frozen=True, tag="released"):
    """A requester is out of the zone (or withdraws its request): free my votes, forget me."""

    zone: str
    uav: int
    epoch: int
    stamp: int
    req: ReqRef


class Yielded(msgspec.Struct, frozen=True, tag="yielded"):
    """A requester that is not first gives back its votes but stays in the queues.

    ``round`` is the last round it had sent: a voter gives back only a promise made for that
    round or an earlier one, never one made for a later ask that overtook this note."""

    zone: str
    uav: int
    epoch: int
    stamp: int
    req: ReqRef
    round: int = 0


class Clear(msgspec.Struct, frozen=True, tag="clear"):
    """Operator override: ``target_uav`` is lost and known to be out of the zone."""

    zone: str
    uav: int  # 0: the ground station
    epoch: int
    stamp: int
    target_uav: int
    cmd_id: str = ""  # the operator's id: applied once, answered on each daemon's ack key


ZoneMsg = Union[Ask, Vote, Held, Released, Yielded, Clear]
LeaseNote = Union[Held, Released, Yielded]

encode = codec.encode


def decode(payload: bytes) -> ZoneMsg:
    """Decode one zone message; a malformed payload raises :class:`DecodeError`
    (``bad_payload``, ``wrong_schema``)."""
    return codec.decode(payload, ZoneMsg)


def clear_of(payload: bytes) -> Clear | None:
    """The Clear in ``payload``, or None (the core counts what is not one)."""
    try:
        msg = decode(payload)
    except DecodeError:
        return None
    return msg if isinstance(msg, Clear) else None
