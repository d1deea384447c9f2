"""The disc tests of fleet.vision.detection, on both detectors, and calibration's median window."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from fleet.sim.camera import Camera, Pose
from fleet.sim.world import World
from fleet.sim import scenes
from fleet.vision import calibrate, reference
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT

GRASS_BGR = (52, 118, 78)
RED_BGR = (40, 38, 196)


@pytest.fixture(scope="module")
def fast() -> FastDetector:
    return FastDetector(DEFAULT)


def _both(fast: FastDetector, image: np.ndarray):
    ref = reference.detect(image, DEFAULT)
    assert fast.detect(image) == ref
    return ref


def test_default_thresholds_see_no_disc_in_grass_only_frames(fast):
    seed = 11
    rng = np.random.default_rng(seed)
    camera = Camera()
    for i in range(12):
        light = scenes.random_light(rng)
        pose = Pose(float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20)),
                    float(rng.uniform(1.0, 4.0)), 0.0)
        image = camera.render(pose, World(discs=[], zones=[]), light, rng).image
        green = int(np.count_nonzero(fast.codes(image) & (1 << fast.names.index("green"))))
        dets = _both(fast, image).detections
        assert dets == [] and green < 20, f"seed {seed} frame {i}: {dets}, {green} green px"


def test_foreshortened_disc_is_kept_and_ragged_blob_dropped(fast):
    image = np.full((200, 300, 3), GRASS_BGR, np.uint8)
    cv2.ellipse(image, (80, 100), (24, 8), 30, 0, 360, RED_BGR, -1)  # axis ratio 1:3
    rng = np.random.default_rng(5)
    ys, xs = rng.integers(60, 140, 500), rng.integers(180, 260, 500)  # scattered red specks
    for y, x in zip(ys, xs):
        cv2.rectangle(image, (int(x), int(y)), (int(x) + 1, int(y) + 1), RED_BGR, -1)
    dets = _both(fast, image).detections
    assert [d.color for d in dets] == ["red"], dets
    assert abs(dets[0].x - 80) <= 1.5 and abs(dets[0].y - 100) <= 1.5, dets
    assert dets[0].score < 0.4  # the paper's circle fill alone would have dropped it


def test_overlap_goes_to_the_colour_whose_mask_fills_the_blob_best(fast):
    # a red disc with a third of its pixels a darker red: "narrow" takes only the red pixels (its
    # closed blob is the whole disc, two thirds filled), "wide" takes both (the disc, filled)
    dark = (40, 38, 150)
    image = np.full((120, 120, 3), GRASS_BGR, np.uint8)
    cv2.circle(image, (60, 60), 15, RED_BGR, -1)
    rng = np.random.default_rng(3)
    speck = (rng.random((120, 120)) < 0.3) & (image == RED_BGR).all(axis=2)
    image[speck] = dark
    narrow = calibrate.thresholds_for(RED_BGR, 3.0, rgb_tolerance=10)
    wide = calibrate.thresholds_for((40, 38, 173), 16.0)
    th = DEFAULT.__class__(colors={"narrow": narrow, "wide": wide}, drop_zone=None,
                           detect=DEFAULT.detect)
    raw = reference.masks(image, th)
    assert raw["narrow"][speck].max() == 0 and raw["wide"][speck].min() == 255
    dets = reference.detect(image, th).detections
    assert FastDetector(th).detect(image).detections == dets
    assert [d.color for d in dets] == ["wide"], dets
    alone = DEFAULT.__class__(colors={"narrow": narrow}, drop_zone=None, detect=DEFAULT.detect)
    assert [d.color for d in reference.detect(image, alone).detections] == ["narrow"]


def test_calibration_median_window_ignores_a_glint_under_the_cursor():
    image = np.full((40, 40, 3), RED_BGR, np.uint8)
    image[20, 20] = (255, 255, 255)
    assert calibrate.colour_at(image, 20, 20) == RED_BGR
    assert calibrate.calibrate_at(image, 20, 20, 8.0) == calibrate.thresholds_for(RED_BGR, 8.0)
    assert calibrate.calibrate_at(image, 20, 20, 8.0, window_px=1) != \
        calibrate.thresholds_for(RED_BGR, 8.0)
