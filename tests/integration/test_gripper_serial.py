"""The serial gripper backend over a real pty pair, with the simulated Arduino
(:class:`fleet.sim.gripper_device.GripperDevice`) in a thread on the other end."""

from __future__ import annotations

import os
import threading
import time

import pytest


from fleet.gripper.base import GripperError
from fleet.gripper.serial_backend import SerialGripper
from fleet.sim import magnet
from fleet.sim.gripper_device import GripperDevice, serve
from fleet.sim.world import Disc, World
from tests.conftest import wait_for


@pytest.fixture
def rig():
    world = World([Disc(1, "green", 0.0, 0.0, u_m=0.3), Disc(2, "red", 3.0, 0.0, u_m=0.3)])
    pose = [0.0, 0.0, 2.0]
    device, slave = GripperDevice.on_new_pty(
        magnet.Magnet(world, 4, lambda: tuple(pose), magnet.MagnetSpec(success_rate=1.0)))
    master = device.fd
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(device, stop, time.monotonic), daemon=True)
    thread.start()
    grip = SerialGripper(os.ttyname(slave), stale_s=0.5)
    try:
        yield grip, device, world, pose, stop
    finally:
        grip.close()
        stop.set()
        thread.join(2.0)
        os.close(slave)
        os.close(master)


def test_ping_and_button_streams(rig):
    grip, device, *_ = rig
    grip.ping()
    wait_for(lambda: grip.stats["lines"] >= 5, 3.0, "button lines at 10 Hz")
    assert grip.held() is False


def test_centred_descent_grabs_release_drops_at_the_drone(rig):
    grip, device, world, pose, _ = rig
    grip.grab()
    assert device.commands == ["G"]
    assert grip.held() is False  # ready, but nothing under the pad
    pose[2] = 0.3  # comes down centred on disc 1
    assert grip.wait_held(True, 2.0)
    assert world.discs[0].held_by == 4
    pose[:] = [8.0, -2.0, 2.0]  # carried away
    wait_for(lambda: world.discs[0].e_m == 8.0, 2.0, "disc moves with the drone")
    assert grip.held() is True
    grip.release()
    assert grip.wait_held(False, 2.0)
    d = world.discs[0]
    assert (d.e_m, d.n_m, d.u_m, d.held_by) == (8.0, -2.0, 0.0, None)


def test_off_centre_descent_does_not_grab(rig):
    grip, device, world, pose, _ = rig
    grip.grab()
    pose[:] = [3.12, 0.0, 0.3]  # 12 cm off disc 2's centre
    wait_for(lambda: device.state.tries == 1, 2.0, "contact with disc 2")
    assert not grip.wait_held(True, 0.3)
    assert grip.held() is False and world.discs[1].held_by is None


def test_silent_device_is_an_error_not_nothing_held(rig):
    grip, device, world, pose, stop = rig
    assert grip.wait_held(False, 2.0)
    stop.set()  # the Arduino hangs
    wait_for(lambda: _raises(grip.held), 3.0, "stale button state")
    with pytest.raises(GripperError, match="stale"):
        grip.held()
    with pytest.raises(GripperError, match="no OK for 'G'"):
        grip.timeout_s = 0.1
        grip.grab()


def _raises(fn) -> bool:
    try:
        fn()
    except GripperError:
        return True
    return False
