"""The simulator's real lens and its field fit, and what a field adds to the frames: clutter,
the drone's own shadow, own-motion blur, JPEG; each switchable."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fleet.sim import clutter, lens as sim_lens
from fleet.sim.camera import Camera, Pose
from fleet.sim.camera_field import CLEAN, FIELD
from fleet.sim.texture_light import Light
from fleet.sim.world import Clutter, Disc, World
from fleet.vision.model import GroundModel

CALM = Light(glints=0, noise_sigma=0.0)


@pytest.fixture(scope="module")
def lens() -> sim_lens.RealLens:
    return sim_lens.field_lens(640, 480)


def test_real_lens_inverts_and_its_fit_is_off_by_a_realistic_amount(lens):
    r = np.linspace(0, 400, 50)
    assert lens.radius_px(lens.tan_angle(r)) == pytest.approx(r, abs=1e-3)
    fit = sim_lens.fitted_model(lens, seed=0)
    assert fit.rows == len(sim_lens.CALIB_DISTANCES_M)
    fitted = sim_lens.ground_error_m(lens, fit.model, 640, 480, 3.0)
    paper = sim_lens.ground_error_m(lens, GroundModel(), 640, 480, 3.0)
    # the fit is not exact (a few points, reading errors, a distorted lens), but close
    assert 0.003 < fitted["rms_m"] < 0.05 and fitted["max_m"] < 0.15, fitted
    assert paper["rms_m"] > 2 * fitted["rms_m"], (paper, fitted)


def test_camera_draws_through_its_lens(lens):
    camera = Camera(640, 480, lens.model, lens=lens, effects=CLEAN)
    pose = Pose(0.0, 0.0, 3.0, 0.4)
    x, y = camera.project(pose, [2.0], [1.0], [0.0])
    t = math.hypot(2.0, 1.0) / 3.0
    assert math.hypot(x[0] - camera.cx, y[0] - camera.cy) == pytest.approx(
        float(lens.radius_px(t)), abs=1e-6)
    frame = camera.render(pose, World(discs=[Disc(1, "red", 2.0, 1.0)]), CALM, 0)
    d = frame.truth.discs[0]
    assert (d.x_px, d.y_px) == pytest.approx((x[0], y[0]))
    b, g, r = frame.image[int(round(d.y_px)), int(round(d.x_px))].astype(int)
    assert r > 150 and g < 90


def test_clutter_is_drawn_in_its_colour_only_when_distractors_are_on():
    world = World(clutter=[Clutter("tarp", "blue", 1.0, 0.0, 1.5, 1.0, 0.3)])
    camera = Camera(effects=CLEAN)
    pose = Pose(0.0, 0.0, 3.0)
    off = camera.render(pose, world, CALM, 1)
    on = camera.render(pose, world, CALM, 1, effects=replace(CLEAN, distractors=True))
    x, y = camera.project(pose, [1.0], [0.0], [0.0])
    b, g, r = on.image[int(y[0]), int(x[0])].astype(int)
    assert b > 150 and r < 80, (b, g, r)
    assert off.image[int(y[0]), int(x[0]), 0] < 120
    assert [c.kind for c in on.truth.clutter] == ["tarp"] and off.truth.clutter == []
    assert on.truth.clutter[0].area_px > 1000


def test_drone_shadow_darkens_the_ground_away_from_the_sun():
    light = Light(glints=0, noise_sigma=0.0, sun_azimuth_rad=0.0, sun_elevation_rad=1.2)
    camera = Camera(effects=CLEAN)
    pose = Pose(0.0, 0.0, 2.0)
    plain = camera.render(pose, World(), light, 2)
    shaded = camera.render(pose, World(), light, 2, effects=replace(CLEAN, shadow_bands=True))
    assert plain.truth.shadow_px == 0 and shaded.truth.shadow_px > 200
    reach = (2.0 + 0.08) / math.tan(1.2)  # the body's shadow: west of the point below (sun east)
    x, y = camera.project(pose, [-reach], [0.0], [0.0])
    patch = (slice(int(y[0]) - 2, int(y[0]) + 3), slice(int(x[0]) - 2, int(x[0]) + 3))
    assert shaded.image[patch].mean() < 0.7 * plain.image[patch].mean()
    far = (slice(10, 40), slice(600, 630))
    assert shaded.image[far].mean() == pytest.approx(plain.image[far].mean(), abs=0.5)


def test_own_motion_blur_and_jpeg_follow_their_switches():
    camera = Camera(effects=CLEAN)
    world = World(discs=[Disc(1, "yellow", 0.0, 0.0)])
    pose = Pose(0.0, 0.0, 1.5)
    sharp = camera.render(pose, world, CALM, 3, velocity_m_s=(3.0, 0.0)).image.astype(float)
    blurred = camera.render(pose, world, CALM, 3, velocity_m_s=(3.0, 0.0),
                            effects=replace(CLEAN, motion_blur=True, exposure_s=0.02))
    edge = lambda img: float(np.abs(np.diff(img, axis=1)).mean())  # noqa: E731
    assert edge(blurred.image.astype(float)) < 0.8 * edge(sharp)
    jpeg = camera.render(pose, world, CALM, 3, effects=replace(CLEAN, jpeg_quality=40)).image
    assert 0 < np.abs(jpeg.astype(float) - sharp).mean() < 6
    assert Camera().effects == FIELD  # the simulator's default: everything on


def test_scatter_is_seeded_and_keeps_clear():
    avoid = [(0.0, 0.0), (3.0, 3.0)]
    a = clutter.scatter(np.random.default_rng(5), (-6, -6, 6, 6), 15, avoid, clear_m=1.0)
    b = clutter.scatter(np.random.default_rng(5), (-6, -6, 6, 6), 15, avoid, clear_m=1.0)
    assert a == b and len(a) >= 10
    assert {c.kind for c in a} == {"tarp", "jacket", "strap", "line", "lid"}
    for c in a:
        reach = math.hypot(c.length_m, c.width_m) / 2
        assert all(math.dist((c.e_m, c.n_m), p) > reach + 1.0 for p in avoid), c
    lids = [c.length_m for c in a if c.kind == "lid"]
    assert all(d > 0.4 or d < 0.09 for d in lids)  # never a disc's 0.2 m


def test_yuyv_shares_each_pixel_pairs_colour_and_keeps_its_brightness():
    import cv2
    import numpy as np

    from fleet.sim import camera_field

    rng = np.random.default_rng(3)
    img = rng.integers(70, 186, (6, 9, 3), dtype=np.uint8)  # in gamut after sharing colour
    out = camera_field.yuyv(img)
    ycc_in = cv2.cvtColor(img, cv2.COLOR_BGR2YCrCb).astype(int)
    ycc = cv2.cvtColor(out, cv2.COLOR_BGR2YCrCb).astype(int)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.abs(ycc[..., 0] - ycc_in[..., 0]).max() <= 6  # brightness kept (up to rounding)
    pairs = ycc[:, :8, 1:].reshape(6, 4, 2, 2)
    assert np.abs(pairs[:, :, 0] - pairs[:, :, 1]).max() <= 6  # one colour per pair of pixels
