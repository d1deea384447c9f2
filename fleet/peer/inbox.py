"""The bounded inbox between zenoh callbacks and a process's owner thread (STYLE.md point 3).

Callbacks only ``offer`` (never blocking: a full inbox counts a drop); the owner thread is the
only one that waits on it and the only one that calls zenoh.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class Item:
    tag: str
    key: str
    payload: Any
    t_mono: float


class Inbox:
    def __init__(self, maxsize: int = 65536) -> None:
        self._q: queue.Queue[Item | None] = queue.Queue(maxsize)
        self.received = 0
        self.dropped = 0

    def offer(self, tag: str, key: str, payload: Any) -> bool:
        """Enqueue without waiting; False (and one more drop) when full."""
        try:
            self._q.put_nowait(Item(tag, key, payload, time.monotonic()))
        except queue.Full:
            self.dropped += 1
            return False
        self.received += 1
        return True

    def offer_stop(self) -> None:
        try:
            self._q.put_nowait(None)
        except queue.Full:
            pass  # the owner checks its stop flag on every wake-up anyway

    def wait_get(self, timeout_s: float) -> Item | None:
        """The next item, or None on timeout or stop marker."""
        try:
            return self._q.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None

    def statistics(self) -> dict[str, int]:
        return {"received": self.received, "dropped": self.dropped, "queued": self._q.qsize()}
