"""What the simulated vehicle sends on its onboard link, and how often.

``DEFAULT_RATES_HZ`` are PX4 v1.14's MAVLINK_MODE_ONBOARD rates for the messages we model
(GPS_RAW_INT is "unlimited" in PX4, which means every new GPS sample; here that is the GPS rate).
``Schedule`` keeps one due time per message; SET_MESSAGE_INTERVAL changes them.  Builders are
pure functions ``build(v, now) -> message`` of a :class:`fleet.sim.vehicle.SimVehicle`; the
only module outside ``fleet.px4`` that writes NED, because the wire is NED.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import frames, modes
from fleet.sim import physics

DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 5.0,
    "HOME_POSITION": 0.5,
    "ATTITUDE": 100.0,
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "GLOBAL_POSITION_INT": 50.0,
    "ALTITUDE": 10.0,
    "DISTANCE_SENSOR": 10.0,
    "GPS_RAW_INT": 5.0,
    "BATTERY_STATUS": 0.5,
    "VFR_HUD": 10.0,
    "SYSTEM_TIME": 1.0,
}

SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_LASER_POSITION
           | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_SENSOR_BATTERY
           | mav.MAV_SYS_STATUS_PREARM_CHECK)


class Schedule:
    """Due times of the streams of one vehicle; interval 0 means off."""

    def __init__(self, now: float, rates_hz: dict[str, float] | None = None) -> None:
        rates = DEFAULT_RATES_HZ if rates_hz is None else rates_hz
        self.interval_s = {k: (1.0 / r if r > 0 else 0.0) for k, r in rates.items()}
        # Spread the first sends so that many vehicles do not burst together.
        self.due = {k: now + (i * 0.0037) % max(iv, 0.01)
                    for i, (k, iv) in enumerate(self.interval_s.items())}

    def set_interval(self, name: str, interval_us: float, now: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 default, else microseconds."""
        if name not in BUILDERS:
            return False
        if interval_us < 0:
            self.interval_s[name] = 0.0
        elif interval_us == 0:
            r = DEFAULT_RATES_HZ.get(name, 0.0)
            self.interval_s[name] = 1.0 / r if r > 0 else 0.0
        else:
            self.interval_s[name] = interval_us / 1e6
        self.due[name] = now
        return True

    def take_due(self, now: float) -> list[str]:
        out = []
        for name, due in self.due.items():
            iv = self.interval_s[name]
            if iv > 0 and now >= due:
                out.append(name)
                nxt = due + iv
                self.due[name] = nxt if nxt > now else now + iv
        return out


def _ms(v, now: float) -> int:
    return int((now - v.boot_s) * 1000) & 0xFFFFFFFF


def heartbeat(v, now):
    ap = v.ap
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    if ap.mode in (modes.OFFBOARD, modes.HOLD, modes.TAKEOFF, modes.LAND, modes.RETURN,
                   modes.MISSION):
        base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
    if ap.mode != modes.OFFBOARD:
        base |= mav.MAV_MODE_FLAG_AUTO_ENABLED
    if ap.armed:
        base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
    status = mav.MAV_STATE_CRITICAL if ap.failsafe else (
        mav.MAV_STATE_ACTIVE if ap.armed else mav.MAV_STATE_STANDBY)
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base,
                                         modes.encode(ap.mode), status, 3)


def sys_status(v, now):
    healthy = SENSORS if v.ap.gps_fix(now) else SENSORS & ~(
        mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_PREARM_CHECK)
    mv = int(physics.battery_voltage_v(v.s) * 1000)
    return mav.MAVLink_sys_status_message(SENSORS, SENSORS, healthy, 250, mv,
                                          int(v.s.current_a * 100),
                                          int(physics.battery_remaining(v.s) * 100),
                                          0, 0, 0, 0, 0, 0)


def extended_sys_state(v, now):
    return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_MC, v.ap.landed_state)


def home_position(v, now):
    return mav.MAVLink_home_position_message(int(v.lat0 * 1e7), int(v.lon0 * 1e7),
                                             int(v.alt0 * 1000), 0.0, 0.0, 0.0,
                                             (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0,
                                             int((now - v.boot_s) * 1e6))


def _est(v):
    s, err = v.s, v.est_err
    return s.e_m + err.e, s.n_m + err.n, s.u_m + err.u


def attitude(v, now):
    roll, pitch = v.tilt()
    yaw = frames.yaw_enu_to_ned(v.s.yaw_rad)
    return mav.MAVLink_attitude_message(_ms(v, now), roll, pitch, yaw, 0.0, 0.0,
                                        -v.s.yaw_rate_rad_s)


def attitude_quaternion(v, now):
    roll, pitch = v.tilt()
    yaw = frames.yaw_enu_to_ned(v.s.yaw_rad)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return mav.MAVLink_attitude_quaternion_message(_ms(v, now), *q, 0.0, 0.0,
                                                   -v.s.yaw_rate_rad_s)


def local_position_ned(v, now):
    e, n, u = _est(v)
    s = v.s
    return mav.MAVLink_local_position_ned_message(_ms(v, now), n, e, -u, s.vn_m_s, s.ve_m_s,
                                                  -s.vu_m_s)


def global_position_int(v, now):
    e, n, u = _est(v)
    lat, lon, alt = frames.enu_to_geodetic(e, n, u, v.lat0, v.lon0, v.alt0)
    s = v.s
    hdg = int(math.degrees(frames.yaw_enu_to_ned(s.yaw_rad)) % 360 * 100)
    return mav.MAVLink_global_position_int_message(
        _ms(v, now), int(lat * 1e7), int(lon * 1e7), int(alt * 1000), int(u * 1000),
        int(s.vn_m_s * 100), int(s.ve_m_s * 100), int(-s.vu_m_s * 100), hdg)


def altitude(v, now):
    e, n, u = _est(v)
    return mav.MAVLink_altitude_message(int((now - v.boot_s) * 1e6), v.alt0 + u, v.alt0 + u, -u,
                                        u, float("nan"), v.lidar_m)


def distance_sensor(v, now):
    return mav.MAVLink_distance_sensor_message(_ms(v, now), 5, 4000, int(v.lidar_m * 100),
                                               mav.MAV_DISTANCE_SENSOR_LASER, 0,
                                               mav.MAV_SENSOR_ROTATION_PITCH_270, 0)


def gps_raw_int(v, now):
    fix = mav.GPS_FIX_TYPE_3D_FIX if v.ap.gps_fix(now) else mav.GPS_FIX_TYPE_NO_FIX
    lat, lon, alt = v.gps_fix_lla
    s = v.s
    vel = int(math.hypot(s.ve_m_s, s.vn_m_s) * 100)
    cog = int(math.degrees(math.atan2(s.ve_m_s, s.vn_m_s)) % 360 * 100) if vel else 0
    return mav.MAVLink_gps_raw_int_message(int((now - v.boot_s) * 1e6), fix, int(lat * 1e7),
                                           int(lon * 1e7), int(alt * 1000), 80, 120, vel, cog,
                                           v.gps_spec.satellites if fix else 0)


def battery_status(v, now):
    s = v.s
    mv = int(physics.battery_voltage_v(s) * 1000 / 4)
    return mav.MAVLink_battery_status_message(
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
        [mv] * 4 + [65535] * 6, int(s.current_a * 100), int(s.used_mah), -1,
        int(physics.battery_remaining(s) * 100))


def vfr_hud(v, now):
    s = v.s
    gs = math.hypot(s.ve_m_s, s.vn_m_s)
    hdg = int(math.degrees(frames.yaw_enu_to_ned(s.yaw_rad)) % 360)
    return mav.MAVLink_vfr_hud_message(gs, gs, hdg, 50 if v.ap.armed else 0, v.alt0 + s.u_m,
                                       s.vu_m_s)


def system_time(v, now):
    return mav.MAVLink_system_time_message(int(v.wall() * 1e6), _ms(v, now))


def autopilot_version(v, now):
    caps = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT)
    # flight_sw_version 1.14.0: major, minor, patch bytes, then 255 = FIRMWARE_VERSION_TYPE_OFFICIAL
    return mav.MAVLink_autopilot_version_message(caps, (1 << 24) | (14 << 16) | 255, 0, 0, 0,
                                                 [0] * 8, [0] * 8, [0] * 8, 0x26ac, 0x0011,
                                                 v.sysid)


BUILDERS = {
    "HEARTBEAT": heartbeat, "SYS_STATUS": sys_status, "EXTENDED_SYS_STATE": extended_sys_state,
    "HOME_POSITION": home_position, "ATTITUDE": attitude,
    "ATTITUDE_QUATERNION": attitude_quaternion, "LOCAL_POSITION_NED": local_position_ned,
    "GLOBAL_POSITION_INT": global_position_int, "ALTITUDE": altitude,
    "DISTANCE_SENSOR": distance_sensor, "GPS_RAW_INT": gps_raw_int,
    "BATTERY_STATUS": battery_status, "VFR_HUD": vfr_hud, "SYSTEM_TIME": system_time,
    "AUTOPILOT_VERSION": autopilot_version,
}
BY_ID = {getattr(mav, f"MAVLINK_MSG_ID_{name}"): name for name in BUILDERS}
