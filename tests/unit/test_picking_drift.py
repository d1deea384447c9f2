"""The picking FSM against a disc whose place in the estimate's frame drifts (the estimate's bias
wanders a few cm/s) seen through a camera with 0.2 s of latency: a closed loop with fake time,
a PX4-like position loop (P 0.95/s, 0.25 s velocity response, velocity feed-forward), the
worker's own wind trim, gusts, and a magnet that catches within 8 cm."""

from __future__ import annotations

import math
import random

import pytest

from fleet.mission import drift, picking
from fleet.mission.picking import Frame, PickConfig
from fleet.worker.trim import WindTrim

CFG = PickConfig()
DISC = (10.0, 20.0)
REACH_M, CONTACT_M, CLEAR_M = 0.08, 0.03, 0.15  # the simulated magnet (fleet/sim/magnet.py)
TICK_S, FRAME_S = 0.05, 1 / 15


def fly(seed: int, drift_m_s=(0.05, 0.0), latency_s: float = 0.2, gust_m_s2: float = 0.4,
        t_max_s: float = 60.0, follow: float = 0.0) -> dict:
    """One pick, from 3 m over the disc's first fix.  Returns the true offsets of the pad from
    the disc at each first touch (an attempt's contact) and whether and when it was held.
    ``follow``: the share of the drone's own offset from the disc that a fix carries (a lens
    that under-reports offsets: the fixes then follow the drone's motion)."""
    rng = random.Random(seed)

    def seems(t):  # the disc's place in the estimate's frame at t
        return DISC[0] + drift_m_s[0] * t, DISC[1] + drift_m_s[1] * t

    pos, vel = [seems(0.0)[0] + 0.1, seems(0.0)[1], 3.0], [0.0, 0.0, 0.0]
    gust = [0.0, 0.0]
    trim = WindTrim()
    frames = []  # (delivered at, captured at, fix)
    t_cap = 0.0
    s = picking.start(seems(0.0), tuple(pos), CFG, 0.0)
    touches, touching, caught, held_since = [], False, False, None
    t = 0.0
    while t < t_max_s:
        while t_cap <= t:
            fix = tuple(c + follow * (p - c) + rng.gauss(0.0, 0.01)
                        for c, p in zip(seems(t_cap), pos))
            frames.append((t_cap + latency_s + rng.uniform(0.0, 0.02), t_cap, fix))
            t_cap += FRAME_S
        ready = [f for f in frames if f[0] <= t]
        fresh = ready[-1] if ready and t - ready[-1][0] <= 0.35 else None
        d = seems(t)
        off = math.hypot(pos[0] - d[0], pos[1] - d[1])
        if pos[2] <= CFG.bottom_alt_m + CONTACT_M and not touching and not caught:
            touches.append(off)  # one contact is one try: it catches within reach or misses
            touching, caught = True, off <= REACH_M
        elif pos[2] > CFG.bottom_alt_m + CLEAR_M:
            touching = False
        held = caught
        held_since = (held_since if held_since is not None else t) if held else None
        f = Frame(t, tuple(pos), tuple(vel), fresh is not None,
                  fresh[2] if fresh else None, held and t - held_since >= 0.1,
                  fresh[1] if fresh else None)
        s, cmd = picking.step(s, f, CFG)
        if s.phase in ("picked", "failed"):
            return {"touches": touches, "phase": s.phase, "t_s": t, "attempts": s.attempts}
        oe, on = trim.update((cmd.x_m, cmd.y_m), (pos[0], pos[1]), (vel[0], vel[1]), TICK_S)
        sp = (cmd.x_m + oe, cmd.y_m + on)
        a = math.exp(-TICK_S / 2.0)
        gust = [a * g + gust_m_s2 * math.sqrt(1 - a * a) * rng.gauss(0.0, 1.0) for g in gust]
        for i in range(2):
            ff = (getattr(cmd, "vx_m_s", 0.0), getattr(cmd, "vy_m_s", 0.0))  # (before: none)
            v_cmd = ff[i] + 0.95 * (sp[i] - pos[i])
            vel[i] += ((v_cmd - vel[i]) / 0.25 + gust[i]) * TICK_S
            pos[i] += vel[i] * TICK_S
        vz = max(-1.5, min(3.0, 1.0 * (cmd.z_m - pos[2])))
        vel[2] += (vz - vel[2]) / 0.25 * TICK_S
        pos[2] = max(CFG.bottom_alt_m, pos[2] + vel[2] * TICK_S)  # the disc's top stops the pad
        t += TICK_S
    return {"touches": touches, "phase": s.phase, "t_s": t, "attempts": s.attempts}


def test_the_filter_learns_a_drift_and_propagates_it_to_now():
    d = drift.begin((0.0, 0.0), t_s=0.0)
    for k in range(1, 60):  # 4 s of fixes of a place moving at 5 cm/s east
        d = drift.fold(d, (0.05 * k / 15, 0.0), k / 15)
    xy, v, sd = drift.at(d, 59 / 15 + 0.3)
    assert v[0] == pytest.approx(0.05, abs=0.005) and abs(v[1]) < 0.005
    assert xy[0] == pytest.approx(0.05 * (59 / 15 + 0.3), abs=0.005), "propagated to now"
    assert sd < 0.02
    assert drift.fold(d, (9.0, 9.0), 1.0) == d, "an older fix than the newest is ignored"
    far, v_far, _ = drift.at(d, 59 / 15 + 5.0)
    assert v_far == (0.0, 0.0) and far[0] == pytest.approx(xy[0] + 0.05 * 0.7, abs=0.005), \
        "not chased past the horizon"


@pytest.mark.parametrize("seed", range(6))
def test_a_drifting_disc_seen_late_is_pressed_within_the_magnets_reach(seed):
    # a fast drift (8.5 cm/s: the bias's 2-sigma) seen 0.3 s late (0.25 s from capture to a
    # localised fix in the full stack, plus the tick): the running mean that came before this
    # filter touched 5.6 cm off (median of 12 seeds), at worst 10 cm, a failed attempt
    r = fly(seed, drift_m_s=(0.08, 0.03), latency_s=0.3)
    assert r["touches"], f"seed {seed}: never touched ({r})"
    assert r["touches"][0] <= 0.05, f"seed {seed}: first touch {r['touches'][0]:.3f} m off"
    assert r["phase"] == "picked" and r["attempts"] == 0, f"seed {seed}: {r}"


def test_a_still_disc_is_picked_as_before():
    r = fly(7, drift_m_s=(0.0, 0.0))
    assert r["phase"] == "picked" and r["attempts"] == 0 and r["touches"][0] <= 0.04


def test_the_last_step_stops_clear_of_the_disc_and_presses_only_when_it_will_come_down_centred():
    low = CFG.bottom_alt_m + CFG.hover_above_m
    s = picking.start(DISC, (DISC[0], DISC[1], 0.4), CFG, 0.0)
    s = msgspec_replace(s, target_z_m=0.4)
    s, cmd = picking.step(s, Frame(0.05, (DISC[0], DISC[1], 0.4), (0, 0, 0), True, DISC, False,
                                   0.0), CFG)
    assert s.phase == "track" and cmd.z_m == pytest.approx(low), "not into the magnet's contact"
    here = (DISC[0] + 0.02, DISC[1], low)
    s2, cmd = picking.step(s, Frame(0.1, here, (0.1, 0.0, 0.0), True, DISC, False, 0.05), CFG)
    assert s2.phase == "track" and cmd.z_m == pytest.approx(low), \
        "2 cm off now but 7 cm by the touch at 10 cm/s: hold and centre first"
    s3, cmd = picking.step(s, Frame(0.1, here, (0.0, 0.0, 0.0), True, DISC, False, 0.05), CFG)
    assert s3.phase == "press" and cmd.z_m < CFG.bottom_alt_m


def msgspec_replace(s, **kw):
    import msgspec

    return msgspec.structs.replace(s, **kw)
