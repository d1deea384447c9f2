"""The simulator's camera side and the worker's pose memory, pure: the lean of the camera, the
delivery schedule (latency, drops, stalls in order), the pose at a capture instant."""

from __future__ import annotations

import math
import random

import pytest

from fleet.sim.camera_server import Delivery, DeliverySpec, camera_pose
from fleet.worker.pose_history import Pose, PoseHistory, camera_position


def test_a_leaning_camera_looks_ahead_of_the_point_below_and_the_worker_agrees():
    # accelerating north with yaw north: nose down (PX4 pitch < 0), the camera looks behind
    p = camera_pose(0.0, 0.0, 2.8, 0.0, -0.1, math.pi / 2, 0.2)
    assert p.n_m == pytest.approx(3.0 * math.tan(-0.1)) and abs(p.e_m) < 1e-9 and p.u_m == 3.0
    # rolled right side down: the camera axis swings left of the track
    p = camera_pose(0.0, 0.0, 2.8, 0.1, 0.0, 0.0, 0.2)  # yaw east: left is north
    assert p.n_m == pytest.approx(3.0 * math.tan(0.1)) and abs(p.e_m) < 1e-9
    rng = random.Random(1)
    for _ in range(50):
        e, n, yaw = (rng.uniform(-5, 5) for _ in range(3))
        u, roll, pitch = rng.uniform(0.5, 4), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)
        sim = camera_pose(e, n, u, roll, pitch, yaw, 0.2)
        assert camera_position(Pose(e, n, u, roll, pitch, yaw), 0.2) == pytest.approx(
            (sim.e_m, sim.n_m, sim.u_m), abs=1e-9)


def test_delivery_latency_drops_and_stalls_keep_the_order():
    d = Delivery(DeliverySpec(), random.Random(7))
    caps = [k / 15 for k in range(3000)]
    dues = [d.due_s(c) for c in caps]
    kept = [(c, t) for c, t in zip(caps, dues) if t is not None]
    drop = 1 - len(kept) / len(caps)
    assert 0.015 < drop < 0.05, drop
    lat = sorted(t - c for c, t in kept)
    assert lat[0] >= 0.18 and 0.18 <= lat[len(lat) // 2] <= 0.22  # median in MBZIRC's range
    assert lat[-1] > 0.3  # stalls happen
    assert all(a[1] <= b[1] for a, b in zip(kept, kept[1:]))  # in order, as a camera sends


def test_pose_history_interpolates_at_the_capture_instant_and_refuses_outside_it():
    h = PoseHistory(span_s=1.0, ahead_s=0.1)
    assert h.at(0.0) is None
    for k in range(100):  # 20 Hz, flying east at 2 m/s, yaw wrapping through pi
        t = k * 0.05
        h.add(t, Pose(2.0 * t, 0.0, 3.0, 0.0, 0.0, math.remainder(3.0 + t, math.tau)))
    p = h.at(4.825)
    assert p.e_m == pytest.approx(9.65) and math.remainder(p.yaw_rad - (3.0 + 4.825),
                                                           math.tau) == pytest.approx(0.0)
    h.add(4.95, Pose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # the same sample again: ignored
    assert h.at(4.95).e_m == pytest.approx(9.9)
    assert h.at(3.5) is None  # older than the span
    assert h.at(5.1) is None  # too far after the newest pose
    assert h.at(5.0).e_m == pytest.approx(9.9)  # just after: the newest
