"""Pure MAVLink packet builders for talking to PX4: data in, pymavlink message objects out.

Every ENU-to-NED conversion for outbound traffic happens here (through :mod:`fleet.px4.frames`),
so the rest of the link and the rest of fleet never see NED.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import frames, modes

COMPANION_COMPID = mav.MAV_COMP_ID_ONBOARD_COMPUTER
NAN = float("nan")

# SET_POSITION_TARGET_LOCAL_NED type_mask bits: set = ignore that field.
_IGN_POS = 0b0000_0000_0111
_IGN_VEL = 0b0000_0011_1000
_IGN_ACC = 0b0001_1100_0000
_IGN_YAW = 1 << 10
_IGN_YAW_RATE = 1 << 11


def heartbeat_companion() -> mav.MAVLink_heartbeat_message:
    """What a companion computer sends PX4 at 1 Hz."""
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_ONBOARD_CONTROLLER,
                                         mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mav.MAV_STATE_ACTIVE, 3)


def command_long(target_system: int, command: int, params: tuple[float, ...] = (),
                 confirmation: int = 0, target_component: int = 1):
    p = tuple(params) + (0.0,) * (7 - len(params))
    return mav.MAVLink_command_long_message(target_system, target_component, command,
                                            confirmation, *p)


def arm_params(arm: bool, force: bool = False) -> tuple[float, ...]:
    return (1.0 if arm else 0.0, 21196.0 if force else 0.0)


def set_mode_params(name: str) -> tuple[float, ...]:
    """MAV_CMD_DO_SET_MODE parameters for a PX4 mode name (custom mode: main, sub)."""
    main, sub = modes.main_sub(name)
    return (float(mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub))


def takeoff_params(alt_amsl_m: float) -> tuple[float, ...]:
    """MAV_CMD_NAV_TAKEOFF: PX4 reads param7 as the AMSL altitude; NaN keeps lat/lon/yaw."""
    return (NAN, 0.0, 0.0, NAN, NAN, NAN, alt_amsl_m)


def message_interval_params(msg_id: int, rate_hz: float) -> tuple[float, ...]:
    interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
    return (float(msg_id), interval_us)


def position_target_enu(target_system: int, time_boot_ms: int, e_m: float, n_m: float,
                        u_m: float, yaw_rad: float | None = None,
                        vel_enu_m_s: tuple[float, float, float] | None = None):
    """A position setpoint (ENU metres, ENU yaw) as SET_POSITION_TARGET_LOCAL_NED; with
    ``vel_enu_m_s`` the target's velocity too, which PX4 feeds forward."""
    ned = frames.enu_to_ned(e_m, n_m, u_m)
    mask = (_IGN_VEL if vel_enu_m_s is None else 0) | _IGN_ACC | _IGN_YAW_RATE | \
        (_IGN_YAW if yaw_rad is None else 0)
    yaw = 0.0 if yaw_rad is None else frames.yaw_enu_to_ned(yaw_rad)
    v = frames.enu_to_ned(*(vel_enu_m_s or (0.0, 0.0, 0.0)))
    return mav.MAVLink_set_position_target_local_ned_message(
        time_boot_ms, target_system, 1, mav.MAV_FRAME_LOCAL_NED, mask, ned.n, ned.e, ned.d,
        v.n, v.e, v.d, 0.0, 0.0, 0.0, yaw, 0.0)


def velocity_target_enu(target_system: int, time_boot_ms: int, ve_m_s: float, vn_m_s: float,
                        vu_m_s: float, yaw_rate_rad_s: float | None = None):
    """A velocity setpoint (ENU m/s; yaw rate CCW-positive) as SET_POSITION_TARGET_LOCAL_NED."""
    ned = frames.enu_to_ned(ve_m_s, vn_m_s, vu_m_s)
    mask = _IGN_POS | _IGN_ACC | _IGN_YAW | (_IGN_YAW_RATE if yaw_rate_rad_s is None else 0)
    rate = 0.0 if yaw_rate_rad_s is None else -yaw_rate_rad_s
    return mav.MAVLink_set_position_target_local_ned_message(
        time_boot_ms, target_system, 1, mav.MAV_FRAME_LOCAL_NED, mask, 0.0, 0.0, 0.0,
        ned.n, ned.e, ned.d, 0.0, 0.0, 0.0, 0.0, rate)


def command_name(command: int) -> str:
    entry = mav.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD({command})"


def result_name(result: int) -> str:
    entry = mav.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry is not None else str(result)


def is_finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)
