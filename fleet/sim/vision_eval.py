"""Accuracy evaluation of the detector and the localisation chain on rendered frames.

For each light: render one calibration frame in that light, calibrate every colour
(and the drop zone) with :func:`fleet.vision.calibrate.calibrate_at` at the true centre of its
disc (the median colour of its 5x5 window), as a user of ``fleet vision calibrate`` would,
trying tolerances from loose to tight until that frame shows just the pointed-at disc; then
render frames in that light (small per-frame changes: brightness, glints, blur) from random
poses under each field condition of :data:`CONDITIONS` (clean, distractors, blur, compression,
shadow bands, all of them) and count true positives, false positives and misses against the
renderer's ground truth, for the detector given its disc prior (altitude, fitted lens, disc
size) and, as the baseline, without it; and the localisation error of every matched disc.  The
camera draws through the simulator's real lens (:func:`fleet.sim.lens.field_lens`); the prior
and the localisation use the model fitted from a few calibration points, as in the field.
Used by the accuracy test and by ``bench/vision_accuracy.py``.  Pure and seeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from fleet.sim import lens as sim_lens
from fleet.sim.camera import Camera, FrameTruth
from fleet.sim.camera_field import CLEAN, FIELD, Effects
from fleet.sim.texture_light import Light
from fleet.sim import scenes
from fleet.vision import calibrate, localise, reference
from fleet.vision.detection import Result
from fleet.vision.prior import DiscPrior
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


@dataclass(frozen=True)
class Condition:
    effects: Effects
    clutter: int = 0  # clutter items placed in view
    speed_m_s: tuple[float, float] = (0.0, 0.0)  # the drone's ground speed range (own blur)
    jpeg_quality: tuple[int, int] | None = None  # per-frame quality range


CONDITIONS: dict[str, Condition] = {
    "clean": Condition(CLEAN),
    "distractors": Condition(replace(CLEAN, distractors=True), clutter=6),
    "blur": Condition(replace(CLEAN, motion_blur=True), speed_m_s=(1.0, 3.0)),
    "compression": Condition(CLEAN, jpeg_quality=(35, 80)),
    "shadow_bands": Condition(replace(CLEAN, shadow_bands=True)),
    "all": Condition(FIELD, clutter=6, speed_m_s=(1.0, 3.0), jpeg_quality=(35, 80)),
}


@dataclass
class Report:
    frames: int = 0
    true_pos: int = 0
    false_pos: int = 0
    misses: int = 0
    small: int = 0  # in frame but below the detectable size
    small_seen: int = 0
    errors_m: dict[float, list[float]] = field(default_factory=dict)

    def add(self, result: Result, truth: FrameTruth):
        pairs, fp, fn, seen, small = match(result, truth)
        self.frames += 1
        self.true_pos += len(pairs)
        self.false_pos += fp
        self.misses += fn
        self.small += small
        self.small_seen += seen
        return pairs

    def summary(self) -> dict:
        found = self.true_pos + self.false_pos
        out = {"frames": self.frames, "discs": self.true_pos + self.misses,
               "true_pos": self.true_pos, "false_pos": self.false_pos, "misses": self.misses,
               "recall": round(self.true_pos / max(1, self.true_pos + self.misses), 4),
               "precision": round(self.true_pos / max(1, found), 4),
               "small_discs": self.small,
               "recall_incl_small": round((self.true_pos + self.small_seen)
                                          / max(1, self.true_pos + self.misses + self.small), 4)}
        if self.errors_m:
            out["error_m_by_alt"] = {
                f"{alt:.1f}": {"n": len(errs), "p50": round(float(np.percentile(errs, 50)), 4),
                               "p95": round(float(np.percentile(errs, 95)), 4)}
                for alt, errs in sorted(self.errors_m.items()) if errs}
        return out


@dataclass
class Evaluation:
    """Per condition: the detector with its disc prior, and without it (the baseline)."""

    prior: dict[str, Report]
    plain: dict[str, Report]
    fit: localise.Fit
    lens_error_3m: dict[str, float]

    def summary(self) -> dict:
        out = {}
        for name, rep in self.prior.items():
            s, b = rep.summary(), self.plain[name].summary()
            s["baseline_no_prior"] = {k: b[k] for k in ("true_pos", "false_pos", "misses",
                                                         "recall", "precision")}
            out[name] = s
        return {"conditions": out, "detectable_radius_px": DETECTABLE_PX,
                "fitted_model": {"a_cm_px2": self.fit.model.a_cm_px2,
                                 "b_cm_px": self.fit.model.b_cm_px,
                                 "calib_alt_m": self.fit.model.calib_alt_m,
                                 "points": self.fit.rows, "rms_cm": round(self.fit.rms_cm, 3)},
                "lens_error_3m": {k: round(v, 4) for k, v in self.lens_error_3m.items()}}


def field_camera(width_px: int = 640, height_px: int = 480, seed: int = 0
                 ) -> tuple[Camera, localise.Fit]:
    """The simulator's camera (real lens, field effects) and the localiser's fit of its lens."""
    lens = sim_lens.field_lens(width_px, height_px)
    return (Camera(width_px, height_px, lens.model, lens=lens),
            sim_lens.fitted_model(lens, seed))


def _frame(camera: Camera, cond: Condition, light: Light, rng: np.random.Generator,
           alt_m: tuple[float, float]):
    scene = scenes.random_scene(rng, camera, alt_m, scenes.jitter(light, rng),
                                clutter=cond.clutter)
    fx = cond.effects
    if cond.jpeg_quality is not None:
        fx = replace(fx, jpeg_quality=int(rng.integers(*cond.jpeg_quality, endpoint=True)))
    velocity = None
    if cond.speed_m_s[1] > 0:
        speed, heading = rng.uniform(*cond.speed_m_s), rng.uniform(-math.pi, math.pi)
        velocity = (speed * math.cos(heading), speed * math.sin(heading))
    return scene, camera.render(scene.pose, scene.world, scene.light, rng, velocity, fx)


def run(lights: int, frames_per_light: int, seed: int = 0,
        tolerances: tuple[float, ...] = TOLERANCES, alt_m: tuple[float, float] = (1.0, 4.0),
        conditions: tuple[str, ...] = tuple(CONDITIONS)) -> Evaluation:
    """``frames_per_light`` frames per light and condition; one calibration per light."""
    camera, fit = field_camera(seed=seed)
    model = fit.model
    rng = np.random.default_rng(seed)
    ev = Evaluation({c: Report() for c in conditions}, {c: Report() for c in conditions}, fit,
                    sim_lens.ground_error_m(camera.lens, model, camera.width_px,
                                            camera.height_px, 3.0))
    for _ in range(lights):
        light = scenes.random_light(rng)
        detector = FastDetector(calibrated(camera, light, rng, tolerances))
        for name in conditions:
            for _ in range(frames_per_light):
                scene, frame = _frame(camera, CONDITIONS[name], light, rng, alt_m)
                p = scene.pose
                prior = DiscPrior(model, p.u_m - scene.object_height_m)
                ev.plain[name].add(detector.detect(frame.image), frame.truth)
                pairs = ev.prior[name].add(detector.detect(frame.image, prior), frame.truth)
                bin_m = min(ALT_BINS_M, key=lambda c: abs(c - p.u_m))
                for det, disc in pairs:
                    fix = localise.locate(det.x, det.y, p.e_m, p.n_m, p.u_m, p.yaw_rad, model,
                                          camera.width_px, camera.height_px,
                                          scene.object_height_m)
                    err = math.hypot(fix.e_m - disc.e_m, fix.n_m - disc.n_m)
                    ev.prior[name].errors_m.setdefault(bin_m, []).append(err)
    return ev
