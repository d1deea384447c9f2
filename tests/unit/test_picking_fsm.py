"""The picking state machine (the paper's descending cone): every transition, failures included."""

from __future__ import annotations

import pytest

from fleet.mission import picking
from fleet.mission.picking import Frame, PickConfig, PickState

CFG = PickConfig()
OBJ = (10.0, 20.0)


def frame(t, pos, seen=True, vel=(0.0, 0.0, 0.0), obj=OBJ, button=False):
    return Frame(t, pos, vel, seen, obj if seen else None, button)


def over(z):
    return (OBJ[0], OBJ[1], z)


def test_confidence_follows_the_papers_filter_and_resets_per_attempt():
    s = picking.start(OBJ, over(3.0))
    assert s.confidence == CFG.c_reset and s.attempts == 0 and s.phase == "track"
    s1, _ = picking.step(s, frame(0.0, (30.0, 30.0, 3.0)), CFG)  # seen, far outside the cone
    assert s1.confidence == pytest.approx(0.95 * 0.5 + 0.05)
    s2, _ = picking.step(s1, frame(0.05, (30.0, 30.0, 3.0), seen=False), CFG)
    assert s2.confidence == pytest.approx(0.95 * s1.confidence)


def test_cone_shrinks_linearly_from_top_to_bottom():
    assert picking.cone_radius(3.0, 0.30, 0.05, CFG) == pytest.approx(0.30)
    assert picking.cone_radius(CFG.bottom_alt_m, 0.30, 0.05, CFG) == pytest.approx(0.05)
    mid = (3.0 + CFG.bottom_alt_m) / 2
    assert picking.cone_radius(mid, 0.30, 0.05, CFG) == pytest.approx(0.175)
    assert picking.cone_radius(mid, 0.5, 0.15, CFG) == pytest.approx(0.325)
    assert picking.in_cone((OBJ[0] + 0.25, OBJ[1], 3.0), (0, 0, 0), OBJ, CFG)
    assert not picking.in_cone((OBJ[0] + 0.25, OBJ[1], 1.0), (0, 0, 0), OBJ, CFG)
    assert not picking.in_cone(over(3.0), (0.6, 0.0, 0.0), OBJ, CFG), "too fast to descend"


def test_tracks_laterally_without_descending_outside_the_cone():
    s = picking.start(OBJ, (11.0, 20.0, 3.0))
    s, cmd = picking.step(s, frame(0.0, (11.0, 20.0, 3.0)), CFG)
    assert (cmd.x_m, cmd.y_m) == OBJ and cmd.z_m == 3.0 and s.target_z_m == 3.0
    s, cmd = picking.step(s, frame(0.05, over(3.0), vel=(0.7, 0.0, 0.0)), CFG)
    assert s.target_z_m == 3.0, "moving faster than the velocity cone: no descent"


PAPER = PickConfig(step_high=0.90, reach_tol_m=0.05, reach_frac=0.04)  # the paper's steps


def test_descends_ten_percent_per_step_then_seven_below_one_metre():
    s = picking.start(OBJ, over(3.0))
    s, cmd = picking.step(s, frame(0.0, over(3.0)), PAPER)
    assert s.target_z_m == pytest.approx(2.7) and cmd.z_m == pytest.approx(2.7)
    s, _ = picking.step(s, frame(0.05, over(2.9)), PAPER)  # not at 2.7 yet: hold the target
    assert s.target_z_m == pytest.approx(2.7)
    s, _ = picking.step(s, frame(0.1, over(2.7)), PAPER)
    assert s.target_z_m == pytest.approx(2.43)
    low = msgspec_replace(s, target_z_m=0.9)
    low, _ = picking.step(low, frame(0.15, over(0.9)), PAPER)
    assert low.target_z_m == pytest.approx(0.9 * 0.93)


def test_the_default_steps_fifteen_percent_above_a_metre_within_eight_percent_reached():
    s = picking.start(OBJ, over(3.0))
    s, cmd = picking.step(s, frame(0.0, over(3.0)), CFG)
    assert s.target_z_m == pytest.approx(2.55) and cmd.z_m == pytest.approx(2.55)
    s, _ = picking.step(s, frame(0.05, over(2.8)), CFG)  # 0.25 m off: not reached
    assert s.target_z_m == pytest.approx(2.55)
    s, _ = picking.step(s, frame(0.1, over(2.7)), CFG)  # within 8 % of 2.55: the next step
    assert s.target_z_m == pytest.approx(2.55 * 0.85)


def msgspec_replace(s: PickState, **kw) -> PickState:
    import msgspec

    return msgspec.structs.replace(s, **kw)


def descend_to_press(t=0.0):
    s = picking.start(OBJ, over(3.0))
    z = 3.0
    for _ in range(200):
        s, cmd = picking.step(s, frame(t, over(z)), CFG)
        t += 0.05
        z = cmd.z_m
        if s.phase == "press":
            return s, t
    raise AssertionError(f"never reached the bottom: {s}")


def test_reaches_the_bottom_and_presses_below_the_object_top():
    s, _t = descend_to_press()
    assert s.target_z_m == pytest.approx(CFG.bottom_alt_m - CFG.press_m)


def test_button_held_half_a_second_confirms_the_pick_and_a_flicker_restarts_the_timer():
    s, t = descend_to_press()
    z = s.target_z_m
    s, _ = picking.step(s, frame(t, over(z), button=True), CFG)
    s, _ = picking.step(s, frame(t + 0.3, over(z), button=True), CFG)
    assert s.phase == "press"
    s, _ = picking.step(s, frame(t + 0.35, over(z), button=False), CFG)  # flicker
    s, _ = picking.step(s, frame(t + 0.4, over(z), button=True), CFG)
    s, _ = picking.step(s, frame(t + 0.85, over(z), button=True), CFG)
    assert s.phase == "press", "the 0.5 s start again after a flicker"
    s, _ = picking.step(s, frame(t + 0.9, over(z), button=True), CFG)
    assert s.phase == "picked"


def test_low_confidence_falls_back_to_the_last_good_position_and_climbs():
    s = picking.start(OBJ, over(3.0))
    z, t = 3.0, 0.0
    for _ in range(12):  # descend a few steps
        s, cmd = picking.step(s, frame(t, over(z)), CFG)
        z, t = cmd.z_m, t + 0.05
    good = s.good
    assert good[2] < 3.0
    drifted = (OBJ[0] + 1.0, OBJ[1], z)
    for _ in range(30):
        s, cmd = picking.step(s, frame(t, drifted, seen=False), CFG)
        t += 0.05
        if s.phase == "fallback":
            break
    assert s.phase == "fallback" and s.confidence < CFG.threshold
    assert (cmd.x_m, cmd.y_m) == (good[0], good[1]), "back to where it last was inside the cone"
    # at the good position, still not seeing: climb step by step
    z0 = s.target_z_m
    s, cmd = picking.step(s, frame(t, (good[0], good[1], z0), seen=False), CFG)
    assert s.target_z_m == pytest.approx(min(3.0, z0 / CFG.step_high))
    # seeing it again: track and descend again
    for _ in range(3):
        s, _ = picking.step(s, frame(t, (good[0], good[1], s.target_z_m), seen=True), CFG)
    assert s.phase == "track"


def climb_to_failure(s: PickState, t: float) -> tuple[PickState, float]:
    z = s.target_z_m
    for _ in range(400):
        s, cmd = picking.step(s, frame(t, (s.good[0], s.good[1], z), seen=False), CFG)
        t += 0.05
        z = cmd.z_m
        if s.phase != "fallback":
            return s, t
    raise AssertionError("never climbed back to the top")


def test_reaching_three_metres_again_is_a_failed_attempt_that_resets_confidence():
    s = msgspec_replace(picking.start(OBJ, over(1.5)), phase="fallback", confidence=0.1,
                        good=(OBJ[0], OBJ[1], 1.5), target_z_m=1.5)
    s, t = climb_to_failure(s, 0.0)
    assert s.phase == "track" and s.attempts == 1
    assert s.confidence == CFG.c_reset and s.target_z_m == CFG.top_alt_m


def test_retry_limit_ends_in_failed():
    s = msgspec_replace(picking.start(OBJ, over(3.0)), attempts=CFG.max_attempts - 1, phase="fallback",
                        confidence=0.1, good=(OBJ[0], OBJ[1], 2.0), target_z_m=2.0)
    s, _ = climb_to_failure(s, 0.0)
    assert s.phase == "failed" and s.attempts == CFG.max_attempts
    s2, cmd = picking.step(s, frame(99.0, over(3.0)), CFG)
    assert s2.phase == "failed", "failed is final"


def test_a_press_that_holds_nothing_climbs_clear_and_counts_a_failure():
    s, t = descend_to_press()
    z = s.target_z_m
    s, _ = picking.step(s, frame(t + CFG.press_timeout_s + 0.1, over(z)), CFG)
    assert s.phase == "retreat"
    clear_z = CFG.bottom_alt_m + CFG.retreat_m
    s, cmd = picking.step(s, frame(t + 3.0, over(0.5)), CFG)
    assert s.phase == "retreat" and cmd.z_m == pytest.approx(clear_z)
    s, cmd = picking.step(s, frame(t + 5.0, over(clear_z)), CFG)
    assert s.phase == "track" and s.attempts == 1 and s.confidence == CFG.c_reset
    assert s.target_z_m == pytest.approx(clear_z), "the next descent starts from there"


def test_blown_off_centre_before_touching_it_hovers_just_above_until_centred():
    s, t = descend_to_press()
    high = CFG.bottom_alt_m + 0.06  # pressing, not touching yet
    s, cmd = picking.step(s, frame(t, (OBJ[0] + 0.08, OBJ[1], high)), CFG)
    assert s.phase == "press" and cmd.z_m == pytest.approx(CFG.bottom_alt_m + CFG.hover_above_m)
    assert (cmd.x_m, cmd.y_m) == OBJ
    s, cmd = picking.step(s, frame(t + CFG.press_timeout_s + 0.5, (OBJ[0] + 0.08, OBJ[1], high)),
                          CFG)
    assert s.phase == "press", "waiting above the disc is no failed press"
    s, cmd = picking.step(s, frame(t + CFG.press_timeout_s + 0.6, over(high)), CFG)
    assert s.phase == "press" and cmd.z_m == pytest.approx(CFG.bottom_alt_m - CFG.press_m)

def test_off_centre_above_the_disc_and_unseen_too_long_it_climbs_and_looks():
    """It re-centred on dead reckoning for 900 s, the disc out of the camera's view at the
    bottom and the estimate's bias walking the drone off it (fast simulator, session 14)."""
    s, t = descend_to_press()
    high = CFG.bottom_alt_m + 0.06
    off = (OBJ[0] + 0.3, OBJ[1], high)
    k = 0
    while s.phase == "press" and k < 200:  # 10 s at 20 Hz, bounded
        s, cmd = picking.step(s, frame(t, off, seen=False), CFG)
        t, k = t + 0.05, k + 1
    assert s.phase == "retreat" and "lost from view" in s.why
    assert k * 0.05 <= CFG.hover_unseen_s + 0.1
    assert cmd.z_m == pytest.approx(CFG.bottom_alt_m + CFG.retreat_m)


def test_fixes_are_averaged_since_the_disc_stays_put_and_a_far_fix_is_taken_whole():
    import random

    rng = random.Random(4)
    s = picking.start(OBJ, over(2.0))
    errs = []
    for k in range(200):  # fixes with 4 cm of noise per axis around the true disc
        fix = (OBJ[0] + rng.gauss(0, 0.04), OBJ[1] + rng.gauss(0, 0.04))
        s, _ = picking.step(s, frame(0.05 * k, over(2.0), obj=fix), CFG)
        errs.append(((s.object_xy[0] - OBJ[0]) ** 2 + (s.object_xy[1] - OBJ[1]) ** 2) ** 0.5)
    rms = (sum(e * e for e in errs[20:]) / len(errs[20:])) ** 0.5
    assert rms < 0.6 * 0.04 * 2 ** 0.5, "the object's place is steadier than any one fix"
    far = (OBJ[0] + 2.0, OBJ[1])
    s, _ = picking.step(s, frame(11.0, over(2.0), obj=far), CFG)
    assert s.object_xy == far
    s, _ = picking.step(s, frame(11.05, over(2.0), seen=False), CFG)
    assert s.object_xy == far, "an unseen frame keeps the object where it was"


def test_back_at_the_top_unseen_it_looks_a_while_and_a_sighting_then_is_no_failure():
    s = msgspec_replace(picking.start(OBJ, over(3.0)), phase="fallback", confidence=0.1,
                        good=(OBJ[0], OBJ[1], 3.0), target_z_m=3.0)
    s, cmd = picking.step(s, frame(0.0, over(3.0), seen=False), CFG)
    assert s.phase == "fallback" and s.attempts == 0 and (cmd.x_m, cmd.y_m) == OBJ
    s, _ = picking.step(s, frame(1.0, over(3.0), seen=False), CFG)
    assert s.phase == "fallback" and s.attempts == 0
    for k in range(12):  # seen again: the confidence climbs back over the threshold
        s, _ = picking.step(s, frame(1.05 + 0.05 * k, over(3.0)), CFG)
    assert s.phase == "track" and s.attempts == 0 and s.top_since_s is None


def _never_seen_again(cfg: PickConfig, at_xy) -> tuple[PickState, float]:
    s = picking.start(OBJ, over(3.0))
    t = 0.0
    s, _ = picking.step(s, frame(t, over(3.0)), cfg)
    while s.phase not in ("failed", "picked") and t < 60.0:
        t += 0.05
        s, _cmd = picking.step(s, frame(t, (*at_xy(s), 3.0), seen=False), cfg)
    return s, t


def test_an_object_never_seen_again_is_given_up_after_ten_seconds_not_five_attempts():
    # seen once (another drone then took it, or it was a false sighting): each attempt is a
    # look of reacquire_s at the top and a second of reset confidence; 5 of them hovered 25 s.
    # Held 0.2 m off the object (losses not centred, so the rule of the next test stays out)
    s, t = _never_seen_again(CFG, lambda s: (s.good[0] + 0.2, s.good[1]))
    assert s.phase == "failed" and s.attempts < CFG.max_attempts and s.centred_losses == 0
    assert CFG.unseen_give_up_s <= t <= CFG.unseen_give_up_s + CFG.reacquire_s + 2.0
    lost = msgspec_replace(picking.start(OBJ, over(1.5)), phase="fallback", confidence=0.1,
                           good=(OBJ[0], OBJ[1], 1.5), target_z_m=1.5)
    lost, _t = climb_to_failure(lost, 0.0)
    assert lost.phase == "track" and lost.attempts == 1, "lost a moment ago: it tries again"


def test_an_object_that_vanishes_twice_with_the_drone_centred_over_it_high_up_is_no_disc():
    """A bucket lid the detector takes for a disc from 3 m and rejects from 2.7 m: each attempt
    is lost centred, it is seen again at the top, and five attempts cost 32 s in a full-stack
    run (session 12). Two such losses end the pick; a loss off centre or low does not count."""
    s, t = _never_seen_again(CFG, lambda s: (s.good[0], s.good[1]))
    assert s.phase == "failed" and s.attempts == CFG.centred_losses_give_up == s.centred_losses
    assert t < CFG.unseen_give_up_s
    off = msgspec_replace(picking.start(OBJ, over(2.8)), phase="track", confidence=0.19,
                          good=(OBJ[0], OBJ[1], 2.8), target_z_m=2.8)
    off, _ = picking.step(off, frame(0.0, (OBJ[0] + 0.5, OBJ[1], 2.8), seen=False), CFG)
    assert off.phase == "fallback" and not off.lost_centred, "0.5 m off: the wind, not a lid"
    low = msgspec_replace(picking.start(OBJ, over(1.2)), phase="track", confidence=0.19,
                          good=(OBJ[0], OBJ[1], 1.2), target_z_m=1.2)
    low, _ = picking.step(low, frame(0.0, over(1.2), seen=False), CFG)
    assert low.phase == "fallback" and not low.lost_centred, "at 1.2 m a disc may leave the view"
