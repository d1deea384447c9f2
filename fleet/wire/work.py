"""The messages of the work-sharing protocol (:class:`~fleet.mission.claims.SharingCore`).

One tagged union, ``Message`` (encoded by :mod:`fleet.wire.codec`).  The transport (through
the peer daemon) must publish every message a core ``Send``s to all peers on the fleet's sharing
key and hand every message it receives to that drone's core; it may duplicate, delay and reorder
(the core ignores stale ``seq`` and versions), but must not drop a message for good while both
drones are up.
"""

from __future__ import annotations

import msgspec

from fleet.wire import codec

Xy = tuple[float, float]


class Progress(msgspec.Struct, frozen=True, tag=True):
    uav: int
    epoch: int
    version: int  # grows when ``lanes`` changes; claims name it
    seq: int  # grows with every Progress sent; receivers keep the highest (epoch, seq)
    lanes: tuple[int, ...]
    x_m: float = 0.0
    y_m: float = 0.0
    carrying: bool = False
    busy_s: float = 0.0  # time it expects to spend off its lanes first (a disc to deliver)
    spots: tuple[tuple[int, float, float], ...] = ()  # (id, x_m, y_m) of spot lanes in ``lanes``
    retired: bool = False  # gone home for good (this epoch): ``lanes`` are handed back, not flown
    flown: tuple[int, ...] = ()  # lanes flown that were not this drone's in the plan (sorted)
    # a restarted drone (a new epoch that starts with no lanes): what its previous epoch held is
    # a record for the others, as if it had been lost
    rejoined: bool = False
    # (uav, epoch) of the drones the sender took for lost (records of theirs it holds, not
    # retired, not back): a drone that finds itself here, from a majority, was partitioned off
    lost: tuple[tuple[int, int], ...] = ()


class Claim(msgspec.Struct, frozen=True, tag=True):
    claimer: int
    epoch: int
    victim: int
    victim_version: int
    lanes: tuple[int, ...]


class ClaimReply(msgspec.Struct, frozen=True, tag=True):
    victim: int
    version: int  # the victim's version after handling the claim
    claimer: int
    lanes: tuple[int, ...]
    accepted: bool


class Adopt(msgspec.Struct, frozen=True, tag=True):
    uav: int
    lost: int
    base_version: int
    base: tuple[int, ...]
    grants: tuple[tuple[int, tuple[int, ...]], ...] = ()  # (victim version after, lanes)
    spot: Xy | None = None
    retired: tuple[tuple[int, int], ...] = ()  # (uav, epoch) of the drones the sender knows retired
    lost_epoch: int = -1  # the epoch of the record (a drone lost again after a rejoin has two)


Message = Progress | Claim | ClaimReply | Adopt
SPOT_BASE = 1_000_000  # lane ids from uav * SPOT_BASE up are spot searches of handed-over discs


encode = codec.encode


def decode(payload: bytes) -> Message:
    """Raises :class:`fleet.errors.DecodeError` on a bad payload (count it, drop it)."""
    return codec.decode(payload, Message)
