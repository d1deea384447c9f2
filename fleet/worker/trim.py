"""Leaning into the wind: an integral trim on the worker's position set-points.

A steady wind leaves a multirotor hovering off its set-point, downwind by an amount that grows
with the wind (the simulated vehicle's velocity loop has no integrator; a real PX4's takes
seconds to wind up and is what a tuned one relies on).  The descending cone needs a few
centimetres, so the worker trims its own set-points: while the drone holds or tracks a point
(target within ``near_m`` and slow), the position error is integrated into an offset added to
the set-point, ``offset += ki_per_s * error * dt``, bounded to ``max_m``, and the error itself
scaled by ``kp`` is added too (a stiffer hold against gusts than PX4's own position gain).  In transit nothing is
integrated (the error there is the carrot's lead, not wind); the offset is kept, since the wind
blows the same everywhere on a small field.  Pure: the caller hands in ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class WindTrim:
    ki_per_s: float = 0.6
    kp: float = 1.0
    max_m: float = 1.5
    near_m: float = 1.0
    slow_m_s: float = 1.0
    e_m: float = 0.0
    n_m: float = 0.0
    updates: int = 0

    def update(self, target: tuple[float, float], pos: tuple[float, float],
               vel: tuple[float, float], dt: float) -> tuple[float, float]:
        """The offset to add to this set-point (ENU metres), after integrating this step."""
        err_e, err_n = target[0] - pos[0], target[1] - pos[1]
        near = math.hypot(err_e, err_n) <= self.near_m and math.hypot(*vel) <= self.slow_m_s
        if near and dt > 0.0:
            dt = min(dt, 0.25)  # a stalled loop must not make one huge step
            e = self.e_m + self.ki_per_s * err_e * dt
            n = self.n_m + self.ki_per_s * err_n * dt
            size = math.hypot(e, n)
            if size > self.max_m:
                e, n = e * self.max_m / size, n * self.max_m / size
            self.e_m, self.n_m = e, n
            self.updates += 1
        if near:
            return self.e_m + self.kp * err_e, self.n_m + self.kp * err_n
        return self.e_m, self.n_m
