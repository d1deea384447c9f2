"""Discs another drone is picking right now are not this drone's to pick.

Work sharing gives each lane one owner, but a drone that is picking a disc may hand over the
lanes around it meanwhile (it is busy), and the new owner, flying them, sees the same disc: two
drones came down on one disc (10 cm apart, measured in a 3-drone run).  :class:`Taken` reads
the daemon's fleet view (every drone's compact state: its mission state and position) and says
whether another drone in ``PICKING`` is within ``radius_m`` of a disc.  When both are picking
it, the lower uav id keeps it.  Positions are converted to the field frame once per view.
"""

from __future__ import annotations

import math

import pymap3d

from fleet import messages as m

RADIUS_M = 2.0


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
