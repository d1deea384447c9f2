"""The fast simulator's drop-zone lease: an in-process first-come-first-served mutex with expiry.

It stands in for the fleet's real lease (majority votes through the peer daemons, in
``fleet.consensus``) and speaks the same vocabulary to the mission FSM: ``RequestLease``,
``RenewLease`` and ``ReleaseLease`` in, a :class:`LeaseStatus` with the seconds left out.
A holder that neither renews nor releases loses the lease at expiry (a crashed drone).
"""

from __future__ import annotations

from collections import deque

from fleet.mission.commands import LeaseStatus


class FcfsMutex:
    def __init__(self, duration_s: float = 30.0) -> None:
        self.duration_s = duration_s
        self.holder: int | None = None
        self.expires_s = 0.0
        self.queue: deque[int] = deque()
        self.grants = 0

    def _expire(self, now: float) -> None:
        if self.holder is not None and now >= self.expires_s:
            self.holder = None
        if self.holder is None and self.queue:
            self.holder = self.queue.popleft()
            self.expires_s = now + self.duration_s
            self.grants += 1

    def request(self, uav: int, now: float) -> None:
        if uav != self.holder and uav not in self.queue:
            self.queue.append(uav)
        self._expire(now)

    def renew(self, uav: int, now: float) -> None:
        self._expire(now)
        if uav == self.holder:
            self.expires_s = now + self.duration_s

    def release(self, uav: int, now: float) -> None:
        if uav == self.holder:
            self.holder = None
        elif uav in self.queue:
            self.queue.remove(uav)
        self._expire(now)

    def status(self, uav: int, now: float) -> LeaseStatus:
        self._expire(now)
        if uav == self.holder:
            return LeaseStatus("granted", self.expires_s - now)
        if uav in self.queue:
            return LeaseStatus("pending", 0.0)
        return LeaseStatus("none", 0.0)
