"""Telemetry of one PX4 vehicle as the latest values with their ages, and the events that the
link reports instead of raising: a mode change or a disarm that we did not ask for, and the
autopilot's heartbeat stopping or coming back.

Pure: ``Tracker.update(msg, now)`` takes a decoded MAVLink message and returns the events it
caused; ``Tracker.check(now)`` returns the heartbeat-loss event.  Messages are dispatched
through a handler table; NED is converted to ENU here, on the way in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import frames, modes

HEARTBEAT_LOST_S = 3.0


@dataclass(frozen=True)
class Event:
    """``kind`` is one of mode_changed, armed_changed, heartbeat_lost, heartbeat_regained,
    status_text.  ``requested`` says whether this link asked for it."""

    kind: str
    stamp_s: float
    old: object = None
    new: object = None
    requested: bool = True
    detail: str = ""


@dataclass
class Telemetry:
    """Latest values; ``stamps[name]`` is the monotonic time each one arrived."""

    armed: bool = False
    mode: str = ""
    system_status: int = 0
    position_enu_m: tuple[float, float, float] | None = None
    velocity_enu_m_s: tuple[float, float, float] | None = None
    attitude_rad: tuple[float, float, float] | None = None  # roll, pitch, ENU yaw
    global_position: tuple[float, float, float, float] | None = None  # lat, lon, amsl, rel
    gps: tuple[int, int] | None = None  # fix type, satellites
    lidar_m: float | None = None
    landed_state: int = mav.MAV_LANDED_STATE_UNDEFINED
    battery_v: float | None = None
    battery_remaining: float | None = None  # 0..1
    home: tuple[float, float, float] | None = None  # lat, lon, amsl
    stamps: dict[str, float] = field(default_factory=dict)

    def age_s(self, name: str, now: float) -> float:
        t = self.stamps.get(name)
        return float("inf") if t is None else now - t

    @property
    def landed(self) -> bool:
        return self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND


class Tracker:
    def __init__(self, target_system: int | None = None) -> None:
        self.target_system = target_system
        self.tel = Telemetry()
        self.expected_mode: str | None = None
        self.expected_armed: bool | None = None
        self.took_off = False
        self.flew = False  # airborne since the last arming
        self.lost = False
        self.unknown = 0

    # What this link has asked for, so that what follows from it is not reported as foreign.
    def expect_mode(self, name: str) -> None:
        self.expected_mode = name
        self.took_off = self.took_off or name == modes.TAKEOFF

    def expect_armed(self, armed: bool) -> None:
        self.expected_armed = armed

    def update(self, msg, now: float) -> list[Event]:
        if self.target_system is not None and msg.get_srcSystem() != self.target_system:
            return []
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
            return []  # another component of the system (a camera, a companion), not PX4
        handler = _HANDLERS.get(kind)
        if handler is None:
            self.unknown += 1
            return []
        self.tel.stamps[kind] = now
        return handler(self, msg, now) or []

    def check(self, now: float) -> list[Event]:
        age = self.tel.age_s("HEARTBEAT", now)
        if not self.lost and "HEARTBEAT" in self.tel.stamps and age > HEARTBEAT_LOST_S:
            self.lost = True
            return [Event("heartbeat_lost", now, requested=False,
                          detail=f"no autopilot heartbeat for {age:.1f} s")]
        return []

    # ------------------------------------------------------------------ handlers
    def _heartbeat(self, msg, now):
        out: list[Event] = []
        if self.lost:
            self.lost = False
            out.append(Event("heartbeat_regained", now))
        t = self.tel
        mode = modes.decode(msg.custom_mode)
        armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        t.system_status = msg.system_status
        if t.mode and mode != t.mode:
            takeoff_done = t.mode == modes.TAKEOFF and mode == modes.HOLD
            ours = mode == self.expected_mode or (takeoff_done
                                                  and self.expected_mode == modes.TAKEOFF)
            why = "" if ours else ("failsafe" if msg.system_status == mav.MAV_STATE_CRITICAL
                                   else "changed by someone else")
            out.append(Event("mode_changed", now, t.mode, mode, ours, why))
        if "armed" in t.stamps and armed != t.armed:
            ours = armed == self.expected_armed or (
                not armed and self.expected_mode in (modes.LAND, modes.RETURN)
                and t.landed)
            why = "" if ours else ("landed" if t.landed and self.flew
                                   else "changed by someone else")
            out.append(Event("armed_changed", now, t.armed, armed, ours, why))
            self.flew = False
        t.mode, t.armed = mode, armed
        t.stamps["armed"] = now
        return out

    def _local_position(self, msg, now):
        self.tel.position_enu_m = tuple(frames.ned_to_enu(msg.x, msg.y, msg.z))
        self.tel.velocity_enu_m_s = tuple(frames.ned_to_enu(msg.vx, msg.vy, msg.vz))

    def _attitude(self, msg, now):
        self.tel.attitude_rad = (msg.roll, msg.pitch, frames.yaw_ned_to_enu(msg.yaw))

    def _global_position(self, msg, now):
        self.tel.global_position = (msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000,
                                    msg.relative_alt / 1000)

    def _gps(self, msg, now):
        self.tel.gps = (msg.fix_type, msg.satellites_visible)

    def _distance(self, msg, now):
        self.tel.lidar_m = msg.current_distance / 100.0

    def _ext_state(self, msg, now):
        self.tel.landed_state = msg.landed_state
        if self.tel.armed and msg.landed_state not in (mav.MAV_LANDED_STATE_ON_GROUND,
                                                       mav.MAV_LANDED_STATE_UNDEFINED):
            self.flew = True

    def _battery(self, msg, now):
        cells = [v for v in msg.voltages if v != 65535]
        self.tel.battery_v = sum(cells) / 1000 if cells else None
        if msg.battery_remaining >= 0:
            self.tel.battery_remaining = msg.battery_remaining / 100

    def _sys_status(self, msg, now):
        if self.tel.battery_v is None and msg.voltage_battery != 65535:
            self.tel.battery_v = msg.voltage_battery / 1000

    def _home(self, msg, now):
        self.tel.home = (msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000)

    def _statustext(self, msg, now):
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
        return [Event("status_text", now, None, msg.severity, True, text.rstrip("\x00"))]


def _ignore(self, msg, now):
    return None


_HANDLERS = {
    "HEARTBEAT": Tracker._heartbeat,
    "LOCAL_POSITION_NED": Tracker._local_position,
    "ATTITUDE": Tracker._attitude,
    "GLOBAL_POSITION_INT": Tracker._global_position,
    "GPS_RAW_INT": Tracker._gps,
    "DISTANCE_SENSOR": Tracker._distance,
    "EXTENDED_SYS_STATE": Tracker._ext_state,
    "BATTERY_STATUS": Tracker._battery,
    "SYS_STATUS": Tracker._sys_status,
    "HOME_POSITION": Tracker._home,
    "STATUSTEXT": Tracker._statustext,
    "COMMAND_ACK": _ignore,  # handled by the command table
    "ATTITUDE_QUATERNION": _ignore,
    "ALTITUDE": _ignore,
    "VFR_HUD": _ignore,
    "SYSTEM_TIME": _ignore,
    "PARAM_VALUE": _ignore,
}
