"""The PX4 commander and navigator behaviour of the simulated vehicle, as a pure core.

``Autopilot`` holds the flight mode, arming state, home, the latest offboard setpoint and
the failsafe timers.  It is driven by ``command(...)`` (a COMMAND_LONG's fields, returns the
MAV_RESULT), ``setpoint(...)`` (one SET_POSITION_TARGET_LOCAL_NED in ENU) and
``tick(now, state)``, which turns the mode into physics :class:`Inputs`.  Every call takes
``now``; it never reads a clock and does no I/O.  What PX4 would say in STATUSTEXT is
appended to ``texts``.

Behaviour follows PX4 v1.14 defaults: arming needs a 3D GPS fix, being landed and an armable
mode; OFFBOARD needs setpoints at more than 2 Hz before the switch; losing them for
COM_OF_LOSS_T triggers the failsafe: hold for COM_FAIL_ACT_T, then land; landing ends in an
auto-disarm after COM_DISARM_LAND; an armed vehicle that never takes off disarms after
COM_DISARM_PRFLT; takeoff ends in hold at MIS_TAKEOFF_ALT (or the requested altitude).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import modes
from fleet.sim.params import Params
from fleet.sim.physics import Inputs, State

ACCEPTED = mav.MAV_RESULT_ACCEPTED
TEMP_REJECTED = mav.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mav.MAV_RESULT_DENIED
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED
FAILED = mav.MAV_RESULT_FAILED
FORCE_DISARM = 21196
ARMABLE = {modes.HOLD, modes.TAKEOFF, modes.OFFBOARD, modes.MISSION}
REACHABLE = {modes.HOLD, modes.TAKEOFF, modes.OFFBOARD, modes.LAND, modes.RETURN, modes.MISSION}


@dataclass
class Setpoint:
    """An offboard setpoint in ENU; ``None`` axes are free."""

    e_m: float | None = None
    n_m: float | None = None
    u_m: float | None = None
    ve_m_s: float = 0.0
    vn_m_s: float = 0.0
    vu_m_s: float = 0.0
    yaw_rad: float | None = None
    yaw_rate_rad_s: float = 0.0


class Autopilot:
    def __init__(self, params: Params, boot_s: float, gps_warmup_s: float = 1.0) -> None:
        self.p = params
        self.boot_s = boot_s
        self.gps_warmup_s = gps_warmup_s
        self.armed = False
        self.mode = modes.HOLD
        self.failsafe = False
        self.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
        self.texts: list[tuple[int, str]] = []
        self.sp: Setpoint | None = None
        self._sp_times: list[float] = []
        self._target: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._takeoff_u = 0.0
        self._takeoff_t0 = 0.0
        self._rtl_phase = ""
        self._armed_at = 0.0
        self._airborne_since_arm = False
        self._ground_since: float | None = boot_s
        self._failsafe_land_at: float | None = None
        self._pos = (0.0, 0.0, 0.0)

    # ----------------------------------------------------------------- inputs from MAVLink
    def gps_fix(self, now: float) -> bool:
        return now - self.boot_s >= self.gps_warmup_s

    def setpoint(self, sp: Setpoint, now: float) -> None:
        self.sp = sp
        self._sp_times.append(now)
        if len(self._sp_times) > 8:
            del self._sp_times[0]

    def stream_ok(self, now: float) -> bool:
        """PX4 takes OFFBOARD only while offboard setpoints arrive at more than 2 Hz: the
        last one must be younger than 0.5 s (as in PX4, one fresh setpoint is enough to
        switch; MAVSDK sends one, then switches, then keeps streaming)."""
        return bool(self._sp_times) and now - self._sp_times[-1] < 0.5

    def command(self, cmd: int, p: tuple[float, ...], now: float) -> int:
        handler = _HANDLERS.get(cmd)
        if handler is None:
            return UNSUPPORTED
        return handler(self, p, now)

    def set_mode(self, name: str | None, now: float) -> int:
        if name is None or name not in REACHABLE:
            self._say(mav.MAV_SEVERITY_CRITICAL, f"Switching to mode {name or '?'} is not possible")
            return TEMP_REJECTED
        if not self.gps_fix(now):
            self._say(mav.MAV_SEVERITY_CRITICAL, "No valid global position")
            return TEMP_REJECTED
        if name == modes.OFFBOARD and not self.stream_ok(now):
            self._say(mav.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
            return TEMP_REJECTED
        self._enter(name, now)
        return ACCEPTED

    # ----------------------------------------------------------------- commands
    def _cmd_arm(self, p: tuple[float, ...], now: float) -> int:
        if p[0] >= 0.5:
            if self.armed:
                return ACCEPTED
            why = self._arm_refusal(now)
            if why:
                self._say(mav.MAV_SEVERITY_CRITICAL, f"Arming denied: {why}")
                return TEMP_REJECTED
            self.armed, self._armed_at, self._airborne_since_arm = True, now, False
            if self.mode == modes.TAKEOFF:  # a takeoff asked for while disarmed starts now
                self._takeoff_t0, self._takeoff_t0_u = now, self._pos[2]
            self._say(mav.MAV_SEVERITY_INFO, "Armed by external command")
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if self.landed_state != mav.MAV_LANDED_STATE_ON_GROUND and int(p[1]) != FORCE_DISARM:
            self._say(mav.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return DENIED
        self._disarm("Disarmed by external command")
        return ACCEPTED

    def _arm_refusal(self, now: float) -> str:
        if not self.gps_fix(now):
            return "no 3D GPS fix"
        if self.landed_state != mav.MAV_LANDED_STATE_ON_GROUND:
            return "not landed"
        if self.mode not in ARMABLE:
            return f"mode {self.mode} is not armable"
        if self.mode == modes.OFFBOARD and not self.stream_ok(now):
            return "offboard setpoints are not streaming"
        return ""

    def _cmd_takeoff(self, p: tuple[float, ...], now: float) -> int:
        if not self.gps_fix(now):
            return TEMP_REJECTED
        alt_amsl = p[6]
        self._takeoff_u = (alt_amsl - self.home_amsl_m) if math.isfinite(alt_amsl) else \
            self.p["MIS_TAKEOFF_ALT"]
        self._enter(modes.TAKEOFF, now)
        return ACCEPTED

    def _cmd_do_set_mode(self, p: tuple[float, ...], now: float) -> int:
        if not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        return self.set_mode(modes.from_main_sub(int(p[1]), int(p[2])), now)

    def reposition(self, e_m: float, n_m: float, u_m: float, now: float) -> int:
        """MAV_CMD_DO_REPOSITION (MAVSDK's goto_location): hold at a new point."""
        if not self.armed or self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            return TEMP_REJECTED
        self._enter(modes.HOLD, now)
        self._target = (e_m, n_m, u_m)
        return ACCEPTED

    def _cmd_land(self, p, now):
        return self.set_mode(modes.LAND, now)

    def _cmd_rtl(self, p, now):
        return self.set_mode(modes.RETURN, now)

    def _cmd_loiter(self, p, now):
        return self.set_mode(modes.HOLD, now)

    # ----------------------------------------------------------------- the tick
    home_amsl_m = 0.0  # set by the vehicle from its --alt

    def tick(self, now: float, s: State) -> Inputs:
        self._pos = (s.e_m, s.n_m, s.u_m)
        self._land_detector(now, s)
        if self.mode == modes.OFFBOARD and self.sp is not None and self._sp_times \
                and now - self._sp_times[-1] > self.p["COM_OF_LOSS_T"]:
            self._say(mav.MAV_SEVERITY_CRITICAL, "Failsafe: offboard control lost, holding")
            self._enter(modes.HOLD, now)
            self.failsafe = True
            self._failsafe_land_at = now + self.p["COM_FAIL_ACT_T"]
        if self._failsafe_land_at is not None and now >= self._failsafe_land_at:
            self._failsafe_land_at = None
            self._say(mav.MAV_SEVERITY_CRITICAL, "Failsafe: landing")
            self._enter(modes.LAND, now)
            self.failsafe = True
        if not self.armed:
            return Inputs(armed=False)
        return self._mode_inputs(now, s)

    def _mode_inputs(self, now: float, s: State) -> Inputs:
        e, n, u = self._target
        m = self.mode
        if m == modes.TAKEOFF:
            ramp = self._takeoff_t0_u + self.p["MPC_TKO_SPEED"] * (now - self._takeoff_t0)
            if s.u_m >= self._takeoff_u - 0.05:
                self._enter(modes.HOLD, now)
            return Inputs(True, e, n, min(ramp, self._takeoff_u), vu_m_s=0.0)
        if m == modes.OFFBOARD and self.sp is not None:
            sp = self.sp
            return Inputs(True, sp.e_m, sp.n_m, sp.u_m, sp.ve_m_s, sp.vn_m_s, sp.vu_m_s,
                          sp.yaw_rad, sp.yaw_rate_rad_s)
        if m == modes.LAND:
            return Inputs(True, e, n, None, vu_m_s=-self.p["MPC_LAND_SPEED"])
        if m == modes.RETURN:
            return self._rtl_inputs(now, s)
        if self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            return Inputs(True, None, None, None, vu_m_s=-0.3)  # idle on the ground
        return Inputs(True, e, n, u)

    def _rtl_inputs(self, now: float, s: State) -> Inputs:
        alt = max(self.p["RTL_RETURN_ALT"], self._target[2])
        if self._rtl_phase == "climb":
            if s.u_m >= alt - 0.3:
                self._rtl_phase = "home"
            return Inputs(True, self._target[0], self._target[1], alt)
        if self._rtl_phase == "home":
            if math.hypot(s.e_m, s.n_m) < self.p["NAV_ACC_RAD"] * 0.25:
                self._rtl_phase = "land"
            return Inputs(True, 0.0, 0.0, alt)
        return Inputs(True, 0.0, 0.0, None, vu_m_s=-self.p["MPC_LAND_SPEED"])

    def _land_detector(self, now: float, s: State) -> None:
        if s.on_ground:
            if self._ground_since is None:
                self._ground_since = now
            if now - self._ground_since >= 0.3:
                self.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
        else:
            self._ground_since = None
            self._airborne_since_arm = self._airborne_since_arm or self.armed
            self.landed_state = {modes.TAKEOFF: mav.MAV_LANDED_STATE_TAKEOFF,
                                 modes.LAND: mav.MAV_LANDED_STATE_LANDING}.get(
                self.mode, mav.MAV_LANDED_STATE_IN_AIR)
        if self.armed and self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND:
            grounded = now - (self._ground_since if self._ground_since is not None else now)
            if self._airborne_since_arm and grounded >= self.p["COM_DISARM_LAND"]:
                self._disarm("Disarmed by landing")
            elif not self._airborne_since_arm and self.mode != modes.TAKEOFF \
                    and now - self._armed_at >= self.p["COM_DISARM_PRFLT"]:
                self._disarm("Disarmed by auto preflight disarming")

    # ----------------------------------------------------------------- helpers
    def _enter(self, name: str, now: float) -> None:
        e, n, u = self._pos
        self.failsafe = False
        self._failsafe_land_at = None
        self.mode = name
        self._target = (e, n, u)
        if name == modes.TAKEOFF:
            self._takeoff_t0, self._takeoff_t0_u = now, u
        if name == modes.RETURN:
            self._rtl_phase = "climb"

    def _disarm(self, why: str) -> None:
        self.armed = False
        self._say(mav.MAV_SEVERITY_INFO, why)

    def _say(self, severity: int, text: str) -> None:
        self.texts.append((severity, text))

    _takeoff_t0_u = 0.0


_HANDLERS = {
    mav.MAV_CMD_COMPONENT_ARM_DISARM: Autopilot._cmd_arm,
    mav.MAV_CMD_NAV_TAKEOFF: Autopilot._cmd_takeoff,
    mav.MAV_CMD_DO_SET_MODE: Autopilot._cmd_do_set_mode,
    mav.MAV_CMD_NAV_LAND: Autopilot._cmd_land,
    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: Autopilot._cmd_rtl,
    mav.MAV_CMD_NAV_LOITER_UNLIM: Autopilot._cmd_loiter,
}
