"""Detection recall and precision per field condition (clean, distractors, blur, compression,
shadow bands, all) on the simulator's frames (its real lens; the prior and localisation through
the fitted model), and localisation error at 3 m.  The full figures come from
bench/vision_accuracy.py; this is a short seeded run of the same code."""

from __future__ import annotations

from fleet.sim import vision_eval as evaluate


def test_recall_precision_per_condition_and_localisation():
    seed = 2
    s = evaluate.run(lights=3, frames_per_light=7, seed=seed).summary()
    conds = s["conditions"]
    assert set(conds) == {"clean", "distractors", "blur", "compression", "shadow_bands", "all"}
    for name, c in conds.items():
        msg = f"seed {seed}, {name}: {c}"
        assert c["frames"] == 21 and c["discs"] >= 60, msg
        assert c["precision"] >= 0.95 and c["recall"] >= 0.90, msg
    # the baseline without the prior is fooled by the distractors
    assert conds["distractors"]["baseline_no_prior"]["precision"] < 0.8, conds["distractors"]
    errs = [c["error_m_by_alt"]["3.0"]["p95"] for c in conds.values()
            if "3.0" in c.get("error_m_by_alt", {})]
    assert errs and max(errs) <= 0.10, errs
    assert 0.003 < s["lens_error_3m"]["rms_m"] < 0.05, s["lens_error_3m"]
