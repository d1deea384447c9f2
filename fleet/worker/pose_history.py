"""The worker's short memory of where it was: the pose at a camera frame's capture instant.

A frame arrives about 0.2 s after it was exposed; localising it with the pose of its arrival
would put every disc off by the distance flown meanwhile.  The owner thread adds each new
telemetry pose (field frame, height as the worker uses it, PX4's roll and pitch, ENU yaw) with
the monotonic instant it arrived; the vision thread asks :meth:`PoseHistory.at` for the pose
at a capture instant, interpolated between the two around it.  Thread-safe (one lock, short
critical sections); the arithmetic is pure.
"""

from __future__ import annotations

import bisect
import math
import threading
from typing import NamedTuple


class Pose(NamedTuple):
    e_m: float
    n_m: float
    u_m: float  # height above the ground
    roll_rad: float  # PX4's (NED): right side down positive
    pitch_rad: float  # PX4's (NED): nose up positive
    yaw_rad: float  # ENU


def lerp(a: Pose, b: Pose, k: float) -> Pose:
    dyaw = math.remainder(b.yaw_rad - a.yaw_rad, math.tau)
    return Pose(*(x + (y - x) * k for x, y in zip(a[:5], b[:5])), a.yaw_rad + dyaw * k)


class PoseHistory:
    """Poses of the last ``span_s`` seconds; :meth:`at` extrapolates at most ``ahead_s``."""

    def __init__(self, span_s: float = 3.0, ahead_s: float = 0.1) -> None:
        self.span_s, self.ahead_s = span_s, ahead_s
        self._t: list[float] = []
        self._p: list[Pose] = []
        self._lock = threading.Lock()

    def add(self, stamp_s: float, pose: Pose) -> None:
        with self._lock:
            if self._t and stamp_s <= self._t[-1]:
                return  # the same telemetry sample again
            self._t.append(stamp_s)
            self._p.append(pose)
            cut = bisect.bisect_left(self._t, stamp_s - self.span_s)
            if cut > 64:  # trim in batches: fewer list moves
                del self._t[:cut], self._p[:cut]

    def at(self, t: float) -> Pose | None:
        """The pose at ``t``; None before the history or more than ``ahead_s`` after it."""
        with self._lock:
            ts, ps = self._t, self._p
            if not ts or t < ts[0] or t < ts[-1] - self.span_s or t > ts[-1] + self.ahead_s:
                return None
            i = bisect.bisect_right(ts, t)
            if i >= len(ts):
                return ps[-1]
            if i == 0:
                return ps[0]
            t0, t1 = ts[i - 1], ts[i]
            return lerp(ps[i - 1], ps[i], (t - t0) / (t1 - t0))


def camera_position(pose: Pose, above_pad_m: float) -> tuple[float, float, float]:
    """Where the body-fixed downward camera's axis comes from, for localisation: the lens
    ``above_pad_m`` over the pad, moved by the lean (the axis meets the ground ``h tan(pitch)``
    ahead and ``h tan(roll)`` left of the point below), as an untilted camera (pure)."""
    h = pose.u_m + above_pad_m
    fwd, right = h * math.tan(pose.pitch_rad), -h * math.tan(pose.roll_rad)
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)  # body forward is yaw from east
    return pose.e_m + fwd * c + right * s, pose.n_m + fwd * s - right * c, h
