"""The pure physics and sensor models of the simulated vehicle."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from fleet.sim import physics
from fleet.sim.sensors import Error3, GpsSpec, LidarSpec, lidar_range_m

CALM = physics.Weather(gust_sigma_m_s2=0.0)


def _fly(inputs, seconds, s=None, seed=0, weather=CALM, dt=0.01):
    rng = random.Random(seed)
    s = s or physics.State(u_m=5.0, on_ground=False)
    trace = []
    for _ in range(int(seconds / dt)):
        s = physics.step(s, inputs, dt, rng, weather=weather)
        trace.append(s)
    return s, trace


def test_position_loop_converges_without_overshooting_the_limits():
    s, trace = _fly(physics.Inputs(True, 10.0, -5.0, 8.0), 15.0)
    assert math.dist((s.e_m, s.n_m, s.u_m), (10.0, -5.0, 8.0)) < 0.05
    assert max(t.vu_m_s for t in trace) <= physics.Limits().z_vel_up_m_s + 1e-9
    assert max(t.e_m for t in trace) < 10.3  # a damped response, not a ringing one


def test_descent_speed_limit_and_touchdown():
    s, trace = _fly(physics.Inputs(True, 0.0, 0.0, None, vu_m_s=-5.0), 6.0)
    assert min(t.vu_m_s for t in trace) >= -physics.Limits().z_vel_down_m_s - 1e-9
    assert s.on_ground and s.u_m == 0.0 and s.vu_m_s == 0.0


def test_motors_off_in_the_air_falls():
    s, trace = _fly(physics.Inputs(False), 2.0)
    assert s.on_ground
    assert min(t.vu_m_s for t in trace) < -5.0  # free fall from 5 m reaches ~9.9 m/s


def test_gusts_push_the_vehicle_about_and_the_seed_decides_how():
    hover = physics.Inputs(True, 0.0, 0.0, 5.0)
    a, _ = _fly(hover, 20.0, seed=1, weather=physics.Weather())
    b, _ = _fly(hover, 20.0, seed=1, weather=physics.Weather())
    c, _ = _fly(hover, 20.0, seed=2, weather=physics.Weather())
    calm, _ = _fly(hover, 20.0, seed=1)
    assert a == b and a != c
    assert math.hypot(calm.e_m, calm.n_m) < 1e-9
    assert 0.005 < math.hypot(a.e_m, a.n_m) < 1.0  # pushed, and held near the point


def test_battery_drains_faster_in_flight_than_on_the_ground():
    flying, _ = _fly(physics.Inputs(True, 0.0, 0.0, 5.0), 60.0)
    ground, _ = _fly(physics.Inputs(False), 60.0, s=physics.State())
    assert flying.used_mah == pytest.approx(14.0 * 60 / 3.6, rel=0.05)  # ~14 A hover
    assert ground.used_mah < flying.used_mah / 20
    assert physics.battery_remaining(flying) < 1.0
    assert physics.battery_voltage_v(flying) < physics.battery_voltage_v(physics.State())


def test_lidar_noise_and_limits():
    rng = random.Random(5)
    s = physics.State(u_m=3.0, on_ground=False)
    samples = [lidar_range_m(s, rng) for _ in range(4000)]
    assert statistics.mean(samples) == pytest.approx(3.1, abs=0.005)  # mounted 10 cm up
    assert statistics.stdev(samples) == pytest.approx(LidarSpec().sigma_m, rel=0.1)
    assert lidar_range_m(physics.State(u_m=100.0), rng) == LidarSpec().max_m


def test_gps_error_wanders_with_the_configured_spread():
    spec, rng, err = GpsSpec(), random.Random(9), Error3()
    es = []
    for _ in range(200_000):  # 11 hours at 5 Hz: many correlation times
        err = err.step(1 / spec.rate_hz, spec.tau_s, spec.sigma_h_m, spec.sigma_v_m, rng)
        es.append(err.e)
    assert statistics.pstdev(es) == pytest.approx(spec.sigma_h_m, rel=0.15)
    steps = [abs(b - a) for a, b in zip(es, es[1:])]
    assert statistics.mean(steps) < 0.1  # slowly wandering, not white noise
