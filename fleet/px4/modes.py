"""PX4 flight modes as they travel in HEARTBEAT.custom_mode: main mode << 16, sub mode << 24.

Shared by the link (to name the mode it sees) and the simulated vehicle (to report its own).
"""

from __future__ import annotations

from enum import IntEnum


class Main(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class AutoSub(IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    RTGS = 7
    FOLLOW_TARGET = 8
    PRECLAND = 9


# Names used throughout fleet, the same strings QGroundControl and MAVSDK show.
HOLD = "HOLD"
TAKEOFF = "TAKEOFF"
LAND = "LAND"
RETURN = "RETURN"
MISSION = "MISSION"
OFFBOARD = "OFFBOARD"
POSCTL = "POSCTL"
MANUAL = "MANUAL"

_BY_NAME: dict[str, tuple[int, int]] = {
    MANUAL: (Main.MANUAL, 0),
    "ALTCTL": (Main.ALTCTL, 0),
    POSCTL: (Main.POSCTL, 0),
    "ACRO": (Main.ACRO, 0),
    OFFBOARD: (Main.OFFBOARD, 0),
    "STABILIZED": (Main.STABILIZED, 0),
    "READY": (Main.AUTO, AutoSub.READY),
    TAKEOFF: (Main.AUTO, AutoSub.TAKEOFF),
    HOLD: (Main.AUTO, AutoSub.LOITER),
    MISSION: (Main.AUTO, AutoSub.MISSION),
    RETURN: (Main.AUTO, AutoSub.RTL),
    LAND: (Main.AUTO, AutoSub.LAND),
    "PRECLAND": (Main.AUTO, AutoSub.PRECLAND),
}
_BY_PAIR = {v: k for k, v in _BY_NAME.items()}


def encode(name: str) -> int:
    """Mode name -> custom_mode word."""
    main, sub = _BY_NAME[name]
    return (int(main) << 16) | (int(sub) << 24)


def main_sub(name: str) -> tuple[int, int]:
    main, sub = _BY_NAME[name]
    return int(main), int(sub)


def decode(custom_mode: int) -> str:
    """custom_mode word -> mode name; unknown pairs come back as ``MODE(main,sub)``."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    if main != Main.AUTO:
        sub = 0
    return _BY_PAIR.get((main, sub), f"MODE({main},{sub})")


def from_main_sub(main: int, sub: int) -> str | None:
    """A DO_SET_MODE request (param2 main, param3 sub) -> mode name, or None if unknown."""
    if int(main) != Main.AUTO:
        sub = 0
    return _BY_PAIR.get((int(main), int(sub)))
