"""Detection recall/precision and localisation error on seeded rendered frames; JSON only.

Each lighting condition is calibrated once (the calibrate code path, on one frame of that light),
then ``--frames-per-light`` frames from 1 to 4 m altitude are detected and localised.

    .venv/bin/python bench/vision_accuracy.py [--lights 10] [--frames-per-light 50] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import time

import cv2

from fleet.sim import vision_eval as evaluate


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lights", type=int, default=10)
    ap.add_argument("--frames-per-light", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    report = evaluate.run(args.lights, args.frames_per_light, seed=args.seed)
    out = report.summary()
    out["seed"] = args.seed
    out["lights"] = args.lights
    out["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
