"""Conformance: MAVSDK (the C++ library PX4's own tests use, through its `mavsdk` Python
binding, which this project did not write) drives `fleet sim vehicle` as a PX4 SITL user would
first do: connect, wait until healthy (global position, home), set the takeoff altitude
(parameter protocol), arm, take off, start offboard, fly to a position, go to a GPS position
(goto_location), land.

The client runs in its own process (``python -m tests.system.test_mavsdk_conformance PORT``)
so that the native library cannot hang or crash pytest; it prints one JSON line per step.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from tests.conftest import ROOT
from tests.wait import wait_for

pytestmark = pytest.mark.system


def _step(name: str, **fields) -> None:
    print(json.dumps({"step": name, **fields}), flush=True)


def _poll(cond, timeout_s: float, what: str):
    return wait_for(cond, timeout_s, what, every_s=0.1)


def client(port: int) -> int:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard, PositionNedYaw
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = sdk.first_autopilot(10.0)
        if system is None:
            raise SystemExit("no autopilot found")
        _step("connected", sysid=system.get_system_id(), autopilot=str(system.autopilot_type()))
        tel, action, offboard = Telemetry(system), Action(system), Offboard(system)
        _poll(tel.health_all_ok, 15, "health all ok")
        h = tel.health()
        _step("healthy", global_ok=h.is_global_position_ok, home_ok=h.is_home_position_ok,
              armable=h.is_armable)
        action.set_takeoff_altitude(4.0)
        _step("takeoff_alt", value=action.get_takeoff_altitude())
        action.arm()
        _poll(tel.armed, 5, "armed")
        action.takeoff()
        _poll(lambda: tel.in_air() and tel.position().relative_altitude_m > 3.6, 20, "takeoff")
        _poll(lambda: tel.flight_mode() == FlightMode.HOLD, 10, "takeoff complete (HOLD)")
        _step("airborne", rel_alt_m=tel.position().relative_altitude_m)
        p = tel.position_velocity_ned().position
        offboard.set_position_ned(PositionNedYaw(p.north_m, p.east_m, -4.0, 0.0))
        offboard.start()
        _poll(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 3, "OFFBOARD")
        _step("offboard", mode=FlightMode(tel.flight_mode()).name)
        offboard.set_position_ned(PositionNedYaw(5.0, -3.0, -4.0, 90.0))

        def there():
            q = tel.position_velocity_ned().position
            return math.dist((q.north_m, q.east_m, q.down_m), (5.0, -3.0, -4.0)) < 0.5 and q

        q = _poll(there, 20, "offboard target")
        _step("arrived", north_m=q.north_m, east_m=q.east_m, down_m=q.down_m,
              heading_deg=tel.heading().heading_deg)
        offboard.stop()
        home = tel.home()
        goal = (home.latitude_deg + 4.0 / 111_195.0, home.longitude_deg)  # 4 m north of home
        action.goto_location(*goal, home.absolute_altitude_m + 4.0, 0.0)

        def at_goal():
            q = tel.position_velocity_ned().position
            return math.hypot(q.north_m - 4.0, q.east_m) < 0.5 and q

        q = _poll(at_goal, 20, "goto_location")
        _step("goto", north_m=q.north_m, east_m=q.east_m)
        action.land()
        _poll(lambda: not tel.in_air(), 20, "landed")
        _poll(lambda: not tel.armed(), 10, "auto-disarm")
        _step("landed", mode=FlightMode(tel.flight_mode()).name)
        return 0
    finally:
        sdk.destroy()


def test_mavsdk_flies_the_simulated_vehicle():
    from fleet.sim.process import SimProcess

    with SimProcess(count=1, extra=["--gps-warmup-s", "0.5", "--gps-drift-m", "0"]) as sim:
        try:
            out = subprocess.run([sys.executable, "-m", "tests.system.test_mavsdk_conformance",
                                  str(sim.port_out)], cwd=ROOT, capture_output=True, text=True,
                                 timeout=100)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(f"MAVSDK client hung:\n{exc.stdout}\n{exc.stderr}\n"
                                 f"{sim.log()}") from None
        steps = {}
        for line in out.stdout.splitlines():
            if line.startswith("{"):
                d = json.loads(line)
                steps[d["step"]] = d
        detail = f"stdout:\n{out.stdout}\nstderr:\n{out.stderr[-3000:]}\nsim:\n{sim.log()}"
        assert out.returncode == 0, detail
    assert steps["connected"]["sysid"] == 1, detail
    assert steps["healthy"]["global_ok"] and steps["healthy"]["home_ok"], detail
    assert steps["takeoff_alt"]["value"] == pytest.approx(4.0), detail
    assert steps["airborne"]["rel_alt_m"] == pytest.approx(4.0, abs=0.4), detail
    assert steps["offboard"]["mode"] == "OFFBOARD", detail
    assert steps["arrived"]["heading_deg"] == pytest.approx(90.0, abs=15.0), detail
    assert abs(steps["goto"]["north_m"] - 4.0) < 0.5, detail
    assert steps["landed"]["mode"] == "LAND", detail


if __name__ == "__main__":
    sys.exit(client(int(sys.argv[1])))
