"""The fleet's own count of delivered discs, as one worker sees it (``fleet worker --discs-known``).

Every drone's telemetry carries the discs its workers reported delivered (its daemon adds up the
workers it has had, so a restarted worker does not reset it); the daemon's fleet view passes
the numbers on (``MemberView.delivered``).  :class:`Tally` keeps the largest number heard per
drone (a drone lost after delivering keeps its count; a restarted daemon that counts from zero
again cannot lower it) and this worker's own count, never the simulator's.  When the operator
said how many discs to expect, ``done`` tells the mission FSM that the work is over.  Pure.
"""

from __future__ import annotations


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
