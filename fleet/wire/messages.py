"""The messages of daemons, workers and ground stations (msgspec, tagged, frozen).

Messages are tagged, frozen Structs; new fields get defaults so that older peers still decode
newer messages.  Field names carry units (``alt_m``, ``stamp_s``).  :func:`decode` is
:func:`fleet.wire.codec.decode` (``bad_payload``, ``wrong_schema``).  The compact state message is MAVLink,
not msgspec: see :mod:`fleet.mavlink.state`.
"""

from __future__ import annotations

import enum
from typing import Any

import msgspec

from fleet.wire import codec


class MissionState(enum.IntEnum):
    """Mission states on the wire; the same numbers as FLEET_MISSION_STATE in fleet.xml."""

    NO_WORKER = 0
    IDLE = 1
    TAKEOFF = 2
    SEARCH = 3
    PICKING = 4
    GO_TO_DROP = 5
    WAITING_TO_DROP = 6
    DROP = 7
    GO_HOME = 8
    LANDED = 9
    HOLD = 10
    ABORT = 11

    @classmethod
    def name_of(cls, value: int) -> str:
        try:
            return cls(value).name.lower()
        except ValueError:
            return f"unknown({value})"


class Msg(msgspec.Struct, frozen=True, tag=True, forbid_unknown_fields=False):
    """Base of every tagged fleet message."""


class Telemetry(Msg, tag="telemetry"):
    uav: int
    stamp_s: float
    state: int = MissionState.NO_WORKER
    worker_alive: bool = False
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    e_m: float | None = None
    n_m: float | None = None
    u_m: float | None = None
    battery_pct: float | None = None
    flight_mode: str = ""
    armed: bool = False
    holding_object: bool = False
    delivered: int = 0
    uptime_s: float = 0.0
    bad_input: dict[str, int] = {}
    inbox_dropped: int = 0
    # what this daemon has put on the fleet network so far, per family (state, telemetry,
    # event, ack, work), this message not counted: a recording's counts are checked against it
    sent: dict[str, int] = {}


class Event(Msg, tag="event"):
    uav: int
    stamp_s: float
    kind: str
    text: str = ""
    data: dict[str, Any] = {}


class LeaseRequest(Msg, tag="lease_request"):
    """Local interface, worker -> daemon, on ``local/zone/<zone>/request``."""

    action: str  # request | release
    stamp_s: float = 0.0


class LeaseUpdate(Msg, tag="lease_update"):
    """Local interface, daemon -> worker, on ``local/zone/<zone>/status`` (also a queryable).

    ``event`` is ``entered``, ``renewed``, ``must_exit`` or ``status`` (periodic, 5 Hz while
    the requester is not idle).  ``deadline_mono_s`` is on this host's CLOCK_MONOTONIC, which
    the worker shares: it must be out of the zone before it, whatever happens to the daemon.
    """

    zone: str
    event: str
    phase: str  # idle | want | hold
    holding: bool
    remaining_s: float
    epoch: int
    queue_position: int = 0
    votes: int = 0
    deadline_mono_s: float = 0.0
    reason: str = ""
    # on "entered": seconds from the daemon receiving the worker's request to the lease being
    # held (the protocol's part of an acquisition, without the local interface's two hops)
    acquire_s: float | None = None


class ZoneView(Msg, tag="zone_view"):
    """One daemon's view of a zone: for ``fleet zone status`` and the ground station."""

    zone: str
    holder: int | None = None
    holder_remaining_s: float | None = None
    epoch: int = 0
    queue: list[int] = []
    mine: str = "idle"  # this drone's requester phase
    occupied: list[int] = []


class MemberView(Msg, tag="member"):
    uav: int
    status: str  # alive | stale | lost | unknown
    age_s: float | None = None
    state: int = MissionState.NO_WORKER
    worker_alive: bool = False
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    battery_pct: float | None = None
    bad_input: dict[str, int] = {}
    delivered: int = 0  # discs this drone reported delivered (its telemetry, last heard)


class FleetView(Msg, tag="view"):
    uav: int  # whose view this is
    stamp_s: float
    members: list[MemberView] = []
    bad_input: dict[str, int] = {}
    inbox_dropped: int = 0
    zones: list[ZoneView] = []
    zone_stats: dict[str, int] = {}
    accepted: dict[str, int] = {}  # messages that passed the daemon's checks, per family
    # the daemon's own worker: how many times one attached since the daemon started (a worker
    # that finds more than one is a restart) and when the current one did (the daemon's
    # CLOCK_MONOTONIC, which the worker shares; 0.0: none attached yet)
    worker_attaches: int = 0
    worker_attached_mono_s: float = 0.0
    # how long the daemon was without a worker before the current one attached (0.0: the first)
    worker_detached_s: float = 0.0


class Command(Msg, tag="command"):
    verb: str  # start | hold | resume | go_home | land | abort (zone clear: consensus Clear)
    stamp_s: float
    uav: int | None = None  # None: every drone (or those in ``uavs``)
    zone: str | None = None
    operator: str = ""
    # the operator's id for this command: a daemon applies one id once however often it comes
    # (the ground station resends until answered) and answers every copy; "": no answer wanted
    cmd_id: str = ""
    uavs: list[int] = []  # with ``uav`` None: only these drones ([]: every drone)

    def addressed_to(self, uav: int) -> bool:
        if self.uav is not None:
            return self.uav == uav
        return not self.uavs or uav in self.uavs


ACK_RESULTS = ("accepted", "refused", "not_applicable")


class CommandAck(Msg, tag="ack"):
    """A daemon's answer to an operator command, on ``fleet/<f>/uav/<uav>/ack`` (its own key).

    ``result`` is one of :data:`ACK_RESULTS`; ``why`` says why it was refused or not applicable
    (or what accepting means, e.g. "after the drop"); ``duplicate``: a copy of a command id
    already answered (not applied again); ``state``: the drone's mission state when it answered.
    """

    uav: int
    cmd_id: str
    verb: str
    result: str
    stamp_s: float
    why: str = ""
    state: int = MissionState.NO_WORKER
    duplicate: bool = False
    # the command as the daemon got it (whoever hears only the answers, such as a recorder
    # or a watch not connected to the operator's session, learns it from them): who it was
    # addressed to ([]: every drone) and the operator's name
    addressed: list[int] = []
    operator: str = ""


class WorkerAck(Msg, tag="worker_ack"):
    """Local interface, worker -> daemon, on ``local/worker/ack``: the worker's answer."""

    cmd_id: str
    verb: str
    result: str
    why: str = ""
    state: int = MissionState.NO_WORKER


class WorkerReport(Msg, tag="report"):
    """Local interface, worker -> daemon."""

    stamp_s: float
    state: int
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    e_m: float | None = None
    n_m: float | None = None
    u_m: float | None = None
    battery_pct: float | None = None
    flight_mode: str = ""
    armed: bool = False
    holding_object: bool = False
    delivered: int = 0


class WorkerEvent(Msg, tag="worker_event"):
    """Local interface, worker -> daemon: an event to publish on the drone's event key."""

    stamp_s: float
    kind: str
    text: str = ""
    data: dict[str, Any] = {}


# one encoding path for every family (fleet.wire.codec)
encode, decode, to_builtins = codec.encode, codec.decode, codec.to_builtins
