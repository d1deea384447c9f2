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
  disc takes it; when both are picking it, the one lower by more than ``LOWER_M`` (further
  into its descent) keeps it, else the lower uav id.  Positions are converted to the field
  frame once per view.
"""

from __future__ import annotations

import math

import pymap3d

from fleet.wire import messages as m

# Two drones' estimates of one place differ by their two biases (each up to 2 m, p95: the
# full stack's est_err_m): at 2.0 m, a drone saw the disc another had been picking for 6 s
# 2.1 m from that drone, came down onto it as the lower id and made the other give up at
# 0.5 m, and the two were 0.075 m apart (bench/mission_sim.py, seed 3, session 13)
RADIUS_M = 3.0
LOWER_M = 1.0  # a picker this much lower (AMSL, both GPS-biased) is further into its descent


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
        self._pickers: list[tuple[int, float, float, float | None]] = []  # uav, e, n, AMSL
        self.refused = 0
        self.kept_by: tuple[int, str] | None = None  # the last refusal: (uav, why)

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
            self._pickers.append((mv.uav, float(e), float(n), mv.alt_m))

    def by_other(self, e_m: float, n_m: float, picking: bool, alt_m: float | None = None) -> bool:
        """Is a disc at (e, n) being picked by another drone (that keeps it)?  ``picking``: I am
        picking it too, at ``alt_m`` (AMSL, as the view's; None: unknown).  Then the drone lower
        by more than ``LOWER_M`` keeps it, else the lower uav id: the one that gives up climbs
        away from the one going on down, not into it."""
        self._update()
        for uav, pe, pn, p_alt in self._pickers:
            if math.hypot(pe - e_m, pn - n_m) > self.radius_m:
                continue
            if picking and alt_m is not None and p_alt is not None and abs(p_alt - alt_m) > LOWER_M:
                theirs, why = p_alt < alt_m, f"{alt_m - p_alt:.1f} m lower"
            elif picking:
                theirs, why = uav < self.me, "the lower id"
            else:
                theirs, why = True, "picking it"
            if theirs:
                self.refused += 1
                self.kept_by = (uav, why)
                return True
        return False
