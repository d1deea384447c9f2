"""Frames per second of the reference and the fast detector, same frames, one core; JSON only.

    .venv/bin/python bench/vision.py [--frames N] [--seed S]
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from fleet.sim.camera import Camera
from fleet.vision import reference, scenes
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT


def _fps(fn, images, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):  # best of several passes: the machine is shared
        t0 = time.perf_counter()
        for img in images:
            fn(img)
        best = min(best, time.perf_counter() - t0)
    return len(images) / best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=5)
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
    ref_fps = _fps(lambda img: reference.detect(img, DEFAULT), images, args.repeats)
    fast_fps = _fps(fast.detect, images, args.repeats)
    t0 = time.perf_counter()
    for _ in range(3):
        for i in range(10):
            scene = scenes.random_scene(rng, camera, (1.0, 4.0))
            camera.render(scene.pose, scene.world, scene.light, rng)
    render_fps = 30 / (time.perf_counter() - t0)
    print(json.dumps({
        "reference_fps": round(ref_fps, 1), "fast_fps": round(fast_fps, 1),
        "ratio": round(fast_fps / ref_fps, 2), "frames": len(images),
        "size": [camera.width_px, camera.height_px], "colors": list(DEFAULT.colors),
        "drop_zone": True, "threads": 1, "same_detections": same,
        "table_build_s": round(build_s, 2), "render_fps": round(render_fps, 1)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
