"""What the mission and picking state machines take in and give out: plain data.

Commands are tagged msgspec Structs so a shell can log, record or send them as they are.  The
worker turns ``GotoEnu`` into PX4 position set-points (NED only inside ``fleet.px4``), ``Grip`` and
``Release`` into gripper commands, and the lease commands into requests to its peer daemon.
Positions are ENU metres in the field frame, ``z_m`` is height above ground (the LiDAR).
"""

from __future__ import annotations

import msgspec

from fleet.mission.coverage import Lane

Xy = tuple[float, float]
Xyz = tuple[float, float, float]


class _Cmd(msgspec.Struct, frozen=True, tag=True):
    pass


class GotoEnu(_Cmd):
    x_m: float
    y_m: float
    z_m: float
    speed_m_s: float = 2.0
    vx_m_s: float = 0.0  # the target's own velocity, fed forward (picking: the disc's drift)
    vy_m_s: float = 0.0


class VelocityEnu(_Cmd):
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float


class Land(_Cmd):
    pass


class Grip(_Cmd):
    """Ready the gripper to pick (release servos retracted, magnets active)."""


class Release(_Cmd):
    """Fire the release mechanism (drop the object)."""


class RequestLease(_Cmd):
    zone: str = "drop"


class RenewLease(_Cmd):
    zone: str = "drop"


class ReleaseLease(_Cmd):
    zone: str = "drop"


class StateChanged(_Cmd):
    """An event for the logs and the GCS: ``old`` -> ``new`` because of ``reason``."""

    old: str
    new: str
    reason: str


class Sighting(_Cmd):
    """An object seen (event); the scan-first strategy collects these."""

    x_m: float
    y_m: float


class HandOver(_Cmd):
    """An object seen but left to an idle peer (``Inputs.delegate``): the sharing core makes it a
    spot lane that the peer claims."""

    x_m: float
    y_m: float


class Picked(_Cmd):
    x_m: float
    y_m: float
    attempts: int = 1  # descents this pick took, the one that held included


class Delivered(_Cmd):
    pass


class LaneDone(_Cmd):
    """A lane of the coverage path finished (input to the sharing core)."""

    lane_id: int


Command = (GotoEnu | VelocityEnu | Land | Grip | Release | RequestLease | RenewLease | ReleaseLease
           | StateChanged | Sighting | HandOver | Picked | Delivered | LaneDone)


class LeaseStatus(msgspec.Struct, frozen=True):
    """The drop-zone lease as the daemon (or the simulator's mutex) reports it.

    ``state`` is ``none`` (not asked), ``pending`` (asked, not granted), ``granted`` or ``denied``;
    ``remaining_s`` is what is left of a granted lease on this drone's own clock."""

    state: str = "none"
    remaining_s: float = 0.0


class WorkUpdate(msgspec.Struct, frozen=True):
    """New remaining work from the sharing core or the strategy: replaces the lanes left.

    When its first lane is the one being flown, the drone carries on along it."""

    lanes: tuple[Lane, ...]
    pick_on_sight: bool = True


class Inputs(msgspec.Struct, frozen=True):
    pos: Xyz
    vel: Xyz = (0.0, 0.0, 0.0)
    offboard: bool = True
    landed: bool = False
    battery_frac: float = 1.0
    seen: bool = False  # this camera frame saw an object
    object_xy: Xy | None = None  # its estimated ENU position, when seen
    fix_s: float | None = None  # the capture instant of the frame it was seen in (None: now)
    gripper_picked: bool = False  # the push-button: 1 = object held
    lease: LeaseStatus = LeaseStatus()
    operator: str | None = None  # "hold", "resume", "abort", "go_home", "land"
    work: WorkUpdate | None = None
    more_work_expected: bool = False  # wait for work (shared, scan-first) instead of going home
    delegate: bool = False  # a peer is idle: hand over objects seen instead of picking them
    fleet_done: bool = False  # the fleet's own deliveries reached the discs the operator expects
    drop_xy: Xy | None = None  # the drop zone's centre as the camera sees it (None: the plan's)
    pick_taken: bool = False  # a peer keeps the disc this drone is picking: give the pick up
