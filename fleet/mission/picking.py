"""The picking state machine: the paper's descending cone, with a retry limit, made for wind.

Per camera frame the confidence is updated, ``c = 0.95 c + 0.05 seen``.  The drone tracks the
estimated object position laterally.  It steps its target altitude down (15 % per step above
1 m, 7 % below; the paper's 10 % above is ``step_high=0.9``) only while ``c >= 0.2`` and it is
inside the cone: horizontal error and speed under radii that shrink linearly from 0.30 m /
0.5 m/s at 3 m to 0.05 m / 0.15 m/s at the bottom.  Each step waits until the drone is within
8 % (at least 12 cm) of the current target.  When the confidence drops below the threshold it
goes back to the last position where it was inside the cone and climbs; back up at 3 m it looks
for ``reacquire_s`` more, and only then counts a failed attempt.  The last step stops
``hover_above_m`` over the disc's top (a step lower would touch: one touch is one try); the
press follows there, and holds until the gripper's push-button has read "picked" for 0.5 s.
A gust that blows it out of the cone before the pad touches makes it hover ``hover_above_m``
over the disc until it is centred again (that is no failed press); a press that holds nothing
for ``press_timeout_s`` climbs ``retreat_m`` clear of the disc (``retreat``), a failed attempt,
and descends again from there.  Each attempt starts with the confidence reset to ``c_reset``
(0.5: about 18 frames unseen fall below the threshold); ``max_attempts`` failed, one unseen for
``unseen_give_up_s``, or two lost from view centred high (``lost_centred_m``): the pick failed.
The worker's set-points lean into the wind (:mod:`fleet.worker.trim`); docs/mission.md: figures.

The disc stays put but its place in the estimate's frame does not: the estimate's bias drifts
(centimetres a second) and each fix is from a frame captured 0.2 s ago.  A small Kalman filter
(:mod:`fleet.mission.drift`) tracks that apparent place and its velocity, each fix at its
capture instant (``Frame.fix_s``; a repeated fix counts once); the drone aims at the place
propagated to ``now`` and is given its velocity as a feed-forward (``GotoEnu.vx_m_s``).  A fix
farther than ``fix_jump_m`` starts the filter anew.  The press starts only when the offset, and
where the velocity relative to the disc takes it in ``press_lead_s``, plus the filter's
uncertainty are within ``press_reach_m``: else it hovers and centres first.  Pure:
``step(state, frame, cfg) -> (state, GotoEnu)``; ``frame`` is one tick's input, ``now`` with it.
"""

from __future__ import annotations

import msgspec

from fleet.mission import drift
from fleet.mission.commands import GotoEnu, Xy, Xyz


class PickConfig(msgspec.Struct, frozen=True):
    top_alt_m: float = 3.0  # where an attempt starts and where climbing back means failure
    bottom_alt_m: float = 0.3  # the object's top (the paper's discs sit on 0.3 m stands)
    press_m: float = 0.12  # the press aims this far below the top: down in 0.3 s, not 1 s
    threshold: float = 0.2
    c_reset: float = 0.5
    pos_radius_top_m: float = 0.30
    pos_radius_bottom_m: float = 0.05
    vel_radius_top_m_s: float = 0.5
    vel_radius_bottom_m_s: float = 0.15
    step_high: float = 0.85  # the paper's 10 %; 15 % above 1 m keeps a pick in wind short
    step_low: float = 0.93
    low_alt_m: float = 1.0
    reach_tol_m: float = 0.12  # below 1.5 m: 8 cm held the descent to about 0.1 m/s
    reach_frac: float = 0.08  # of the target altitude
    confirm_s: float = 0.5
    press_timeout_s: float = 2.0
    retreat_m: float = 0.5  # a press that held nothing climbs this far above the bottom
    hover_above_m: float = 0.08  # pressing but off centre, not yet touching: wait this high
    # ... and unseen there this long, climb (a failed attempt): it re-centred on its dead
    # reckoning for 900 s, the disc out of the camera's small view at the bottom and the
    # estimate's bias walking the drone off it (the fast simulator with the bias, session 14)
    hover_unseen_s: float = 3.0
    contact_m: float = 0.035  # below bottom + this the pad may be touching the disc
    max_attempts: int = 5
    speed_m_s: float = 1.0
    drift: drift.DriftConfig = drift.DriftConfig()  # the apparent place's filter
    press_reach_m: float = 0.06  # press only with offset + press_sigmas x uncertainty within this
    press_sigmas: float = 1.0
    press_lead_s: float = 0.5  # about how long the pad takes from the hover to the disc's top
    reacquire_s: float = 3.0  # back at the top without the object: look this long before failing
    unseen_give_up_s: float = 10.0  # a failed attempt with the object unseen this long: give up
    # lost from view this high and this well centred, twice: no disc (a lid of the wrong size the
    # detector takes for one from 3 m, rejects from nearer); a disc centred under the camera stays
    # in view (recall 0.95 a frame, and ~18 frames unseen make a loss)
    lost_centred_m: float = 0.15
    lost_high_m: float = 2.0
    centred_losses_give_up: int = 2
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
    seen_xy: drift.Drift | None = None  # the object's apparent place and velocity (None: object_xy)
    seen_s: float | None = None  # when the object was last seen (None: not stepped yet)
    why: str = ""  # what ended the last failed attempt (for the logs and the report)
    lost_centred: bool = False  # this attempt lost the object centred and high (see PickConfig)
    centred_losses: int = 0  # failed attempts that did


class Frame(msgspec.Struct, frozen=True):
    now: float
    pos: Xyz
    vel: Xyz
    seen: bool
    object_xy: Xy | None
    gripper_picked: bool
    fix_s: float | None = None  # the capture instant of the fix (None: taken at ``now``)


def start(object_xy: Xy, pos: Xyz, cfg: PickConfig = PickConfig(),
          fix_s: float | None = None) -> PickState:
    z = min(cfg.top_alt_m, max(pos[2], cfg.bottom_alt_m))
    return PickState("track", cfg.c_reset, z, object_xy, (object_xy[0], object_xy[1], z),
                     seen_xy=drift.begin(object_xy, cfg.drift, fix_s))


def aim(s: PickState, now: float, cfg: PickConfig = PickConfig()) -> tuple[Xy, Xy, float]:
    """Where the object seems to be at ``now``, its apparent velocity (the feed-forward) and the
    place's uncertainty per axis."""
    if s.seen_xy is None:
        return s.object_xy, (0.0, 0.0), 0.0
    return drift.at(s.seen_xy, now, cfg.drift)


def cone_radius(z_m: float, top: float, bottom: float, cfg: PickConfig) -> float:
    span = cfg.top_alt_m - cfg.bottom_alt_m
    f = min(1.0, max(0.0, (z_m - cfg.bottom_alt_m) / span))
    return bottom + (top - bottom) * f


def in_cone(pos: Xyz, vel: Xyz, obj: Xy, cfg: PickConfig, obj_v: Xy = (0.0, 0.0)) -> bool:
    """Inside the cone: near the object and slow relative to it (it seems to drift)."""
    err = ((pos[0] - obj[0]) ** 2 + (pos[1] - obj[1]) ** 2) ** 0.5
    speed = ((vel[0] - obj_v[0]) ** 2 + (vel[1] - obj_v[1]) ** 2) ** 0.5
    return (err <= cone_radius(pos[2], cfg.pos_radius_top_m, cfg.pos_radius_bottom_m, cfg)
            and speed <= cone_radius(pos[2], cfg.vel_radius_top_m_s, cfg.vel_radius_bottom_m_s, cfg))


def _goto(x: float, y: float, z: float, cfg: PickConfig, v: Xy = (0.0, 0.0)) -> GotoEnu:
    return GotoEnu(x, y, z, cfg.speed_m_s, v[0], v[1])


def _over(s: PickState, f: Frame, z: float, cfg: PickConfig) -> GotoEnu:
    """Over the object where it seems to be now, moving with it."""
    (x, y), v, _sd = aim(s, f.now, cfg)
    return _goto(x, y, z, cfg, v)


def _inside(s: PickState, f: Frame, cfg: PickConfig) -> bool:
    xy, v, _sd = aim(s, f.now, cfg)
    return in_cone(f.pos, f.vel, xy, cfg, v)


def step(s: PickState, f: Frame, cfg: PickConfig = PickConfig()) -> tuple[PickState, GotoEnu]:
    if s.phase in ("picked", "failed"):
        return s, _goto(f.pos[0], f.pos[1], f.pos[2], cfg)
    c = 0.95 * s.confidence + (0.05 if f.seen else 0.0)
    s = msgspec.structs.replace(s, confidence=c, seen_s=f.now if f.seen or s.seen_s is None
                                else s.seen_s)
    if f.seen and f.object_xy is not None:
        s = _fold(s, f.object_xy, f.now if f.fix_s is None else f.fix_s, cfg)
    if s.phase == "press":
        return _press(s, f, cfg)
    if c < cfg.threshold and s.phase == "track":
        off = _offset(s, f, cfg)
        s = msgspec.structs.replace(s, phase="fallback", target_z_m=s.good[2],
                                    why=f"lost from view at {f.pos[2]:.2f} m, {off:.2f} m off",
                                    lost_centred=s.lost_centred or (
                                        off <= cfg.lost_centred_m and f.pos[2] >= cfg.lost_high_m))
    if s.phase == "fallback":
        return _fallback(s, f, cfg)
    if s.phase == "retreat":
        return _retreat(s, f, cfg)
    return _track(s, f, cfg)


def _fold(s: PickState, fix: Xy, fix_s: float, cfg: PickConfig) -> PickState:
    """One more fix into the object's apparent place; a far fix is a new sighting."""
    d = s.seen_xy or drift.begin(s.object_xy, cfg.drift)
    here, _v, _sd = drift.at(d, fix_s, cfg.drift)
    if ((fix[0] - here[0]) ** 2 + (fix[1] - here[1]) ** 2) ** 0.5 > cfg.fix_jump_m:
        d = drift.begin(fix, cfg.drift, fix_s)
    else:
        d = drift.fold(d, fix, fix_s, cfg.drift)
    return msgspec.structs.replace(s, seen_xy=d, object_xy=d.xy)


def _offset(s: PickState, f: Frame, cfg: PickConfig) -> float:
    (x, y), _v, _sd = aim(s, f.now, cfg)
    return ((f.pos[0] - x) ** 2 + (f.pos[1] - y) ** 2) ** 0.5


def _press_ready(s: PickState, f: Frame, cfg: PickConfig) -> bool:
    """Will the pad, as far as the drone knows, come down within what the magnet catches: the
    offset now and where the relative velocity takes it by the touch, plus the uncertainty."""
    (x, y), v, sd = aim(s, f.now, cfg)
    ex, ey = f.pos[0] - x, f.pos[1] - y
    lx, ly = ex + (f.vel[0] - v[0]) * cfg.press_lead_s, ey + (f.vel[1] - v[1]) * cfg.press_lead_s
    worst = max((ex * ex + ey * ey) ** 0.5, (lx * lx + ly * ly) ** 0.5)
    return worst + cfg.press_sigmas * sd <= cfg.press_reach_m


def _reached(s: PickState, f: Frame, cfg: PickConfig) -> bool:
    return abs(f.pos[2] - s.target_z_m) <= max(cfg.reach_tol_m, cfg.reach_frac * s.target_z_m)


def _track(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    (ox, oy), _v, _sd = aim(s, f.now, cfg)
    if _inside(s, f, cfg):
        s = msgspec.structs.replace(s, good=(ox, oy, max(f.pos[2], s.target_z_m)))
        if _reached(s, f, cfg):
            k = cfg.step_low if s.target_z_m < cfg.low_alt_m else cfg.step_high
            z, low = s.target_z_m * k, cfg.bottom_alt_m + cfg.hover_above_m
            if z > low or s.target_z_m > low:  # the last step stops clear of the disc's top
                s = msgspec.structs.replace(s, target_z_m=max(z, low))
            elif _press_ready(s, f, cfg):  # else hold there and centre first
                s = msgspec.structs.replace(s, phase="press", since_s=f.now, pressed=False,
                                            target_z_m=cfg.bottom_alt_m - cfg.press_m)
    return s, _over(s, f, s.target_z_m, cfg)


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
    unseen_s = f.now - (f.now if s.seen_s is None else s.seen_s)
    centred = s.centred_losses + int(s.lost_centred and restart_z is None)
    if attempts >= cfg.max_attempts or unseen_s >= cfg.unseen_give_up_s \
            or centred >= cfg.centred_losses_give_up:
        # the object gone from view this long is not there (or another drone took it), or it
        # vanishes whenever the drone comes down over it: more attempts would hover over nothing
        return (msgspec.structs.replace(s, phase="failed", attempts=attempts, centred_losses=centred),
                _goto(f.pos[0], f.pos[1], cfg.top_alt_m, cfg))
    s = msgspec.structs.replace(s, phase="track", attempts=attempts, confidence=cfg.c_reset,
                                target_z_m=z, good=(gx, gy, z), lost_centred=False,
                                centred_losses=centred)
    return s, _goto(gx, gy, z, cfg)


def _retreat_z(cfg: PickConfig) -> float:
    return min(cfg.top_alt_m, cfg.bottom_alt_m + cfg.retreat_m)


def _press(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    (ox, oy), _v, _sd = aim(s, f.now, cfg)
    if f.gripper_picked:
        if not s.pressed:
            s = msgspec.structs.replace(s, pressed=True, since_s=f.now)
        elif f.now - s.since_s >= cfg.confirm_s - 1e-9:
            return msgspec.structs.replace(s, phase="picked"), _goto(f.pos[0], f.pos[1], f.pos[2], cfg)
        return s, _over(s, f, s.target_z_m, cfg)
    if s.pressed:  # the button let go: start timing the press again
        s = msgspec.structs.replace(s, pressed=False, since_s=f.now)
    above = f.pos[2] - cfg.bottom_alt_m
    if above > cfg.contact_m and not (_inside(s, f, cfg) and _press_ready(s, f, cfg)):
        # blown off centre before the pad touched: hover just above the disc, re-centre, and
        # only then come down (the press timer starts again); unseen too long, climb and look
        if s.seen_s is not None and f.now - s.seen_s >= cfg.hover_unseen_s:
            z = _retreat_z(cfg)
            s = msgspec.structs.replace(s, phase="retreat", target_z_m=z, good=(ox, oy, z),
                                        why=f"lost from view {f.pos[2]:.2f} m up, off centre")
            return s, _over(s, f, s.target_z_m, cfg)
        s = msgspec.structs.replace(s, since_s=f.now)
        return s, _over(s, f, cfg.bottom_alt_m + cfg.hover_above_m, cfg)
    if f.now - s.since_s > cfg.press_timeout_s:
        z = _retreat_z(cfg)
        s = msgspec.structs.replace(s, phase="retreat", target_z_m=z, good=(ox, oy, z),
                                    why=f"press held nothing at {f.pos[2]:.2f} m, "
                                        f"{_offset(s, f, cfg):.2f} m off")
        return s, _over(s, f, s.target_z_m, cfg)
    return s, _over(s, f, s.target_z_m, cfg)


def _retreat(s: PickState, f: Frame, cfg: PickConfig) -> tuple[PickState, GotoEnu]:
    """The press found nothing to hold: climb clear of the disc (``retreat_m``), a failed
    attempt, and descend again from there."""
    z = _retreat_z(cfg)
    if f.pos[2] >= z - cfg.reach_tol_m:
        return _failed_attempt(s, f, cfg, restart_z=z)
    gx, gy, _ = s.good
    return s, _goto(gx, gy, z, cfg)
