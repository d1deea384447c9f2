"""Time sources and the hybrid logical clock.

Pure cores never read a clock: they are handed ``now``.  Process shells use :class:`SystemClock`;
tests use :class:`FakeClock`.  ``monotonic()`` is for timeouts and leases, ``wall()`` only for
stamps that people read.  :class:`HybridClock` orders events across drones whose wall clocks
disagree (Kulkarni et al., 2014): a timestamp is ``(physical_ms, logical)``, never goes backwards,
and is pushed past every timestamp received.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def wall(self) -> float: ...


class SystemClock:
    """The machine's clocks; ``wall_offset_s`` skews the wall clock (fault tests use it to give
    drones disagreeing clocks; leases never depend on it)."""

    def __init__(self, wall_offset_s: float = 0.0) -> None:
        self.wall_offset_s = wall_offset_s

    def monotonic(self) -> float:
        return time.monotonic()

    def wall(self) -> float:
        return time.time() + self.wall_offset_s


class SteppedClock(SystemClock):
    """A :class:`SystemClock` whose wall offset is read from a file (seconds, one number), so a
    fault campaign can *step* a running daemon's wall clock, as an NTP step would; re-read at
    most every ``every_s`` of monotonic time.  A missing or unreadable file keeps the last
    offset."""

    def __init__(self, path: str, wall_offset_s: float = 0.0, every_s: float = 0.1) -> None:
        super().__init__(wall_offset_s)
        self.path, self.every_s = path, every_s
        self._next_read_s = 0.0

    def wall(self) -> float:
        mono = time.monotonic()
        if mono >= self._next_read_s:
            self._next_read_s = mono + self.every_s
            try:
                with open(self.path) as f:
                    self.wall_offset_s = float(f.read().strip() or 0.0)
            except (OSError, ValueError):
                pass
        return time.time() + self.wall_offset_s


@dataclass
class FakeClock:
    """A clock that moves only when told to: ``advance(dt)``; ``offset_s`` skews the wall clock."""

    t: float = 0.0
    offset_s: float = 0.0
    epoch_s: float = 1_700_000_000.0

    def monotonic(self) -> float:
        return self.t

    def wall(self) -> float:
        return self.epoch_s + self.t + self.offset_s

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError(f"FakeClock cannot go back ({dt} s)")
        self.t += dt


@dataclass(frozen=True, order=True)
class Hlc:
    """A hybrid logical clock timestamp; compares as (physical_ms, logical)."""

    physical_ms: int
    logical: int = 0

    def pack(self) -> int:
        """One integer that sorts like the timestamp (16 bits of logical counter)."""
        return (self.physical_ms << 16) | min(self.logical, 0xFFFF)

    @staticmethod
    def unpack(v: int) -> "Hlc":
        return Hlc(v >> 16, v & 0xFFFF)


class HybridClock:
    """A hybrid logical clock fed by a wall time in seconds (pure: the caller passes ``wall_s``)."""

    def __init__(self) -> None:
        self.last = Hlc(0, 0)

    def now(self, wall_s: float) -> Hlc:
        pt = int(wall_s * 1000)
        if pt > self.last.physical_ms:
            self.last = Hlc(pt, 0)
        else:
            self.last = Hlc(self.last.physical_ms, self.last.logical + 1)
        return self.last

    def observe(self, remote: Hlc, wall_s: float) -> Hlc:
        pt = int(wall_s * 1000)
        m = max(pt, self.last.physical_ms, remote.physical_ms)
        if m == self.last.physical_ms == remote.physical_ms:
            logical = max(self.last.logical, remote.logical) + 1
        elif m == self.last.physical_ms:
            logical = self.last.logical + 1
        elif m == remote.physical_ms:
            logical = remote.logical + 1
        else:
            logical = 0
        self.last = Hlc(m, logical)
        return self.last
