"""The simulated camera: its lens is the paper's model, its truth agrees with its pixels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.sim.camera import Camera, Pose
from fleet.sim.texture_light import Light
from fleet.sim.world import Disc, DropZone, World
from fleet.vision.localise import locate


@pytest.fixture(scope="module")
def camera() -> Camera:
    return Camera()


def test_projection_inverts_the_paper_model(camera):
    pose = Pose(3.0, -2.0, 2.2, 0.7)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, y = rng.uniform(0, 640), rng.uniform(0, 480)
        fix = locate(x, y, pose.e_m, pose.n_m, pose.u_m, pose.yaw_rad, camera.model)
        px, py = camera.project(pose, [fix.e_m], [fix.n_m], [0.0])
        assert (px[0], py[0]) == pytest.approx((x, y), abs=1e-6)


def test_wide_field_of_view(camera):
    half = math.degrees(math.atan(camera.model.tan_angle(320.0)))
    assert 60 < half < 75  # about 131 degrees across


def test_disc_under_the_camera_appears_at_the_centre_in_its_colour(camera):
    world = World(discs=[Disc(1, "red", 1.0, 2.0)])
    frame = camera.render(Pose(1.0, 2.0, 1.5), world, Light(glints=0, noise_sigma=0), 0)
    truth = frame.truth.discs[0]
    assert (truth.x_px, truth.y_px) == pytest.approx((319.5, 239.5))
    expect_r = float(camera.model.radius_px(0.1 / 1.5))  # 0.1 m seen from 1.5 m
    assert truth.radius_px == pytest.approx(expect_r, rel=0.05)
    b, g, r = frame.image[240, 320].astype(int)
    assert r > 150 and g < 80 and b < 80
    assert frame.image[20, 20, 2] < 120  # grass in the corner


def test_frames_are_seeded_and_light_changes_them(camera):
    world = World(discs=[Disc(1, "blue", 0.3, 0.2, 0.3)], zones=[DropZone("z", -1, 0, 1, 1)])
    pose = Pose(0, 0, 2.0, 0.2)
    a = camera.render(pose, world, Light(), 5).image
    assert np.array_equal(a, camera.render(pose, world, Light(), 5).image)
    assert not np.array_equal(a, camera.render(pose, world, Light(), 6).image)
    dim = camera.render(pose, world, Light(brightness=0.6), 5).image
    assert dim.mean() < 0.75 * a.mean()
    warm = camera.render(pose, world, Light(temperature_k=3500), 5).image.astype(float)
    assert warm[..., 2].mean() / warm[..., 0].mean() > a[..., 2].mean() / a[..., 0].mean()


def test_held_discs_are_not_drawn_and_zone_corners_are_projected(camera):
    world = World(discs=[Disc(1, "red", 0, 0, held_by=2)], zones=[DropZone("z", 0, 0, 2, 2)])
    frame = camera.render(Pose(0, 0, 3.0), world, Light(glints=0), 1)
    assert frame.truth.discs == []
    zone = frame.truth.zones[0]
    assert zone.visible
    xs = sorted(c[0] for c in zone.corners_px)
    assert xs[0] < 319.5 < xs[-1]
