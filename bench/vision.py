"""Frames per second of the reference and the fast detector, same frames, one core; JSON only.

Medians of ``--repeats`` timed passes over the frames after a warm-up pass, reference and fast
passes alternating; ``ratio`` is the median of the per-pair ratios.

    .venv/bin/python bench/vision.py [--frames N] [--seed S]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import cv2
import numpy as np

from fleet.sim.camera import Camera
from fleet.sim import scenes
from fleet.vision import reference
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT


def _timed(fn, images) -> float:
    t0 = time.perf_counter()
    for img in images:
        fn(img)
    return time.perf_counter() - t0


def _fps_both(ref, fast, images, repeats: int) -> tuple[list[float], list[float]]:
    """Frames per second of each pass, after one warm-up pass of each; the passes of the two
    detectors alternate so that a noisy neighbour on the shared machine slows both alike."""
    _timed(ref, images)
    _timed(fast, images)
    ref_fps, fast_fps = [], []
    for _ in range(repeats):
        ref_fps.append(len(images) / _timed(ref, images))
        fast_fps.append(len(images) / _timed(fast, images))
    return ref_fps, fast_fps


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    camera = Camera()
    rng = np.random.default_rng(args.seed)
    images = []
    for _ in range(args.frames):
        scene = scenes.random_scene(rng, camera, (1.0, 4.0), zone_chance=0.5)
        images.append(camera.render(scene.pose, scene.world, scene.light, rng).image)
    t0 = time.perf_counter()
    fast = FastDetector(DEFAULT)
    build_s = time.perf_counter() - t0
    same = all(fast.detect(img) == reference.detect(img, DEFAULT) for img in images)
    ref_runs, fast_runs = _fps_both(lambda img: reference.detect(img, DEFAULT), fast.detect,
                                    images, args.repeats)
    ref_fps, fast_fps = statistics.median(ref_runs), statistics.median(fast_runs)
    ratio = statistics.median(f / r for f, r in zip(fast_runs, ref_runs))
    t0 = time.perf_counter()
    for _ in range(3):
        for i in range(10):
            scene = scenes.random_scene(rng, camera, (1.0, 4.0))
            camera.render(scene.pose, scene.world, scene.light, rng)
    render_fps = 30 / (time.perf_counter() - t0)
    print(json.dumps({
        "reference_fps": round(ref_fps, 1), "fast_fps": round(fast_fps, 1),
        "ratio": round(ratio, 2), "frames": len(images), "repeats": args.repeats,
        "fast_fps_range": [round(min(fast_runs), 1), round(max(fast_runs), 1)],
        "size": [camera.width_px, camera.height_px], "colors": list(DEFAULT.colors),
        "drop_zone": True, "threads": 1, "same_detections": same,
        "table_build_s": round(build_s, 2), "render_fps": round(render_fps, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
