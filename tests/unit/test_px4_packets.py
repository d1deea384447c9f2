"""Pure packet builders and the telemetry tracker (events for what we did not ask for)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import modes, packets
from fleet.px4.telemetry import HEARTBEAT_LOST_S, Tracker

ENC = mav.MAVLink(None, srcSystem=1, srcComponent=1)


def _wire(msg):
    """Encode and decode, as the autopilot would see it."""
    dec = mav.MAVLink(None)
    return dec.parse_buffer(msg.pack(ENC))[0]


def test_position_setpoint_is_ned_on_the_wire():
    m = _wire(packets.position_target_enu(1, 10, e_m=3.0, n_m=4.0, u_m=2.5,
                                          yaw_rad=math.radians(90)))
    assert (m.x, m.y, m.z) == (4.0, 3.0, -2.5)
    assert m.coordinate_frame == mav.MAV_FRAME_LOCAL_NED
    assert m.type_mask & 0b111 == 0 and m.type_mask & 0b111000 == 0b111000
    assert not m.type_mask & (1 << 10) and abs(m.yaw) < 1e-6  # ENU north = NED 0


def test_a_position_setpoint_may_carry_the_targets_velocity_to_feed_forward():
    m = _wire(packets.position_target_enu(1, 10, 3.0, 4.0, 2.5, vel_enu_m_s=(0.05, -0.02, 0.0)))
    assert (m.x, m.y, m.z) == (4.0, 3.0, -2.5)
    assert (round(m.vx, 6), round(m.vy, 6)) == (-0.02, 0.05), "NED: north first"
    assert m.type_mask & 0b111 == 0 and m.type_mask & 0b111000 == 0, "position and velocity"


def test_velocity_setpoint_is_ned_on_the_wire():
    m = _wire(packets.velocity_target_enu(1, 10, 1.0, -2.0, 0.5, yaw_rate_rad_s=0.2))
    assert (m.vx, m.vy, round(m.vz, 6)) == (-2.0, 1.0, -0.5)
    assert m.type_mask & 0b111 == 0b111 and m.type_mask & 0b111000 == 0
    assert round(m.yaw_rate, 6) == -0.2  # CCW in ENU is negative (CW-positive) in NED


def test_command_params():
    assert packets.set_mode_params(modes.OFFBOARD) == (1.0, 6.0, 0.0)
    assert packets.set_mode_params(modes.LAND) == (1.0, 4.0, 6.0)
    p = packets.takeoff_params(491.0)
    assert p[6] == 491.0 and math.isnan(p[0])
    assert packets.arm_params(False, force=True) == (0.0, 21196.0)
    assert packets.command_name(mav.MAV_CMD_DO_SET_MODE) == "MAV_CMD_DO_SET_MODE"
    assert packets.result_name(mav.MAV_RESULT_DENIED) == "DENIED"


def _hb(mode: str, armed: bool, status=mav.MAV_STATE_ACTIVE):
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return _wire(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                               base, modes.encode(mode), status, 3))


def test_tracker_reports_what_we_did_not_ask_for():
    tr = Tracker(target_system=1)
    assert tr.update(_hb(modes.HOLD, False), 0.0) == []
    tr.expect_armed(True)
    [ev] = tr.update(_hb(modes.HOLD, True), 1.0)
    assert ev.kind == "armed_changed" and ev.requested
    tr.expect_mode(modes.OFFBOARD)
    [ev] = tr.update(_hb(modes.OFFBOARD, True), 2.0)
    assert ev.requested
    [ev] = tr.update(_hb(modes.HOLD, True, mav.MAV_STATE_CRITICAL), 3.0)
    assert (ev.kind, ev.old, ev.new, ev.requested, ev.detail) == (
        "mode_changed", modes.OFFBOARD, modes.HOLD, False, "failsafe")
    [ev] = tr.update(_hb(modes.POSCTL, True), 4.0)
    assert (ev.requested, ev.detail) == (False, "changed by someone else")
    [ev] = tr.update(_hb(modes.POSCTL, False), 5.0)
    assert (ev.kind, ev.requested, ev.detail) == ("armed_changed", False, "changed by someone else")


def test_tracker_heartbeat_loss_and_return():
    tr = Tracker(target_system=1)
    tr.update(_hb(modes.HOLD, False), 10.0)
    assert tr.check(10.0 + HEARTBEAT_LOST_S - 0.1) == []
    [ev] = tr.check(10.0 + HEARTBEAT_LOST_S + 0.1)
    assert ev.kind == "heartbeat_lost" and not ev.requested
    assert tr.check(20.0) == []  # reported once
    [ev] = tr.update(_hb(modes.HOLD, False), 21.0)
    assert ev.kind == "heartbeat_regained"


def test_tracker_telemetry_in_enu_with_ages():
    tr = Tracker(target_system=1)
    tr.update(_wire(mav.MAVLink_local_position_ned_message(0, 4.0, 3.0, -2.0, 1.0, 0.5, -0.2)), 7.0)
    tr.update(_wire(mav.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0, 0, 0)), 7.0)
    t = tr.tel
    assert t.position_enu_m == (3.0, 4.0, 2.0)
    assert tuple(round(v, 6) for v in t.velocity_enu_m_s) == (0.5, 1.0, 0.2)
    assert math.isclose(t.attitude_rad[2], math.pi / 2)  # NED yaw 0 = facing north = ENU 90°
    assert t.age_s("LOCAL_POSITION_NED", 8.5) == 1.5 and t.age_s("HOME_POSITION", 8.5) == math.inf


def test_tracker_ignores_other_systems():
    tr = Tracker(target_system=2)
    assert tr.update(_hb(modes.HOLD, True), 0.0) == [] and tr.tel.mode == ""
