"""Detection recall/precision per field condition and localisation error on seeded rendered
frames; JSON only.

Each light is calibrated once (the calibrate code path, on one frame of that light); then, per
condition (clean, distractors, blur, compression, shadow_bands, all), ``--frames-per-light``
frames from 1 to 4 m altitude are detected with the disc prior and, as the baseline measured in
the same run, without it.  The camera draws through the simulator's real lens; the prior and
the localisation use the model fitted from a few calibration points.

    .venv/bin/python bench/vision_accuracy.py [--lights 10] [--frames-per-light 30] [--seed 0]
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
    ap.add_argument("--frames-per-light", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    out = evaluate.run(args.lights, args.frames_per_light, seed=args.seed).summary()
    out["target"] = {"precision_min": 0.95, "recall_min": 0.90}
    out["met"] = all(c["precision"] >= 0.95 and c["recall"] >= 0.90
                     for c in out["conditions"].values())
    out["seed"] = args.seed
    out["lights"] = args.lights
    out["frames_per_light"] = args.frames_per_light
    out["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
