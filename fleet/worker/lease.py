"""The worker's view of its drop-zone lease, from the daemon's ``LeaseUpdate`` messages.

The daemon gathers the votes and renews on its own; the worker only asks, releases, and fences
itself: it counts the lease as held only while ``now`` (this host's CLOCK_MONOTONIC, which it
shares with the daemon) is ``fence_lead_s`` before the deadline of the last holding update,
whatever happens to the daemon.  A ``must_exit``, an update that is not holding, or the
daemon's loss end the lease at once.  Pure: updates and ``now`` in, a
:class:`fleet.mission.commands.LeaseStatus` out.
"""

from __future__ import annotations

from fleet.wire import messages as m
from fleet.mission.commands import LeaseStatus

FENCE_LEAD_S = 0.25


class LeaseTracker:
    def __init__(self, fence_lead_s: float = FENCE_LEAD_S) -> None:
        self.fence_lead_s = fence_lead_s
        self.deadline_mono_s: float | None = None
        self.epoch: int | None = None
        self.phase = "idle"
        self.ends: list[str] = []  # why each held lease ended (for events), taken by the shell

    def feed(self, updates: list[tuple[float, m.LeaseUpdate]]) -> None:
        for t_rx, u in updates:
            self.phase = u.phase
            if u.holding and u.event != "must_exit":
                bound = t_rx + u.remaining_s
                d = min(u.deadline_mono_s, bound) if u.deadline_mono_s > 0 else bound
                if self.deadline_mono_s is not None and u.epoch == self.epoch:
                    self.deadline_mono_s = max(self.deadline_mono_s, d)
                else:
                    self.deadline_mono_s, self.epoch = d, u.epoch
            elif self.deadline_mono_s is not None:
                self._end(u.reason or u.event)

    def daemon_lost(self) -> None:
        self.phase = "idle"
        if self.deadline_mono_s is not None:
            self._end("daemon lost")

    def _end(self, why: str) -> None:
        self.deadline_mono_s, self.epoch = None, None
        self.ends.append(why)

    def status(self, now_mono_s: float) -> LeaseStatus:
        if self.deadline_mono_s is not None:
            left = self.deadline_mono_s - self.fence_lead_s - now_mono_s
            if left > 0:
                return LeaseStatus("granted", left)
            self._end("deadline")
        if self.phase in ("want", "hold"):
            return LeaseStatus("pending", 0.0)
        return LeaseStatus("none", 0.0)
