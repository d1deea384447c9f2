"""The simulated magnetic gripper: pure physics, and the in-process simulated backend."""

from __future__ import annotations

import random

import pytest

from fleet.sim.gripper_inproc import SimGripper
from fleet.sim import magnet, physics
from fleet.sim.world import Disc, DropZone, World

SURE = magnet.MagnetSpec(success_rate=1.0)


def _descend(world, target_e, target_n, seed=1, weather=physics.Weather(gust_sigma_m_s2=0.0),
             spec=SURE):
    """Fly the pure physics from 3 m straight down over (target_e, target_n) until the feet
    stop; the magnet is ready all the way."""
    rng = random.Random(seed)
    s = physics.State(e_m=target_e, n_m=target_n, u_m=3.0, on_ground=False)
    g = magnet.grab(magnet.MagnetState())
    for _ in range(2000):
        i = physics.Inputs(True, target_e, target_n, None, vu_m_s=-0.5)
        s = physics.step(s, i, 0.01, rng, weather=weather)
        floor = max((d.u_m for d in world.discs if d.held_by is None
                     and abs(d.e_m - s.e_m) < 0.2 and abs(d.n_m - s.n_m) < 0.2), default=0.0)
        if s.u_m < floor:  # standing on the disc
            s = physics.State(s.e_m, s.n_m, floor, on_ground=True)
        g = magnet.update(g, world, 7, s.e_m, s.n_m, s.u_m, rng, spec)
        if g.held is not None or s.on_ground:
            break
    return s, g


def test_centred_descent_grabs_and_button_says_so():
    world = World([Disc(1, "red", 2.0, 1.0, u_m=0.3)])
    s, g = _descend(world, 2.0, 1.0)
    assert g.held == 1 and g.button == 1
    assert world.discs[0].held_by == 7


def test_off_centre_descent_does_not_grab_and_button_says_so():
    world = World([Disc(1, "red", 2.0, 1.0, u_m=0.3)])
    s, g = _descend(world, 2.0 + 0.12, 1.0)  # 12 cm off: on the disc, outside tolerance
    assert g.held is None and g.button == 0
    assert g.tries == 1 and g.misses == 1
    assert world.discs[0].held_by is None


def test_a_miss_is_one_try_until_the_pad_lifts():
    world = World([Disc(1, "red", 0.0, 0.0, u_m=0.3)])
    g = magnet.grab(magnet.MagnetState())
    rng = random.Random(0)
    g = magnet.update(g, world, 1, 0.10, 0.0, 0.31, rng, SURE)  # off-centre contact
    assert g.touching == 1 and g.held is None
    g = magnet.update(g, world, 1, 0.0, 0.0, 0.31, rng, SURE)  # slides to centre: no new try
    assert g.held is None and g.tries == 1
    g = magnet.update(g, world, 1, 0.0, 0.0, 0.60, rng, SURE)  # lifts clear
    g = magnet.update(g, world, 1, 0.0, 0.0, 0.31, rng, SURE)  # comes down centred
    assert g.held == 1 and g.tries == 2


def test_not_ready_never_grabs():
    world = World([Disc(1, "red", 0.0, 0.0)])
    g = magnet.update(magnet.MagnetState(), world, 1, 0.0, 0.0, 0.0, random.Random(0), SURE)
    assert g.held is None and g.button == 0


def test_release_drops_the_disc_at_the_drone_position():
    world = World([Disc(1, "red", 0.0, 0.0, u_m=0.3)], [DropZone("z", 10.0, 10.0, 4.0, 4.0)])
    g = magnet.update(magnet.grab(magnet.MagnetState()), world, 3, 0.0, 0.0, 0.3,
                      random.Random(0), SURE)
    assert g.held == 1
    g = magnet.update(g, world, 3, 9.0, 11.0, 2.0, random.Random(0), SURE)  # carried
    assert (world.discs[0].e_m, world.discs[0].n_m, world.discs[0].u_m) == (9.0, 11.0, 2.0)
    g = magnet.release(g, world, 3, 9.0, 11.0)
    d = world.discs[0]
    assert (d.e_m, d.n_m, d.u_m, d.held_by, d.delivered) == (9.0, 11.0, 0.0, None, True)
    assert g.button == 0 and not g.ready


@pytest.mark.parametrize("seed", [11, 12])
def test_success_rate_matches_the_configured_rate(seed):
    rng = random.Random(seed)
    spec = magnet.MagnetSpec(success_rate=0.97)
    n, ok = 3000, 0
    for _ in range(n):
        world = World([Disc(1, "red", 0.0, 0.0)])
        g = magnet.update(magnet.grab(magnet.MagnetState()), world, 1, 0.01, 0.0, 0.0, rng, spec)
        ok += g.held is not None
    # binomial(3000, 0.97): sd = 0.0031; 4 sd either side
    assert 0.9576 < ok / n < 0.9824, f"seed {seed}: {ok}/{n}"


def test_sim_backend_reports_what_happened_at_the_pose():
    world = World([Disc(5, "blue", 1.0, 1.0)])
    pose = [1.0, 1.0, 2.0]
    grip = SimGripper(world, 2, lambda: tuple(pose), SURE)
    grip.grab()
    assert not grip.held()  # asked to grab, nothing there yet
    pose[2] = 0.0
    assert grip.held()
    pose[:] = [4.0, 5.0, 1.5]
    assert grip.held() and (world.discs[0].e_m, world.discs[0].n_m) == (4.0, 5.0)
    grip.release()
    assert not grip.held()
    assert (world.discs[0].e_m, world.discs[0].n_m, world.discs[0].held_by) == (4.0, 5.0, None)
