"""Detection recall and precision >= 98 % after per-light calibration, and localisation error,
on seeded sets of rendered frames (the 500-frame figure comes from bench/vision_accuracy.py).
Two seeds, so that the thresholds are not fitted to one draw; each measured about 0.99 or more."""

from __future__ import annotations

import pytest

from fleet.sim import vision_eval as evaluate


@pytest.mark.parametrize("seed", [1, 2])
def test_recall_precision_and_localisation_on_seeded_frames(seed):
    report = evaluate.run(lights=6, frames_per_light=20, seed=seed)
    s = report.summary()
    msg = f"seed {seed}: {s}"
    assert s["frames"] == 120 and s["discs"] >= 400, msg
    assert s["recall"] >= 0.98, msg
    assert s["precision"] >= 0.98, msg
    assert s["error_m_by_alt"]["3.0"]["p95"] <= 0.10, msg
