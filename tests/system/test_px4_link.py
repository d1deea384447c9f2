"""The PX4 link against the simulated PX4 vehicle, as real processes: one `fleet sim vehicles`
process with two vehicles, and two flights in real time, flown at the same time to keep the
suite short (each flight reports its own failure)."""

from __future__ import annotations

import math
import socket
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from pymavlink.dialects.v20 import common as mav

from fleet.px4 import CommandRejected, Px4Link, modes, packets
from fleet.sim.process import SimProcess

pytestmark = pytest.mark.system


class OtherGcs:
    """Someone else on the vehicle's link (a pilot's ground station): sysid 255."""

    def __init__(self, port: int) -> None:
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.mav = mav.MAVLink(None, srcSystem=255, srcComponent=mav.MAV_COMP_ID_MISSIONPLANNER)

    def command(self, target: int, command: int, params: tuple[float, ...]) -> None:
        self.sock.sendto(packets.command_long(target, command, params).pack(self.mav), self.addr)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(scope="module")
def sim():
    with SimProcess(count=2, extra=["--gps-warmup-s", "0.5", "--gps-drift-m", "0"]) as proc:
        try:
            yield proc
        finally:
            rc = proc.stop()
            log = proc.log()
            assert "Traceback" not in log, log
            assert rc == 0, log


def _connect(sim: SimProcess, instance: int) -> Px4Link:
    link = Px4Link(instance, base_port=sim.port_out)
    link.wait_ready(15)
    return link


def _near(t, e, n, u, tol):
    p = t.position_enu_m
    return p is not None and math.dist(p, (e, n, u)) < tol


def _flight_takeoff_square_land(sim):
    link = _connect(sim, 0)
    try:
        # OFFBOARD without a prior setpoint stream: PX4 refuses, and the error says so.
        with pytest.raises(CommandRejected) as err:
            link.start_offboard_unprimed()
        assert str(err.value) == ("MAV_CMD_DO_SET_MODE rejected: TEMPORARILY_REJECTED "
                                  "(while starting offboard)")
        link.arm()
        link.takeoff(3.0)
        link.wait_until(lambda t: t.mode == modes.HOLD and _near(t, 0, 0, 3.0, 0.6), 20,
                        "takeoff to 3 m")
        link.wait_until(lambda t: abs(math.hypot(*t.velocity_enu_m_s)) < 0.15, 5, "settled")
        assert abs(link.telemetry().position_enu_m[2] - 3.0) < 0.3
        e0, n0, _ = link.telemetry().position_enu_m
        link.set_position_enu(e0, n0, 3.0)
        link.start_offboard()
        link.wait_until(lambda t: t.mode == modes.OFFBOARD, 3, "OFFBOARD")
        for ce, cn in ((4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0)):
            link.set_position_enu(ce, cn, 3.0)
            link.wait_until(lambda t: _near(t, ce, cn, 3.0, 0.5)
                            and math.hypot(*t.velocity_enu_m_s) < 0.3, 15, f"corner {ce},{cn}")
            assert _near(link.telemetry(), ce, cn, 3.0, 0.5)
        link.land()
        link.wait_until(lambda t: t.landed, 15, "touchdown")
        link.disarm()
        link.wait_until(lambda t: not t.armed, 3, "disarmed")
        events = [e for e in link.events_nowait() if e.kind != "status_text"]
        assert [e for e in events if not e.requested] == []
        assert [(e.old, e.new) for e in events if e.kind == "mode_changed"] == [
            (modes.HOLD, modes.TAKEOFF), (modes.TAKEOFF, modes.HOLD),
            (modes.HOLD, modes.OFFBOARD), (modes.OFFBOARD, modes.LAND)]
        tel = link.telemetry()
        assert tel.lidar_m is not None and tel.lidar_m < 0.5
        assert tel.battery_remaining is not None and 0.5 < tel.battery_remaining < 1.0
        assert link.statistics()["retries"] == 0
    finally:
        link.close()


def _flight_foreign_disarm_failsafe_foreign_mode(sim):
    link = _connect(sim, 1)
    other = OtherGcs(sim.port_in + 1)
    try:
        link.arm()
        link.wait_until(lambda t: t.armed, 3, "armed")
        other.command(2, mav.MAV_CMD_COMPONENT_ARM_DISARM, packets.arm_params(False))
        ev = link.wait_event("armed_changed", 3, requested=False)
        assert (ev.old, ev.new, ev.detail) == (True, False, "changed by someone else")

        link.arm()
        link.takeoff(3.0)
        link.wait_until(lambda t: t.mode == modes.HOLD and _near(t, 0, 0, 3.0, 0.5), 20,
                        "takeoff")
        link.set_position_enu(1.0, 1.0, 3.0)
        link.start_offboard()
        link.wait_until(lambda t: t.mode == modes.OFFBOARD, 3, "OFFBOARD")
        link.events_nowait()
        stopped = time.monotonic()
        link.stop_stream()  # the worker "dies": no more setpoints
        text = link.wait_event("status_text", 3)
        while "offboard" not in text.detail.lower():
            text = link.wait_event("status_text", 3)
        assert 0.8 <= text.stamp_s - stopped <= 1.6, text.stamp_s - stopped
        ev = link.wait_event("mode_changed", 3, requested=False)
        assert (ev.old, ev.new, ev.detail) == (modes.OFFBOARD, modes.HOLD, "failsafe")
        assert ev.stamp_s - stopped <= 2.7

        # The pilot's ground station lands it: reported as a change we did not ask for.
        other.command(2, mav.MAV_CMD_DO_SET_MODE, packets.set_mode_params(modes.LAND))
        ev = link.wait_event("mode_changed", 3, requested=False)
        assert (ev.old, ev.new, ev.detail) == (modes.HOLD, modes.LAND, "changed by someone else")
        ev = link.wait_event("armed_changed", 15, requested=False)
        assert (ev.old, ev.new, ev.detail) == (True, False, "landed")
    finally:
        other.close()
        link.close()


def test_two_flights_at_once(sim):
    """Vehicle 1: refused OFFBOARD, takeoff, square, land, disarm.  Vehicle 2: disarm by
    someone else, offboard-loss failsafe, mode change by someone else, auto-disarm."""
    with ThreadPoolExecutor(2) as pool:
        futures = {name: pool.submit(fn, sim) for name, fn in (
            ("square", _flight_takeoff_square_land),
            ("faults", _flight_foreign_disarm_failsafe_foreign_mode))}
    errors = {name: f.exception() for name, f in futures.items() if f.exception()}
    for name, exc in errors.items():
        raise AssertionError(f"flight {name!r} failed: {exc!r}\nsim log:\n{sim.log()}") from exc
