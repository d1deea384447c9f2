"""The gripper end to end: `fleet sim vehicles` serves each vehicle's gripper Arduino on a pty;
the PX4 link flies and the serial backend reads the button, as the worker would on a drone.
One short flight: an off-centre descent onto one disc (no grab), a centred one onto another
(grab), carry, release."""

from __future__ import annotations

import math

import pytest

from fleet.px4 import Px4Link, modes
from fleet.sim.process import SimProcess

pytestmark = pytest.mark.system

STAND_M = 0.3  # discs on stands, as in the paper's tests


def _goto(link, e, n, u, tol=0.08, timeout_s=12.0):
    link.set_position_enu(e, n, u)
    link.wait_until(lambda t: math.dist(t.position_enu_m, (e, n, u)) < tol
                    and math.hypot(*t.velocity_enu_m_s) < 0.15, timeout_s, f"at {e},{n},{u}")


def test_descents_grab_only_when_centred_and_button_tells_the_truth(tmp_path):
    from fleet.gripper.serial_backend import SerialGripper

    extra = ["--gps-warmup-s", "0.5", "--gps-drift-m", "0", "--no-wind", "--grip-success", "1.0",
             "--gripper-pty-dir", str(tmp_path),
             "--disc", f"0,2,red,{STAND_M}", "--disc", f"2.12,0,blue,{STAND_M}"]
    with SimProcess(count=1, extra=extra) as sim:
        link = Px4Link(0, base_port=sim.port_out)
        grip = None
        try:
            link.wait_ready(15)
            grip = SerialGripper(str(tmp_path / "gripper-0"))
            grip.ping()
            assert grip.wait_held(False, 2.0)
            link.arm()
            link.takeoff(1.5)
            link.wait_until(lambda t: t.mode == modes.HOLD, 15, "takeoff done")
            link.set_position_enu(0.0, 0.0, 1.5)
            link.start_offboard()
            grip.grab()
            # Off-centre: 12 cm beside the blue disc's centre, down onto its top face.
            _goto(link, 2.0, 0.0, 1.0)
            _goto(link, 2.0, 0.0, STAND_M - 0.02, tol=0.05)
            assert not grip.wait_held(True, 0.5)
            assert grip.held() is False
            # Centred on the red disc.
            _goto(link, 0.0, 2.0, 1.0)
            _goto(link, 0.0, 2.0, STAND_M - 0.02, tol=0.05)
            assert grip.wait_held(True, 2.0)
            _goto(link, -2.0, -2.0, 1.5, tol=0.3)
            assert grip.held() is True  # still carried
            grip.release()
            assert grip.wait_held(False, 2.0)
            link.land()
            link.wait_until(lambda t: t.landed, 15, "touchdown")
        except Exception as exc:
            raise AssertionError(f"{exc!r}\nsim log:\n{sim.log()}") from exc
        finally:
            if grip is not None:
                grip.close()
            link.close()
        assert "Traceback" not in sim.log(), sim.log()
