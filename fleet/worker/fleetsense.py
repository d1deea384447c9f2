"""What the worker learns from its daemon's fleet view about the other drones' work.

* :class:`Tally` (``fleet worker --discs-known``): the fleet's own count of delivered discs.
  Every drone's telemetry carries the discs its workers reported delivered (its daemon adds up
  the workers it had, so a restart does not reset it); the view passes them on
  (``MemberView.delivered``).  The largest number heard per drone is kept (a drone lost after
  delivering keeps its count; a restarted daemon counting from zero cannot lower it), this
  worker's own count included, never the simulator's.  When the operator said how many discs
  to expect, ``done`` tells the mission FSM that the work is over.
* :class:`Taken`: discs another drone is picking right now are not this drone's.  Work sharing
  gives each lane one owner, but a drone picking a disc may hand over the lanes around it
  meanwhile, and the new owner, flying them, sees the same disc: two drones came down on one
  disc (10 cm apart, in a 3-drone run).  Another drone in ``PICKING`` within ``radius_m`` of a
  disc takes it; when both are picking it, the lower uav id keeps it.  Positions are converted
  to the field frame once per view.
"""

from __future__ import annotations

import math

import pymap3d

from fleet.wire import messages as m

RADIUS_M = 2.0


class Tally:
    def __init__(self, me: int, expected: int = 0) -> None:
        self.me, self.expected = me, expected
        self.per_uav: dict[int, int] = {}

    def update(self, view, own_delivered: int) -> int:
        """Fold in a fleet view (or None) and this worker's own count; the fleet's total."""
        for mv in (view.members if view is not None else ()):
            if mv.delivered > self.per_uav.get(mv.uav, 0):
                self.per_uav[mv.uav] = mv.delivered
        if own_delivered > self.per_uav.get(self.me, 0):
            self.per_uav[self.me] = own_delivered
        return self.total

    @property
    def total(self) -> int:
        return sum(self.per_uav.values())

    @property
    def done(self) -> bool:
        return self.expected > 0 and self.total >= self.expected


class Taken:
    def __init__(self, me: int, client, origin_lat_deg: float, origin_lon_deg: float,
                 radius_m: float = RADIUS_M) -> None:
        self.me, self.client, self.radius_m = me, client, radius_m
        self.origin = (origin_lat_deg, origin_lon_deg)
        self._view = None
        self._pickers: list[tuple[int, float, float]] = []
        self.refused = 0

    def _update(self) -> None:
        view = self.client.latest_view()
        if view is self._view:
            return
        self._view = view
        self._pickers = []
        for mv in (view.members if view is not None else ()):
            if mv.uav == self.me or mv.state != m.MissionState.PICKING or mv.lat_deg is None:
                continue
            e, n, _u = pymap3d.geodetic2enu(mv.lat_deg, mv.lon_deg, 0.0, *self.origin, 0.0)
            self._pickers.append((mv.uav, float(e), float(n)))

    def by_other(self, e_m: float, n_m: float, picking: bool) -> bool:
        """Is a disc at (e, n) being picked by another drone (that keeps it)?"""
        self._update()
        for uav, pe, pn in self._pickers:
            if math.hypot(pe - e_m, pn - n_m) <= self.radius_m and (not picking or uav < self.me):
                self.refused += 1
                return True
        return False
