"""The fast detector gives the reference's masks, pixel for pixel, and the same detections."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from fleet.sim import scenes, vision_eval as evaluate
from fleet.sim.camera import Camera
from fleet.sim.camera_field import CLEAN
from fleet.vision import reference
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT

FRAMES = 80  # 200 until the suite outgrew its 15 minutes; bench/vision.py times far more


@pytest.fixture(scope="module")
def camera() -> Camera:
    # the paper's clean frames (field effects: tests/unit/test_vision_prior.py)
    return Camera(effects=CLEAN)


def test_fast_masks_and_detections_equal_reference_on_80_frames(camera):
    rng = np.random.default_rng(20240605)
    detectors = [FastDetector(DEFAULT)]
    light = scenes.random_light(rng)
    detectors.append(FastDetector(evaluate.calibrated(camera, light, rng)))
    colors_seen = set()
    for i in range(FRAMES):
        fast = detectors[i % 2]
        scene = scenes.random_scene(rng, camera, (1.0, 4.0), zone_chance=0.5)
        image = camera.render(scene.pose, scene.world, scene.light, rng).image
        ref_masks = reference.masks(image, fast.thresholds)
        fast_masks = fast.masks(image)
        assert ref_masks.keys() == fast_masks.keys()
        for name in ref_masks:
            diff = int(np.count_nonzero(ref_masks[name] != fast_masks[name]))
            assert diff == 0, f"frame {i}: {name} mask differs in {diff} pixels"
        ref_clean = reference.cleaned_masks(image, fast.thresholds)
        for name, m in fast.cleaned_masks(image).items():
            assert np.array_equal(m, ref_clean[name]), f"frame {i}: cleaned {name} differs"
        ref = reference.detect(image, fast.thresholds)
        assert fast.detect(image) == ref, f"frame {i}: detections differ"
        colors_seen |= {d.color for d in ref.detections}
    assert colors_seen == set(DEFAULT.colors)


def test_table_matches_reference_on_every_colour_of_a_sample():
    rng = np.random.default_rng(7)
    fast = FastDetector(DEFAULT)
    image = rng.integers(0, 256, (256, 256, 3), dtype=np.uint8)
    ref = reference.masks(image, DEFAULT)
    for name, m in fast.masks(image).items():
        assert np.array_equal(m, ref[name]), name


def test_merge_is_lab_alone_or_hls_and_rgb_together():
    # one pixel per combination of the three masks, through the paper's grey merge
    stacked = np.array([[[b * 255, g * 255, r * 255] for b in (0, 1) for g in (0, 1)
                         for r in (0, 1)]], np.uint8)  # B=RGB, G=LAB, R=HLS
    grey = cv2.cvtColor(stacked, cv2.COLOR_BGR2GRAY)
    kept = cv2.threshold(grey, 100, 255, cv2.THRESH_BINARY)[1][0] > 0
    expect = [g == 1 or (b == 1 and r == 1) for b in (0, 1) for g in (0, 1) for r in (0, 1)]
    assert list(kept) == expect
