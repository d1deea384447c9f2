"""The disc prior (altitude, lens, disc size) against distractors, on frames NOT made by the
project's renderer: a small generator here draws discs and things of their colours (tarps,
straps, painted lines, jackets, lids of the wrong size) with plain cv2 on noise, through a
pinhole lens, with a shadow band, motion blur and JPEG.  And the fast detector gives the
reference's detections with a prior too."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from fleet.sim import camera_field
from fleet.sim import scenes, vision_eval as evaluate
from fleet.vision import calibrate, reference
from fleet.vision.fast import FastDetector
from fleet.vision.localise import CalibrationRow, fit_model
from fleet.vision.prior import DiscPrior
from fleet.vision.thresholds import DEFAULT, Thresholds

W, H, F_PX = 640, 480, 420.0  # the generator's pinhole: r = F tan(angle)
GRASS = (60, 120, 70)
COLOURS = {"red": (35, 30, 205), "green": (40, 200, 50), "blue": (200, 90, 30),
           "yellow": (30, 210, 230), "orange": (25, 125, 245)}


def _ground(rng) -> np.ndarray:
    noise = rng.normal(0, 14, (H, W, 3))
    img = np.clip(np.array(GRASS, float) + cv2.GaussianBlur(noise, (0, 0), 1.2) * 2, 0, 255)
    return img.astype(np.uint8)


def _jitter(bgr, rng):
    return tuple(int(np.clip(v * rng.uniform(0.93, 1.07), 0, 255)) for v in bgr)


def _rotated_rect(img, cx, cy, length, width, angle, colour):
    box = cv2.boxPoints(((cx, cy), (length, width), math.degrees(angle)))
    cv2.fillPoly(img, [np.round(box).astype(np.int32)], colour, cv2.LINE_AA)


def _frame(rng, height_m: float, clutter: bool):
    """(image, discs as (colour, x, y, r)) seen from height_m through the pinhole."""
    img = _ground(rng)
    px_m = F_PX / height_m  # pixels per metre on the ground
    discs, spots = [], []
    for name, bgr in COLOURS.items():
        r = 0.1 * px_m
        for _ in range(100):
            x, y = rng.uniform(r + 40, W - r - 40), rng.uniform(r + 40, H - r - 40)
            if all(math.hypot(x - a, y - b) > 4 * r for a, b in spots):
                break
        spots.append((x, y))
        discs.append((name, x, y, r))
    if clutter:
        for i in range(7):
            name = list(COLOURS)[int(rng.integers(5))]
            colour = _jitter(COLOURS[name], rng)
            for _ in range(100):
                cx, cy = rng.uniform(0, W), rng.uniform(0, H)
                if all(math.hypot(cx - a, cy - b) > 0.5 * px_m for a, b in spots):
                    break
            ang = rng.uniform(0, math.pi)
            kind = i % 5
            if kind == 0:  # tarp
                _rotated_rect(img, cx, cy, 1.6 * px_m, 1.0 * px_m, ang, colour)
            elif kind == 1:  # strap
                _rotated_rect(img, cx, cy, 0.9 * px_m, 0.04 * px_m, ang, colour)
            elif kind == 2:  # painted line
                d = 3.0 * px_m
                p0 = (int(cx - d * math.cos(ang)), int(cy - d * math.sin(ang)))
                p1 = (int(cx + d * math.cos(ang)), int(cy + d * math.sin(ang)))
                cv2.line(img, p0, p1, colour, max(2, int(0.08 * px_m)), cv2.LINE_AA)
            elif kind == 3:  # jacket: a body and two sleeves
                _rotated_rect(img, cx, cy, 0.6 * px_m, 0.45 * px_m, ang, colour)
                for s in (-1, 1):
                    _rotated_rect(img, cx + s * 0.3 * px_m * math.sin(ang),
                                  cy - s * 0.3 * px_m * math.cos(ang), 0.45 * px_m,
                                  0.12 * px_m, ang + s * 0.7, colour)
            else:  # a lid: round, the wrong size
                k = 2.4 if rng.random() < 0.6 else 0.35
                cv2.circle(img, (int(cx), int(cy)), max(2, int(0.1 * k * px_m)), colour, -1,
                           cv2.LINE_AA)
    for name, x, y, r in discs:
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(r * 16)),
                   COLOURS[name], -1, cv2.LINE_AA, shift=4)
    return img, discs


def _field_effects(img, rng):
    """A shadow band, motion blur and JPEG, drawn here without the project's renderer."""
    out = img.astype(np.float32)
    band = np.zeros((H, W), np.float32)
    y0 = rng.uniform(0, H)
    y1 = int(y0 + rng.uniform(-200, 200))
    cv2.line(band, (0, int(y0)), (W, y1), 1.0, int(rng.integers(4, 9)))
    out *= (1.0 - 0.45 * cv2.GaussianBlur(band, (0, 0), 1.5))[..., None]
    n = int(rng.integers(2, 6))
    kernel = np.zeros((n | 1, n | 1), np.float32)
    kernel[(n | 1) // 2, :] = 1.0 / (n | 1)
    out = cv2.filter2D(out, -1, kernel)
    out = np.clip(out + rng.normal(0, 2.5, out.shape), 0, 255).astype(np.uint8)
    return camera_field.compress(out, int(rng.integers(45, 85)))


def _model():
    """The localiser's model of the pinhole, fitted from a few calibration points."""
    rows = [CalibrationRow(F_PX * d / 1.3, d, 1.3) for d in (0.3, 0.7, 1.1)]
    return fit_model(rows).model


def _score(dets, discs, slack_px=3.0):
    used, tp = set(), 0
    for name, x, y, r in discs:
        near = [i for i, d in enumerate(dets) if i not in used and d.color == name
                and math.hypot(d.x - x, d.y - y) <= r + slack_px]
        if near:
            used.add(near[0])
            tp += 1
    return tp, len(dets) - len(used), len(discs) - tp


def test_independent_frames_with_distractors_precision_and_recall():
    seed = 20261217
    rng = np.random.default_rng(seed)
    calib, discs = _frame(rng, 2.5, clutter=False)
    colors = {name: calibrate.calibrate_at(calib, int(round(x)), int(round(y)), 12.0)
              for name, x, y, _ in discs}
    det = FastDetector(Thresholds(colors=colors, drop_zone=None, detect=DEFAULT.detect))
    model = _model()
    with_prior, plain = np.zeros(3, int), np.zeros(3, int)
    for i in range(16):
        h = float(rng.uniform(2.0, 4.0))
        img, discs = _frame(rng, h, clutter=True)
        if i % 2:
            img = _field_effects(img, rng)
        plain += _score(det.detect(img).detections, discs)
        with_prior += _score(det.detect(img, DiscPrior(model, h)).detections, discs)
    tp, fp, fn = with_prior
    msg = f"seed {seed}: with prior tp/fp/fn {with_prior}, without {plain}"
    assert tp / (tp + fp) >= 0.95 and tp / (tp + fn) >= 0.90, msg
    assert plain[0] / (plain[0] + plain[1]) < 0.8, msg  # the distractors do fool the paper's tests


def test_fast_equals_reference_with_and_without_a_prior_on_field_frames():
    camera, fit = evaluate.field_camera(seed=4)
    rng = np.random.default_rng(4)
    fast = FastDetector(DEFAULT)
    seen = 0
    for i in range(12):
        scene = scenes.random_scene(rng, camera, (1.0, 4.0), clutter=6)
        image = camera.render(scene.pose, scene.world, scene.light, rng, (1.5, 0.5)).image
        prior = DiscPrior(fit.model, scene.pose.u_m - scene.object_height_m)
        ref = reference.detect(image, DEFAULT, prior)
        assert fast.detect(image, prior) == ref, f"frame {i}: detections differ"
        assert fast.detect(image) == reference.detect(image, DEFAULT), f"frame {i}: no prior"
        seen += len(ref.detections)
    assert seen >= 20


def test_expected_disc_axes_follow_height_and_lens():
    model = _model()
    prior = DiscPrior(model, 2.0)
    radial, tangential, _ = prior.axes_px((W - 1) / 2, (H - 1) / 2, W, H)
    assert radial == pytest.approx(F_PX * 0.1 / 2.0, rel=1e-3) == tangential
    assert DiscPrior(model, 4.0).axes_px((W - 1) / 2, (H - 1) / 2, W, H)[0] == \
        pytest.approx(radial / 2, rel=1e-3)
    wide = DiscPrior(evaluate.field_camera()[1].model, 2.0)
    radial, tangential, angle = wide.axes_px(600.0, (H - 1) / 2, W, H)
    assert radial < 0.7 * tangential and angle == pytest.approx(0.0)  # foreshortened radially
