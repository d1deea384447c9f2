"""Detection recall and precision >= 98 % after per-light calibration, and localisation error,
on a seeded set of rendered frames (the 500-frame figure comes from bench/vision_accuracy.py)."""

from __future__ import annotations

from fleet.vision import evaluate


def test_recall_precision_and_localisation_on_seeded_frames():
    report = evaluate.run(lights=6, frames_per_light=20, seed=1)
    s = report.summary()
    msg = f"seed 1: {s}"
    assert s["frames"] == 120 and s["discs"] >= 400, msg
    assert s["recall"] >= 0.98, msg
    assert s["precision"] >= 0.98, msg
    assert s["error_m_by_alt"]["3.0"]["p95"] <= 0.10, msg
