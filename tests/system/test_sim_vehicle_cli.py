"""`fleet sim vehicle --instance I` as PX4 SITL instance I: ports, ids and what pymavlink's own
mavutil (not our code) sees; stopping it is a heartbeat loss for the link."""

from __future__ import annotations

import subprocess
import sys

import pytest
from pymavlink import mavutil

from fleet.px4 import Px4Link
from fleet.sim.process import free_udp_block

pytestmark = pytest.mark.system


def test_single_vehicle_instance_ports_ids_params_and_heartbeat_loss():
    base_in, base_out = free_udp_block(3), free_udp_block(3)
    proc = subprocess.Popen([sys.executable, "-c", "from fleet.cli import entry; entry()", "sim",
                             "vehicle", "--instance", "2", "--base-port-in", str(base_in),
                             "--base-port-out", str(base_out), "--gps-warmup-s", "0.2"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{base_out + 2}", source_system=255)
        try:
            hb = conn.wait_heartbeat(timeout=10)
            assert hb is not None, "no heartbeat"
            assert (hb.get_srcSystem(), hb.get_srcComponent()) == (3, 1)
            assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
            assert conn.flightmode == "LOITER"  # pymavlink's name for PX4 AUTO.LOITER (HOLD)
            conn.param_fetch_one("MIS_TAKEOFF_ALT")
            pv = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
            assert pv is not None and pv.param_id == "MIS_TAKEOFF_ALT"
            assert pv.param_value == pytest.approx(2.5)
        finally:
            conn.close()
        link = Px4Link(2, base_port=base_out)
        try:
            link.wait_heartbeat(10)
            proc.terminate()
            assert proc.wait(10) == 0
            ev = link.wait_event("heartbeat_lost", 6)
            assert not ev.requested and "no autopilot heartbeat" in ev.detail
        finally:
            link.close()
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate(timeout=5)[0]
    assert f"listening on 127.0.0.1:{base_in + 2}" in out, out
    assert "Traceback" not in out, out
