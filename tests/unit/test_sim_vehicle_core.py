"""The simulated PX4 vehicle driven message by message on simulated time (no real time, no
peer): PX4's arming checks, takeoff, OFFBOARD rules, the offboard-loss failsafe timeline,
land and auto-disarm, return, commands, parameters, message intervals, stream rates."""

from __future__ import annotations

import collections
import math

import pytest
from pymavlink.dialects.v20 import common as mav

from fleet.px4 import modes, packets
from fleet.sim import physics
from fleet.sim.vehicle import SimVehicle, VehicleConfig

GCS = mav.MAVLink(None, srcSystem=255, srcComponent=190)
DT = 0.01


_open: list = []


@pytest.fixture(autouse=True)
def _close_vehicles():
    yield
    while _open:
        _open.pop().close()


class Recorded(SimVehicle):
    """The real vehicle; what it sends is also kept (decoded) for the test to read."""

    def __init__(self, **kw):
        cfg = VehicleConfig(base_port_in=0, base_port_out=9, gps_warmup_s=1.0,
                            weather=physics.Weather(gust_sigma_m_s2=0.0), **kw)
        super().__init__(cfg, now=0.0)
        _open.append(self)
        self.now = 0.0
        self.out: list = []

    def est(self) -> tuple[float, float, float]:
        """The position estimate PX4 reports and flies to its set-points (truth + its error)."""
        return (self.s.e_m + self.est_err.e, self.s.n_m + self.est_err.n,
                self.s.u_m + self.est_err.u)

    def send(self, msg) -> None:
        self.out.append(mav.MAVLink(None).parse_buffer(msg.pack(self.mav))[0])

    def run(self, seconds: float, every=None) -> None:
        for _ in range(int(round(seconds / DT))):
            self.now += DT
            if every:
                every(self)
            self.step(self.now, DT)
            self.send_due(self.now)

    def deliver(self, msg) -> None:
        self.handle(mav.MAVLink(None).parse_buffer(msg.pack(GCS))[0], self.now)

    def command(self, cmd: int, *params: float) -> int:
        self.out.clear()
        self.deliver(packets.command_long(self.sysid, cmd, params))
        [ack] = [m for m in self.out if m.get_type() == "COMMAND_ACK"]
        assert ack.command == cmd and ack.target_system == 255
        return ack.result

    def setpoint(self, e, n, u) -> None:
        self.deliver(packets.position_target_enu(self.sysid, 0, e, n, u))

    def texts(self) -> list[str]:
        self.send_due(self.now)  # STATUSTEXT goes out with the next streams
        return [m.text for m in self.out if m.get_type() == "STATUSTEXT"]


ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mav.MAV_CMD_DO_SET_MODE
A, TR, DN, UNS = (mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_TEMPORARILY_REJECTED,
                  mav.MAV_RESULT_DENIED, mav.MAV_RESULT_UNSUPPORTED)


def _airborne(v: Recorded, alt=3.0) -> None:
    v.run(1.1)
    assert v.command(ARM, 1) == A
    assert v.command(mav.MAV_CMD_NAV_TAKEOFF, *packets.takeoff_params(488.0 + alt)) == A
    v.run(8.0)
    assert v.ap.mode == modes.HOLD and abs(v.est()[2] - alt) < 0.2  # its estimate is noisy


def test_no_arming_without_gps_fix_then_arms():
    v = Recorded()
    assert v.command(ARM, 1) == TR
    assert any("no 3D GPS fix" in t for t in v.texts())
    v.run(1.1)
    assert v.command(ARM, 1) == A and v.ap.armed


def test_no_arming_in_the_air_and_no_disarm_in_the_air_unless_forced():
    v = Recorded()
    _airborne(v)
    assert v.command(ARM, 0) == DN and v.ap.armed
    assert v.command(ARM, 0, 21196) == A and not v.ap.armed  # forced: it falls
    v.run(2.0)
    assert v.s.on_ground


def test_offboard_needs_a_fresh_setpoint():
    v = Recorded()
    v.run(1.1)
    assert v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD)) == TR
    v.setpoint(0, 0, 2)
    v.run(0.6)  # stale again
    assert v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD)) == TR
    v.setpoint(0, 0, 2)
    assert v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD)) == A


def test_offboard_loss_failsafe_holds_then_lands_then_disarms():
    v = Recorded()
    _airborne(v)
    v.setpoint(2.0, 0.0, 3.0)
    assert v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD)) == A
    v.run(3.0, every=lambda x: round(x.now * 100) % 5 or x.setpoint(2.0, 0.0, 3.0))
    assert v.ap.mode == modes.OFFBOARD and abs(v.est()[0] - 2.0) < 0.3
    last_sp = v.now
    seen = {}

    def watch(x):
        seen.setdefault(x.ap.mode, x.now)
        if not x.ap.armed:
            seen.setdefault("disarmed", x.now)

    v.run(15.0, every=watch)
    hold_at = seen[modes.HOLD] - last_sp
    assert 1.0 <= hold_at <= 1.0 + 2 * DT  # COM_OF_LOSS_T
    assert seen[modes.LAND] - seen[modes.HOLD] == pytest.approx(5.0, abs=2 * DT)  # COM_FAIL_ACT_T
    assert "disarmed" in seen and v.s.on_ground
    assert abs(v.est()[0] - 2.0) < 0.3  # held and landed where it was


def test_land_then_auto_disarm_after_com_disarm_land():
    v = Recorded()
    _airborne(v)
    assert v.command(mav.MAV_CMD_NAV_LAND) == A
    touchdown = []
    v.run(10.0, every=lambda x: x.s.on_ground and not touchdown and touchdown.append(x.now))
    assert touchdown and not v.ap.armed
    assert v.ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    assert v.now - touchdown[0] >= 2.0  # COM_DISARM_LAND


def test_preflight_auto_disarm():
    v = Recorded()
    v.run(1.1)
    v.command(ARM, 1)
    v.run(9.5)
    assert v.ap.armed
    v.run(0.6)
    assert not v.ap.armed


def test_return_climbs_flies_home_and_lands():
    v = Recorded()
    _airborne(v)
    v.params.values["RTL_RETURN_ALT"] = 6.0
    v.setpoint(8.0, 6.0, 3.0)
    v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD))
    v.run(6.0, every=lambda x: round(x.now * 100) % 5 or x.setpoint(8.0, 6.0, 3.0))
    assert math.hypot(v.est()[0] - 8.0, v.est()[1] - 6.0) < 0.3
    assert v.command(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == A
    top = []
    v.run(30.0, every=lambda x: top.append(x.est()[2]))
    assert max(top) == pytest.approx(6.0, abs=0.3)
    assert math.hypot(*v.est()[:2]) < 0.6 and v.s.on_ground and not v.ap.armed


def test_speed_and_acceleration_limits():
    v = Recorded()
    _airborne(v)
    v.params.values["MPC_XY_VEL_MAX"] = 12.0
    v.setpoint(200.0, 0.0, 3.0)
    v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD))
    speeds = []
    v.run(8.0, every=lambda x: (round(x.now * 100) % 5 or x.setpoint(200.0, 0.0, 3.0),
                                speeds.append(math.hypot(x.s.ve_m_s, x.s.vn_m_s))))
    acc = max(b - a for a, b in zip(speeds, speeds[1:])) / DT
    assert max(speeds) <= 12.0 + 1e-6 and max(speeds) > 11.0
    assert acc <= physics.Limits().acc_hor_m_s2 + 1e-6


def test_every_command_gets_an_ack():
    v = Recorded()
    assert v.command(mav.MAV_CMD_DO_MOTOR_TEST, 1) == UNS
    assert v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == A
    [ver] = [m for m in v.out if m.get_type() == "AUTOPILOT_VERSION"]
    assert ver.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == DN  # no fix
    v.run(1.1)
    assert v.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == A
    [home] = [m for m in v.out if m.get_type() == "HOME_POSITION"]
    assert home.latitude == int(47.397742 * 1e7) and home.altitude == 488000
    assert v.command(mav.MAV_CMD_REQUEST_MESSAGE, 424242) == UNS


def test_default_stream_rates_and_set_message_interval():
    v = Recorded()
    v.run(10.0)
    counts = collections.Counter(m.get_type() for m in v.out)
    for name, hz in (("HEARTBEAT", 1), ("ATTITUDE", 100), ("GLOBAL_POSITION_INT", 50),
                     ("LOCAL_POSITION_NED", 30), ("SYS_STATUS", 5), ("EXTENDED_SYS_STATE", 5),
                     ("DISTANCE_SENSOR", 10), ("ALTITUDE", 10), ("GPS_RAW_INT", 5),
                     ("BATTERY_STATUS", 0.5)):
        assert counts[name] == pytest.approx(10 * hz, rel=0.05, abs=1), name
    assert counts["HOME_POSITION"] in (4, 5)  # 0.5 Hz once the fix is there
    assert v.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 1e6 / 4) == A
    assert v.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_VFR_HUD, -1) == A
    v.out.clear()
    v.run(5.0)
    counts = collections.Counter(m.get_type() for m in v.out)
    assert counts["ATTITUDE"] == pytest.approx(20, abs=1) and counts["VFR_HUD"] == 0


def test_sys_status_health_and_heartbeat_modes():
    v = Recorded()
    v.run(0.5)
    st = [m for m in v.out if m.get_type() == "SYS_STATUS"][-1]
    assert not st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    v.run(1.0)
    st = [m for m in v.out if m.get_type() == "SYS_STATUS"][-1]
    for bit in (mav.MAV_SYS_STATUS_SENSOR_GPS, mav.MAV_SYS_STATUS_SENSOR_3D_GYRO,
                mav.MAV_SYS_STATUS_PREARM_CHECK):
        assert st.onboard_control_sensors_health & bit
    hb = [m for m in v.out if m.get_type() == "HEARTBEAT"][-1]
    assert (hb.autopilot, hb.type, modes.decode(hb.custom_mode)) == (
        mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR, modes.HOLD)


def test_parameter_protocol():
    v = Recorded()
    v.out.clear()
    v.deliver(mav.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    [pv] = v.out
    assert pv.param_id == "MIS_TAKEOFF_ALT" and pv.param_value == pytest.approx(2.5)
    v.out.clear()
    v.deliver(mav.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 4.0,
                                            mav.MAV_PARAM_TYPE_REAL32))
    assert v.out[0].param_value == 4.0 and v.params["MIS_TAKEOFF_ALT"] == 4.0
    v.out.clear()
    v.deliver(mav.MAVLink_param_request_list_message(1, 1))
    names = [m.param_id for m in v.out]
    assert "COM_OF_LOSS_T" in names and len(names) == v.out[0].param_count
    sysid = [m for m in v.out if m.param_id == "MAV_SYS_ID"][0]
    assert sysid.param_type == mav.MAV_PARAM_TYPE_INT32
    import struct
    assert struct.unpack("<i", struct.pack("<f", sysid.param_value))[0] == 1  # bytewise
    v.run(1.1)
    v.command(ARM, 1)
    v.command(mav.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 7)  # NaN altitude: MIS_TAKEOFF_ALT
    v.run(8.0)
    assert v.est()[2] == pytest.approx(4.0, abs=0.1)


def test_same_seed_same_flight_and_other_instances_differ():
    def flight(instance):
        v = Recorded(instance=instance, seed=3)
        v.cfg.weather = physics.Weather()  # gusts on
        _airborne(v)
        return v.s
    assert flight(0) == flight(0)
    assert flight(0) != flight(1)


def test_the_estimate_carries_a_wandering_metre_scale_error_the_truth_does_not():
    """The estimator's error model: about a metre RMS horizontally (over 400 seeded vehicles'
    boot draws), wandering by tens of centimetres a minute; one vehicle flies its estimate."""
    import random

    from fleet.sim.sensors import EstimatorSpec, Error3

    es = EstimatorSpec()
    boots = [Error3.stationary(es.bias_sigma_h_m, es.bias_sigma_v_m, random.Random(k))
             for k in range(400)]
    rms = math.sqrt(sum(b.e * b.e + b.n * b.n for b in boots) / len(boots))
    assert 0.7 < rms < 1.3, f"horizontal error RMS {rms:.2f} m"
    rng, b = random.Random(5), boots[0]
    walk = []
    for _ in range(20):  # 20 minutes in 0.5 s steps, the distance wandered each minute
        b0 = b
        for _ in range(120):
            b = b.step(0.5, es.bias_tau_s, es.bias_sigma_h_m, es.bias_sigma_v_m, rng)
        walk.append(math.hypot(b.e - b0.e, b.n - b0.n))
    assert 0.2 < sorted(walk)[10] < 1.5, f"wandered per minute: {walk}"
    v = Recorded(seed=4)
    _airborne(v)
    v.setpoint(2.0, 1.0, 3.0)
    v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD))
    v.run(8.0, every=lambda x: round(x.now * 100) % 5 or x.setpoint(2.0, 1.0, 3.0))
    assert math.dist(v.est()[:2], (2.0, 1.0)) < 0.3  # PX4 flies its estimate to the set-point
    assert math.hypot(v.s.e_m - 2.0, v.s.n_m - 1.0) > 0.3  # so the truth is off by the error
    lp = [m for m in v.out if m.get_type() == "LOCAL_POSITION_NED"][-1]
    assert math.isclose(lp.y, v.est()[0], abs_tol=0.05)  # and reports the estimate


def test_reposition_by_command_int_goes_to_the_gps_point():
    from fleet.px4 import frames

    v = Recorded()
    _airborne(v)
    lat, lon, alt = frames.enu_to_geodetic(-6.0, 3.0, 5.0, v.lat0, v.lon0, v.alt0)
    v.out.clear()
    v.deliver(mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_INT,
                                              mav.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0,
                                              float("nan"), int(lat * 1e7), int(lon * 1e7), alt))
    [ack] = [m for m in v.out if m.get_type() == "COMMAND_ACK"]
    assert ack.result == A and v.ap.mode == modes.HOLD
    v.run(10.0)
    assert math.dist(v.est(), (-6.0, 3.0, 5.0)) < 0.2


def test_offboard_velocity_setpoints_are_flown_in_enu():
    v = Recorded()
    _airborne(v)
    vel = packets.velocity_target_enu(1, 0, 1.0, -0.5, 0.2, yaw_rate_rad_s=None)
    v.deliver(vel)
    assert v.command(SET_MODE, *packets.set_mode_params(modes.OFFBOARD)) == A
    v.run(4.0, every=lambda x: round(x.now * 100) % 5 or x.deliver(vel))
    assert (v.s.ve_m_s, v.s.vn_m_s, v.s.vu_m_s) == pytest.approx((1.0, -0.5, 0.2), abs=0.05)
    assert v.s.e_m > 3.0 and v.s.n_m < -1.5 and v.s.u_m > 3.6


def test_garbage_datagrams_are_counted_and_the_vehicle_still_answers():
    import socket

    v = Recorded()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        port = v.sock.getsockname()[1]
        tx.sendto(b"\xfd\x09garbage that is not MAVLink", ("127.0.0.1", port))
        tx.sendto(b"\x00" * 300, ("127.0.0.1", port))
        tx.sendto(packets.command_long(1, mav.MAV_CMD_REQUEST_MESSAGE,
                                       (mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)).pack(GCS),
                  ("127.0.0.1", port))
        acks = []
        for _ in range(200):  # bounded: the datagrams are on loopback already
            v.on_readable(v.now)
            acks = [m for m in v.out if m.get_type() == "COMMAND_ACK"]
            if acks:
                break
        assert acks and acks[0].result == A
        assert v.statistics()["rx"] == 1 and v.statistics()["bad"] >= 1
    finally:
        tx.close()


def test_mission_download_is_empty_and_timesync_is_answered():
    v = Recorded()
    v.out.clear()
    v.deliver(mav.MAVLink_mission_request_list_message(1, 1, mav.MAV_MISSION_TYPE_MISSION))
    [count] = v.out
    assert (count.get_type(), count.count, count.target_system) == ("MISSION_COUNT", 0, 255)
    v.out.clear()
    v.deliver(mav.MAVLink_timesync_message(0, 123456789))
    [ts] = v.out
    assert ts.ts1 == 123456789 and ts.tc1 >= 0


def test_a_vehicle_away_from_the_world_origin_grabs_the_disc_under_it():
    """`fleet sim vehicles --spacing-m`: discs are placed from vehicle 0's home, so vehicle k's
    magnet must see itself at its own home in that frame (it once used its own frame)."""
    from fleet.sim import magnet
    from fleet.sim.world import Disc, World

    world = World(discs=[Disc(0, "red", 6.0, 0.0, 0.0)])
    v = SimVehicle(VehicleConfig(instance=2, base_port_in=0, base_port_out=9,
                                 magnet=magnet.MagnetSpec(success_rate=1.0)), now=0.0,
                   world=world)
    _open.append(v)
    v.place_in_world(6.0, 0.0)  # two vehicles along east at 3 m spacing
    assert v.world_pose()[:2] == (6.0 + v.s.e_m, v.s.n_m)
    v.magnet.grab()
    assert v.magnet.state.held == 0 and world.discs[0].held_by == v.sysid
