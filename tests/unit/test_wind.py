"""Wind in the simulator's physics and the worker leaning into it (fleet.worker.trim), closed
loop on the pure physics at the worker's 20 Hz: a steady wind blows a hovering vehicle downwind
of its set-point; the trim brings it back within a few centimetres; gusts are seeded."""

from __future__ import annotations

import math
import random

import pytest

from fleet.sim import physics
from fleet.worker.trim import WindTrim

WEST_4 = physics.wind(4.0, 270.0, 0.0)  # 4 m/s from the west: blows towards the east


def _hover(weather, seconds, trim=None, seed=0, target=(0.0, 0.0)):
    rng = random.Random(seed)
    s = physics.State(u_m=3.0, on_ground=False)
    sp = target
    errs = []
    for k in range(int(seconds / 0.01)):
        if k % 5 == 0:  # the worker's tick
            if trim is not None:
                oe, on = trim.update(target, (s.e_m, s.n_m), (s.ve_m_s, s.vn_m_s), 0.05)
                sp = (target[0] + oe, target[1] + on)
            errs.append(math.hypot(s.e_m - target[0], s.n_m - target[1]))
        s = physics.step(s, physics.Inputs(True, sp[0], sp[1], 3.0), 0.01, rng, weather=weather)
    return s, errs


def test_the_wind_helper_uses_the_meteorological_convention():
    assert WEST_4.wind_e_m_s == pytest.approx(4.0) and WEST_4.wind_n_m_s == pytest.approx(0.0, abs=1e-9)
    north = physics.wind(2.0, 0.0, 0.5)
    assert north.wind_n_m_s == pytest.approx(-2.0) and north.wind_gust_m_s == 0.5
    assert north.drag_per_s > 0 and physics.Weather().drag_per_s == 0.0, "calm by default"


def test_a_steady_wind_blows_a_hovering_vehicle_downwind_of_its_set_point():
    s, _ = _hover(WEST_4, 20.0)
    assert s.e_m > 0.2 and abs(s.n_m) < 0.02, (s.e_m, s.n_m)  # downwind, to the east


def test_the_trim_leans_into_the_wind_and_holds_the_point():
    trim = WindTrim()
    s, errs = _hover(WEST_4, 20.0, trim)
    assert math.hypot(s.e_m, s.n_m) < 0.02
    assert trim.e_m < -0.2, "the set-point moved upwind"
    assert max(errs[-100:]) < 0.02


def test_gusts_follow_the_seed_and_the_trim_keeps_them_small():
    gusty = physics.wind(3.0, 45.0, 1.0)
    a, _ = _hover(gusty, 10.0, seed=4)
    b, _ = _hover(gusty, 10.0, seed=4)
    c, _ = _hover(gusty, 10.0, seed=5)
    assert (a.e_m, a.n_m) == (b.e_m, b.n_m) and (a.e_m, a.n_m) != (c.e_m, c.n_m)
    _, loose = _hover(gusty, 40.0, seed=4)
    _, held = _hover(gusty, 40.0, WindTrim(), seed=4)
    rms = [math.sqrt(sum(e * e for e in x[200:]) / len(x[200:])) for x in (loose, held)]
    assert rms[1] < 0.5 * rms[0] and rms[1] < 0.08, rms


def test_the_trim_integrates_only_near_the_target_and_is_bounded():
    t = WindTrim(max_m=1.0)
    assert t.update((10.0, 0.0), (0.0, 0.0), (2.0, 0.0), 0.05) == (0.0, 0.0), "in transit"
    for _ in range(2000):
        off = t.update((0.5, 0.0), (0.0, 0.0), (0.0, 0.0), 0.05)
    assert math.hypot(t.e_m, t.n_m) == pytest.approx(1.0)
    assert off[0] == pytest.approx(1.0 + t.kp * 0.5)
    assert t.update((10.0, 0.0), (0.0, 0.0), (2.0, 0.0), 0.05) == (t.e_m, t.n_m), "kept"
