"""Accuracy evaluation of the detector and the localisation chain on rendered frames.

For each lighting condition: render one calibration frame in that light, calibrate every colour
(and the drop zone) with :func:`fleet.vision.calibrate.calibrate_at` at the true centre of its
disc (the median colour of its 5x5 window), as a user of ``fleet vision calibrate`` would,
trying tolerances from loose to tight until that frame shows just the pointed-at disc; then
render frames in that light (small per-frame changes: brightness, glints, blur) from random
poses and count true positives, false positives and misses against the renderer's ground truth,
and the localisation error of every matched disc.  Used by the accuracy test and by
``bench/vision_accuracy.py``.  Pure and seeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fleet.sim.camera import Camera, FrameTruth
from fleet.sim.texture_light import Light
from fleet.sim import scenes
from fleet.vision import calibrate, localise, reference
from fleet.vision.detection import Result
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT, Thresholds

ALT_BINS_M = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)  # centres of 0.5 m wide bins


DETECTABLE_PX = 5.0  # equivalent radius (sqrt(area/pi)) below which a disc is not expected


def match(result: Result, truth: FrameTruth, slack_px: float = 3.0,
          detectable_px: float = DETECTABLE_PX):
    """(matched pairs, false positives, misses, small discs seen, small discs).  A detection
    matches a disc of its colour when its centre is within the disc's radius plus ``slack_px``.
    Discs count when wholly in the frame and at least ``detectable_px`` in equivalent radius;
    detections of the others are neither counted nor held against the detector."""
    pairs, used = [], set()
    misses = small = small_seen = 0
    for disc in truth.discs:
        if disc.x_px is None:
            continue
        near = [(math.hypot(d.x - disc.x_px, d.y - disc.y_px), i)
                for i, d in enumerate(result.detections)
                if d.color == disc.color and i not in used]
        near = [(dist, i) for dist, i in near if dist <= disc.radius_px + slack_px]
        found = min(near)[1] if near else None
        if found is not None:
            used.add(found)
        counts = disc.visible and disc.radius_px >= detectable_px
        small += disc.visible and not counts
        if counts and found is not None:
            pairs.append((result.detections[found], disc))
        elif counts:
            misses += 1
        elif disc.visible and found is not None:
            small_seen += 1
    return pairs, len(result.detections) - len(used), misses, small_seen, small


TOLERANCES = (16.0, 14.0, 12.0, 10.0, 8.0)


def _tuned(image, x: int, y: int, name: str, base: Thresholds,
           tolerances: tuple[float, ...]):
    """As a user would: the loosest tolerance that finds exactly the pointed-at disc."""
    t = None
    for tol in tolerances:
        t = calibrate.calibrate_at(image, x, y, tol)
        only = Thresholds(colors={name: t}, drop_zone=None, detect=base.detect)
        dets = reference.detect(image, only).detections
        if len(dets) == 1 and math.hypot(dets[0].x - x, dets[0].y - y) <= dets[0].radius:
            return t
    return t


def calibrated(camera: Camera, light: Light, rng: np.random.Generator,
               tolerances: tuple[float, ...] = TOLERANCES) -> Thresholds:
    """Thresholds calibrated at the discs' (and the drop zone's) true centres in one frame,
    each with the loosest of ``tolerances`` that finds just that disc in the frame."""
    calm = Light(**{**light.__dict__, "glints": 0, "blur_px": 0.0})
    scene = scenes.random_scene(rng, camera, (1.5, 2.5), calm, zone_chance=1.0)
    frame = camera.render(scene.pose, scene.world, calm, rng)
    th = DEFAULT
    colors = dict(th.colors)
    for disc in frame.truth.discs:
        colors[disc.color] = _tuned(frame.image, int(round(disc.x_px)), int(round(disc.y_px)),
                                    disc.color, th, tolerances)
    zone = th.drop_zone
    corners = frame.truth.zones[0].corners_px if frame.truth.zones else []
    if corners and all(c is not None for c in corners):
        zx = int(round(sum(c[0] for c in corners) / 4))
        zy = int(round(sum(c[1] for c in corners) / 4))
        if 0 <= zx < camera.width_px and 0 <= zy < camera.height_px:
            zone = calibrate.calibrate_at(frame.image, zx, zy, 12.0)
    return Thresholds(colors=colors, drop_zone=zone, detect=th.detect)


@dataclass
class Report:
    frames: int = 0
    true_pos: int = 0
    false_pos: int = 0
    misses: int = 0
    small: int = 0  # in frame but below the detectable size
    small_seen: int = 0
    errors_m: dict[float, list[float]] = field(default_factory=dict)

    def summary(self) -> dict:
        found = self.true_pos + self.false_pos
        out = {"frames": self.frames, "discs": self.true_pos + self.misses,
               "true_pos": self.true_pos, "false_pos": self.false_pos, "misses": self.misses,
               "recall": self.true_pos / max(1, self.true_pos + self.misses),
               "precision": self.true_pos / max(1, found),
               "detectable_radius_px": DETECTABLE_PX, "small_discs": self.small,
               "recall_incl_small": (self.true_pos + self.small_seen)
               / max(1, self.true_pos + self.misses + self.small),
               "error_m_by_alt": {}}
        for alt, errs in sorted(self.errors_m.items()):
            if errs:
                out["error_m_by_alt"][f"{alt:.1f}"] = {
                    "n": len(errs), "p50": float(np.percentile(errs, 50)),
                    "p95": float(np.percentile(errs, 95))}
        return out


def run(lights: int, frames_per_light: int, seed: int = 0,
        tolerances: tuple[float, ...] = TOLERANCES,
        alt_m: tuple[float, float] = (1.0, 4.0), camera: Camera | None = None) -> Report:
    camera = camera or Camera()
    rng = np.random.default_rng(seed)
    report = Report()
    for _ in range(lights):
        light = scenes.random_light(rng)
        detector = FastDetector(calibrated(camera, light, rng, tolerances))
        for _ in range(frames_per_light):
            scene = scenes.random_scene(rng, camera, alt_m, scenes.jitter(light, rng))
            frame = camera.render(scene.pose, scene.world, scene.light, rng)
            pairs, fp, fn, seen, small = match(detector.detect(frame.image), frame.truth)
            report.small += small
            report.small_seen += seen
            report.frames += 1
            report.true_pos += len(pairs)
            report.false_pos += fp
            report.misses += fn
            p = scene.pose
            bin_m = min(ALT_BINS_M, key=lambda c: abs(c - p.u_m))
            for det, disc in pairs:
                fix = localise.locate(det.x, det.y, p.e_m, p.n_m, p.u_m, p.yaw_rad, camera.model,
                                      camera.width_px, camera.height_px, scene.object_height_m)
                err = math.hypot(fix.e_m - disc.e_m, fix.n_m - disc.n_m)
                report.errors_m.setdefault(bin_m, []).append(err)
    return report
