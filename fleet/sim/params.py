"""The simulated vehicle's parameters and PX4's parameter protocol (PARAM_REQUEST_LIST,
PARAM_REQUEST_READ, PARAM_SET -> PARAM_VALUE).  Integer parameters travel bytewise in the
float field, as PX4 does (MAVSDK and QGroundControl expect that from PX4)."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

REAL32 = mav.MAV_PARAM_TYPE_REAL32
INT32 = mav.MAV_PARAM_TYPE_INT32

# name -> (type, default).  The ones the simulator acts on are marked in docs/px4.md.
DEFAULTS: dict[str, tuple[int, float | int]] = {
    "MIS_TAKEOFF_ALT": (REAL32, 2.5),
    "MPC_TKO_SPEED": (REAL32, 1.5),
    "MPC_LAND_SPEED": (REAL32, 0.7),
    "MPC_XY_VEL_MAX": (REAL32, 12.0),
    "MPC_Z_VEL_MAX_UP": (REAL32, 3.0),
    "MPC_Z_VEL_MAX_DN": (REAL32, 1.5),
    "COM_OF_LOSS_T": (REAL32, 1.0),
    "COM_OBL_RC_ACT": (INT32, 0),
    "COM_FAIL_ACT_T": (REAL32, 5.0),
    "COM_DISARM_LAND": (REAL32, 2.0),
    "COM_DISARM_PRFLT": (REAL32, 10.0),
    "COM_RC_IN_MODE": (INT32, 1),
    "RTL_RETURN_ALT": (REAL32, 60.0),
    "NAV_ACC_RAD": (REAL32, 2.0),
    "BAT1_N_CELLS": (INT32, 4),
    "BAT1_CAPACITY": (REAL32, 5000.0),
    "CAL_ACC0_ID": (INT32, 1310988),
    "CAL_GYRO0_ID": (INT32, 1310988),
    "CAL_MAG0_ID": (INT32, 197388),
    "SYS_AUTOSTART": (INT32, 4001),
    "SYS_HITL": (INT32, 0),
    "MAV_SYS_ID": (INT32, 1),
    "MAV_TYPE": (INT32, 2),
}


def _to_wire(ptype: int, value: float | int) -> float:
    if ptype == REAL32:
        return float(value)
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _from_wire(ptype: int, value: float) -> float | int:
    if ptype == REAL32:
        return float(value)
    return struct.unpack("<i", struct.pack("<f", value))[0]


def _name(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


@dataclass
class Params:
    values: dict[str, float | int]
    types: dict[str, int]

    @classmethod
    def defaults(cls, sysid: int) -> "Params":
        p = cls({k: v for k, (_, v) in DEFAULTS.items()}, {k: t for k, (t, _) in DEFAULTS.items()})
        p.values["MAV_SYS_ID"] = sysid
        return p

    def __getitem__(self, name: str) -> float:
        return float(self.values[name])

    def names(self) -> list[str]:
        return list(self.values)

    def value_msg(self, name: str) -> mav.MAVLink_param_value_message:
        names = self.names()
        t = self.types[name]
        return mav.MAVLink_param_value_message(name.encode(), _to_wire(t, self.values[name]), t,
                                               len(names), names.index(name))

    def handle(self, msg) -> list:
        """One parameter-protocol message in, the PARAM_VALUE answers out."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_msg(n) for n in self.names()]
        if kind == "PARAM_REQUEST_READ":
            names = self.names()
            if msg.param_index >= 0:
                if msg.param_index < len(names):
                    return [self.value_msg(names[msg.param_index])]
                return []
            name = _name(msg.param_id)
            return [self.value_msg(name)] if name in self.values else []
        if kind == "PARAM_SET":
            name = _name(msg.param_id)
            if name not in self.values:
                return []  # PX4 ignores unknown names; the client times out
            t = self.types[name]
            self.values[name] = _from_wire(t, msg.param_value)
            return [self.value_msg(name)]
        return []
