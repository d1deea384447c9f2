"""Where the disc seems to be, and how fast it seems to move: a constant-velocity Kalman filter.

A disc on the ground does not move, but its place in the drone's estimate frame does: each fix
is ``disc + bias(capture instant)``, and the position estimate's bias wanders (GPS-like, a few
centimetres a second).  The filter keeps that apparent place and its velocity per axis, at the
instant of the newest fix it folded in, with one covariance shared by both axes (both axes get
the same fixes with the same noise).  The velocity is a random walk of spectral density
``q_m2_s3``; a fix has ``r_m`` of noise per axis.  ``at(now)`` propagates the place to ``now``
(at most ``horizon_s`` past the newest fix: an unseen disc is not chased on a guess) and says
the velocity to feed forward (zero past the horizon, so the aim and the feed-forward agree).
Pure: data and instants in, data out.
"""

from __future__ import annotations

import math

import msgspec

Xy = tuple[float, float]


class DriftConfig(msgspec.Struct, frozen=True):
    q_m2_s3: float = 5e-4  # the apparent velocity's random walk (the bias's ~4 cm/s over ~4 s)
    r_m: float = 0.03  # one fix's noise per axis (the lens, the detector, the fast wander)
    p0_m: float = 0.10  # the first fix's uncertainty
    v0_m_s: float = 0.05  # the velocity's uncertainty before any fix says otherwise
    horizon_s: float = 1.0  # propagate at most this far past the newest fix
    v_max_m_s: float = 0.3  # a drifting bias is slower than this; more is noise, clipped


class Drift(msgspec.Struct, frozen=True):
    xy: Xy  # the apparent place at ``t_s``
    v: Xy = (0.0, 0.0)
    t_s: float | None = None  # the capture instant of the newest fix (None: none yet)
    pp: float = 0.01  # covariance: place, place-velocity, velocity (per axis)
    pv: float = 0.0
    vv: float = 0.0025


def begin(xy: Xy, cfg: DriftConfig = DriftConfig(), t_s: float | None = None) -> Drift:
    return Drift(xy, (0.0, 0.0), t_s, cfg.p0_m ** 2, 0.0, cfg.v0_m_s ** 2)


def _predict(d: Drift, dt: float, q: float) -> Drift:
    if dt <= 0.0:
        return d
    xy = (d.xy[0] + d.v[0] * dt, d.xy[1] + d.v[1] * dt)
    pp = d.pp + 2 * dt * d.pv + dt * dt * d.vv + q * dt ** 3 / 3
    pv = d.pv + dt * d.vv + q * dt * dt / 2
    return msgspec.structs.replace(d, xy=xy, pp=pp, pv=pv, vv=d.vv + q * dt)


def fold(d: Drift, fix: Xy, fix_s: float, cfg: DriftConfig = DriftConfig()) -> Drift:
    """The filter after one more fix captured at ``fix_s``.  A fix older than the newest one
    folded in is ignored (a repeated or late frame)."""
    if d.t_s is not None and fix_s <= d.t_s:
        return d
    if d.t_s is None:
        return _update(msgspec.structs.replace(d, t_s=fix_s), fix, cfg)
    return _update(msgspec.structs.replace(_predict(d, fix_s - d.t_s, cfg.q_m2_s3), t_s=fix_s),
                   fix, cfg)


def _update(d: Drift, fix: Xy, cfg: DriftConfig) -> Drift:
    s = d.pp + cfg.r_m ** 2
    kp, kv = d.pp / s, d.pv / s
    ex, ey = fix[0] - d.xy[0], fix[1] - d.xy[1]
    vx, vy = d.v[0] + kv * ex, d.v[1] + kv * ey
    speed = math.hypot(vx, vy)
    if speed > cfg.v_max_m_s:
        vx, vy = vx * cfg.v_max_m_s / speed, vy * cfg.v_max_m_s / speed
    return msgspec.structs.replace(
        d, xy=(d.xy[0] + kp * ex, d.xy[1] + kp * ey), v=(vx, vy),
        pp=(1 - kp) * d.pp, pv=(1 - kp) * d.pv, vv=d.vv - kv * d.pv)


def at(d: Drift, now: float, cfg: DriftConfig = DriftConfig()) -> tuple[Xy, Xy, float]:
    """The apparent place at ``now``, the velocity to feed forward, and the place's standard
    deviation per axis."""
    if d.t_s is None:
        return d.xy, (0.0, 0.0), math.sqrt(d.pp)
    dt = now - d.t_s
    if dt > cfg.horizon_s:
        p = _predict(d, cfg.horizon_s, cfg.q_m2_s3)
        return p.xy, (0.0, 0.0), math.sqrt(_predict(d, dt, cfg.q_m2_s3).pp)
    p = _predict(d, max(0.0, dt), cfg.q_m2_s3)
    return p.xy, d.v, math.sqrt(p.pp)
