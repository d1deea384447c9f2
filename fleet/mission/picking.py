"""The picking state machine: the paper's descending cone, with a retry limit, made for wind.

Per camera frame the confidence is updated, ``c = 0.95 c + 0.05 seen``.  The drone tracks the
estimated object position laterally.  It steps its target altitude down (15 % per step above
1 m, 7 % below; the paper's 10 % above is ``step_high=0.9``) only while ``c >= 0.2`` and it is
inside the cone: horizontal error and speed under radii that shrink linearly from 0.30 m /
0.5 m/s at 3 m to 0.05 m / 0.15 m/s at the bottom.  Each step waits until the drone is within
8 % (at least 8 cm) of the current target.  When the confidence drops below the threshold it
goes back to the last position where it was inside the cone and climbs; back up at 3 m it looks
for ``reacquire_s`` more, and only then counts a failed attempt.  At the bottom it presses down until the gripper's push-button has
read "picked" for 0.5 s.  A gust that blows it out of the cone before the pad touches makes it
hover ``hover_above_m`` over the disc until it is centred again (that is no failed press); a
press that holds nothing for ``press_timeout_s`` climbs ``retreat_m`` clear of the disc
(``retreat``), a failed attempt, and descends again from there.  Each attempt starts with the
confidence reset to ``c_reset`` (0.5, so about 18 frames unseen, 0.9 s at 20 Hz, fall below the
threshold); after ``max_attempts`` failed attempts the pick has failed.  The worker's set-points
lean into the wind (:mod:`fleet.worker.trim`); docs/mission.md has the figures.

Each frame's fix moves the object's place ``fix_gain`` of the way (a running mean: the disc
stays put, the estimate's and the lens's noise do not); a fix farther than ``fix_jump_m`` is
taken whole.  Pure: ``step(state, frame, cfg) -> (state, GotoEnu)``; ``frame`` is one camera frame's worth of
input, ``now`` comes in with it.
"""

from __future__ import annotations

import msgspec

from fleet.mission.commands import GotoEnu, Xy, Xyz


class PickConfig(msgspec.Struct, frozen=True):
    top_alt_m: float = 3.0  # where an attempt starts and where climbing back means failure
    bottom_alt_m: float = 0.3  # the object's top (the paper's discs sit on 0.3 m stands)
    press_m: float = 0.05  # how far below the bottom the last set-point goes
    threshold: float = 0.2
    c_reset: float = 0.5
    pos_radius_top_m: float = 0.30
    pos_radius_bottom_m: float = 0.05
    vel_radius_top_m_s: float = 0.5
    vel_radius_bottom_m_s: float = 0.15
    step_high: float = 0.85  # the paper's 10 %; 15 % above 1 m keeps a pick in wind short
    step_low: float = 0.93
    low_alt_m: float = 1.0
    reach_tol_m: float = 0.08
    reach_frac: float = 0.08  # of the target altitude
    confirm_s: float = 0.5
    press_timeout_s: float = 2.0
    retreat_m: float = 0.5  # a press that held nothing climbs this far above the bottom
    hover_above_m: float = 0.08  # pressing but off centre, not yet touching: wait this high
    contact_m: float = 0.035  # below bottom + this the pad may be touching the disc
    max_attempts: int = 5
    speed_m_s: float = 1.0
    fix_gain: float = 0.3  # a frame's fix moves the object this far: the disc stays put, noise not
    reacquire_s: float = 3.0  # back at the top without the object: look this long before failing
    fix_jump_m: float = 0.5  # a fix farther than this from the object is taken whole


class PickState(msgspec.Struct, frozen=True):
    phase: str = "track"  # track | fallback | press | retreat | picked | failed
    confidence: float = 0.5
    target_z_m: float = 3.0
    object_xy: Xy = (0.0, 0.0)
    good: Xyz = (0.0, 0.0, 3.0)  # last position inside the cone with enough confidence
    attempts: int = 0  # failed attempts so far
    since_s: float = 0.0  # when the button started reading "picked" / when pressing started
    pressed: bool = False
    top_since_s: float | None = None  # back at the top without the object since


class Frame(msgspec.Struct, frozen=True):
    now: float
    pos: Xyz
    vel: Xyz
    seen: bool
    object_xy: Xy | None
    gripper_picked: bool


def start(object_xy: Xy, pos: Xyz, cfg: PickConfig = PickConfig()) -> PickState:
    z = min(cfg.top_alt_m, max(pos[2], cfg.bottom_alt_m))
    return PickState("track", cfg.c_reset, z, object_xy, (object_xy[0], object_xy[1], z))


def cone_radius(z_m: float, top: float, bottom: float, cfg: PickConfig) -> float:
    span = cfg.top_alt_m - cfg.bottom_alt_m
    f = min(1.0, max(0.0, (z_m - cfg.bottom_alt_m) / span))
    return bottom + (top - bottom) * f


def in_cone(pos: Xyz, vel: Xyz, obj: Xy, cfg: PickConfig) -> bool:
    err = ((pos[0] - obj[0]) ** 2 + (pos[1] - obj[1]) ** 2) ** 0.5
    speed = (vel[0] ** 2 + vel[1] ** 2) ** 0.5
    return (err <= cone_radius(pos[2], cfg.pos_radius_top_m, cfg.pos_radius_bottom_m, cfg)
            and speed <= cone_radius(pos[2], cfg.vel_radius_top_m_s, cfg.vel_radius_bottom_m_s, cfg))


def _goto(x: float, y: float, z: float, cfg: PickConfig) -> GotoEnu:
    return GotoEnu(x, y, z, cfg.speed_m_s)


def step(s: PickState, f: Frame, cfg: PickConfig = PickConfig()) -> tuple[PickState, GotoEnu]:
    if s.phase in ("picked", "failed"):
        return s, _goto(f.pos[0], f.pos[1], f.pos[2], cfg)
    c = 0.95 * s.confidence + (0.05 if f.seen else 0.0)
    obj = _blend(s.object_xy, f.object_xy, cfg) if f.seen else s.object_xy
    s = msgspec.structs.replace(s, confidence=c, object_xy=obj)
    if s.phase == "press":
        return _press(s, f, cfg)
    if c < cfg.threshold and s.phase == "track":
        s = msgspec.structs.replace(s, phase="fallback", target_z_m=s.good[2])
    if s.phase == "fallback":
        return _fallback(s, f, cfg)
    if s.phase == "retreat":
        return _retreat(s, f, cfg)
    return _track(s, f, cfg)


def _blend(old: Xy, fix: Xy | None, cfg: PickConfig) -> Xy:
    """The object's place after one more fix: a running mean, since the disc does not move and
    each fix carries the estimate's and the lens's noise; a far fix is a new sighting."""
    if fix is None:
        return old
    dx, dy = fix[0] - old[0], fix[1] - old[1]
    if (dx * dx + dy * dy) ** 0.5 > cfg.fix_jump_m:
        return fix
    return (old[0] + cfg.fix_gain * dx, old[1] + cfg.fix_gain * dy)


def _reached(s: PickState, f: Frame, cfg: PickConfig) -> bool:
    return abs(f.pos[2] - s.target_z_m) <= max(cfg.reach_tol_m, cfg.reach_frac * s.target_z_m)


def _track(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    ox, oy = s.object_xy
    if in_cone(f.pos, f.vel, s.object_xy, cfg):
        s = msgspec.structs.replace(s, good=(ox, oy, max(f.pos[2], s.target_z_m)))
        if _reached(s, f, cfg):
            k = cfg.step_low if s.target_z_m < cfg.low_alt_m else cfg.step_high
            z = s.target_z_m * k
            if z <= cfg.bottom_alt_m:
                z = cfg.bottom_alt_m - cfg.press_m
                s = msgspec.structs.replace(s, phase="press", since_s=f.now, pressed=False)
            s = msgspec.structs.replace(s, target_z_m=z)
    return s, _goto(ox, oy, s.target_z_m, cfg)


def _fallback(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    gx, gy, _gz = s.good
    if s.confidence >= cfg.threshold:
        return (msgspec.structs.replace(s, phase="track", top_since_s=None),
                _goto(gx, gy, s.target_z_m, cfg))
    near = ((f.pos[0] - gx) ** 2 + (f.pos[1] - gy) ** 2) ** 0.5 <= cfg.pos_radius_top_m
    if f.pos[2] >= cfg.top_alt_m - cfg.reach_tol_m and near:
        if s.top_since_s is None:  # hold and look a while: a frame or two unseen is no failure
            s = msgspec.structs.replace(s, top_since_s=f.now)
        if f.now - s.top_since_s < cfg.reacquire_s:
            return s, _goto(gx, gy, s.target_z_m, cfg)
        return _failed_attempt(msgspec.structs.replace(s, top_since_s=None), f, cfg)
    if near and _reached(s, f, cfg):
        s = msgspec.structs.replace(s, target_z_m=min(cfg.top_alt_m, s.target_z_m / cfg.step_high))
    return s, _goto(gx, gy, s.target_z_m, cfg)


def _failed_attempt(s: PickState, f: Frame, cfg: PickConfig,
                    restart_z: float | None = None) -> tuple[PickState, GotoEnu]:
    attempts = s.attempts + 1
    gx, gy, _ = s.good
    z = cfg.top_alt_m if restart_z is None else restart_z
    if attempts >= cfg.max_attempts:
        return (msgspec.structs.replace(s, phase="failed", attempts=attempts),
                _goto(f.pos[0], f.pos[1], cfg.top_alt_m, cfg))
    s = msgspec.structs.replace(s, phase="track", attempts=attempts, confidence=cfg.c_reset,
                                target_z_m=z, good=(gx, gy, z))
    return s, _goto(gx, gy, z, cfg)


def _retreat_z(cfg: PickConfig) -> float:
    return min(cfg.top_alt_m, cfg.bottom_alt_m + cfg.retreat_m)


def _press(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    ox, oy = s.object_xy
    if f.gripper_picked:
        if not s.pressed:
            s = msgspec.structs.replace(s, pressed=True, since_s=f.now)
        elif f.now - s.since_s >= cfg.confirm_s - 1e-9:
            return msgspec.structs.replace(s, phase="picked"), _goto(f.pos[0], f.pos[1], f.pos[2], cfg)
        return s, _goto(ox, oy, s.target_z_m, cfg)
    if s.pressed:  # the button let go: start timing the press again
        s = msgspec.structs.replace(s, pressed=False, since_s=f.now)
    above = f.pos[2] - cfg.bottom_alt_m
    if above > cfg.contact_m and not in_cone(f.pos, f.vel, s.object_xy, cfg):
        # blown off centre before the pad touched: hover just above the disc, re-centre, and
        # only then come down (the press timer starts again)
        s = msgspec.structs.replace(s, since_s=f.now)
        return s, _goto(ox, oy, cfg.bottom_alt_m + cfg.hover_above_m, cfg)
    if f.now - s.since_s > cfg.press_timeout_s:
        z = _retreat_z(cfg)
        s = msgspec.structs.replace(s, phase="retreat", target_z_m=z, good=(ox, oy, z))
        return s, _goto(ox, oy, s.target_z_m, cfg)
    return s, _goto(ox, oy, s.target_z_m, cfg)


def _retreat(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    """The press found nothing to hold: climb clear of the disc (``retreat_m``), a failed
    attempt, and descend again from there."""
    z = _retreat_z(cfg)
    if f.pos[2] >= z - cfg.reach_tol_m:
        return _failed_attempt(s, f, cfg, restart_z=z)
    gx, gy, _ = s.good
    return s, _goto(gx, gy, z, cfg)
