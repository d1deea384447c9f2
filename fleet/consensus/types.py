"""Events in and effects out of the pure lease core, its timing config and its errors.

Events and effects are plain frozen dataclasses: the shell builds events from zenoh callbacks and
executes effects; tests and the simulator assert on them without a network.
"""

from __future__ import annotations

from dataclasses import dataclass

from fleet.wire.zone import Ask, Clear, Held, Released, Vote, Yielded, encode
from fleet.errors import FleetError


class ConsensusError(FleetError):
    """A caller broke the core's contract (unknown zone, bad config)."""


@dataclass(frozen=True)
class Now:
    """The time a call happens: ``mono_s`` for leases, ``wall_s`` only to feed the HLC."""

    mono_s: float
    wall_s: float


@dataclass(frozen=True)
class LeaseConfig:
    """Timing of the lease, in seconds on each drone's own monotonic clock.

    A voter promises its vote for ``lease_s`` from the moment it grants.  A requester counts a
    vote as good until ``sent + lease_s * (1 - drift) - margin_s`` where ``sent`` is when it sent
    the Ask that the vote answers: earlier than every voter's expiry as long as clock rates
    differ by less than ``drift / 2``.
    """

    lease_s: float = 3.0
    drift: float = 0.02
    margin_s: float = 0.1
    min_enter_s: float = 1.0  # enter only with at least this much lease left
    exit_lead_s: float = 0.5  # MustExit this long before the requester's own expiry
    renew_below_s: float = 1.5  # renew when less than this is left
    retry_s: float = 0.25  # a waiting requester asks again this often
    round_s: float = 0.2  # a round closes after this long (or when every voter answered)
    pending_ttl_s: float = 1.0  # a voter forgets a request not asked again for this long
    recover_s: float | None = None  # a restarted voter is silent this long (None: lease_s)
    max_ahead_s: float = 0.5  # a message stamped further ahead of this drone's clock is refused

    def __post_init__(self) -> None:
        if not 0 < self.exit_lead_s < self.min_enter_s < self.good_s:
            raise ConsensusError("need 0 < exit_lead_s < min_enter_s < lease_s*(1-drift)-margin_s")
        if self.pending_ttl_s <= self.retry_s:
            raise ConsensusError("pending_ttl_s must exceed retry_s")

    @property
    def good_s(self) -> float:
        return self.lease_s * (1.0 - self.drift) - self.margin_s

    @property
    def recovery_s(self) -> float:
        return self.lease_s if self.recover_s is None else self.recover_s


# ---- events in -------------------------------------------------------------------------------


@dataclass(frozen=True)
class AskReceived:
    """A get arrived at this drone's voter queryable; reply to ``query_id``."""

    query_id: int
    sender_uav: int | None  # authenticated identity of the querier, None if the shell has none
    payload: bytes


@dataclass(frozen=True)
class VoteReceived:
    """A reply to this drone's get; ``sender_uav`` parsed from the reply key ``vote/<uav>``."""

    sender_uav: int
    payload: bytes


@dataclass(frozen=True)
class NoteReceived:
    """A sample on ``zone/<zone>/lease/<uav>``; ``sender_uav`` parsed from that key."""

    sender_uav: int
    payload: bytes


@dataclass(frozen=True)
class ClearReceived:
    """An operator clear from the ground-station command channel."""

    payload: bytes


@dataclass(frozen=True)
class Occupancy:
    """The last known position of ``uav`` is (not) inside ``zone``; ``stamp`` orders reports."""

    zone: str
    uav: int
    inside: bool
    stamp: int


Event = AskReceived | VoteReceived | NoteReceived | ClearReceived | Occupancy


# ---- effects out -----------------------------------------------------------------------------


@dataclass(frozen=True)
class QueryVoters:
    """get on ``fleet/<fleet>/zone/<zone>/vote/*`` with ``payload``, ALL targets, no consolidation."""

    zone: str
    ask: Ask
    timeout_s: float

    @property
    def payload(self) -> bytes:
        return encode(self.ask)


@dataclass(frozen=True)
class Reply:
    """Reply to query ``query_id`` on this drone's own key ``.../zone/<zone>/vote/<uav>``."""

    query_id: int
    zone: str
    vote: Vote

    @property
    def payload(self) -> bytes:
        return encode(self.vote)


@dataclass(frozen=True)
class Publish:
    """put ``msg`` on ``fleet/<fleet>/zone/<zone>/<key_suffix>`` (``lease/<own uav>``)."""

    zone: str
    key_suffix: str
    msg: Held | Released | Yielded | Clear

    @property
    def payload(self) -> bytes:
        return encode(self.msg)


@dataclass(frozen=True)
class Entered:
    """To the worker: you may enter ``zone``; be out before ``deadline_mono_s`` (this host)."""

    zone: str
    epoch: int
    deadline_mono_s: float


@dataclass(frozen=True)
class Renewed:
    """To the worker: the lease was renewed; the new deadline is later."""

    zone: str
    epoch: int
    deadline_mono_s: float


@dataclass(frozen=True)
class MustExit:
    """To the worker: leave ``zone`` now; you must be out before ``deadline_mono_s``."""

    zone: str
    epoch: int
    deadline_mono_s: float
    reason: str


Effect = QueryVoters | Reply | Publish | Entered | Renewed | MustExit
