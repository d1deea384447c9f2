"""The bounded inbox between zenoh callbacks and a process's owner thread (STYLE.md point 3).

Callbacks only ``offer`` (never blocking: a full inbox counts a drop); the owner thread is the
only one that waits on it and the only one that calls zenoh.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from typing import Any, NamedTuple


class Item(NamedTuple):
    """One inbox entry: the callback's tag, the sample's key and payload, and when it came."""

    tag: str
    key: str
    payload: Any
    t_mono: float


class Inbox:
    """``queue.SimpleQueue`` (C, about half the wake-up latency of ``queue.Queue``) with the
    bound kept here: an offer that finds ``maxsize`` items waiting is dropped and counted."""

    def __init__(self, maxsize: int = 4096, max_bytes: int = 4 << 20) -> None:
        self._q: queue.SimpleQueue[Item | None] = queue.SimpleQueue()
        self.maxsize = maxsize
        self.max_bytes = max_bytes  # payload bytes waiting: what a flood can make us hold
        self.received = 0
        self.dropped = 0
        self._bytes = 0
        self._lock = threading.Lock()
        self._lazy: deque[Item] = deque()  # offered without a wake-up; see offer_lazy

    def _admit(self, size: int) -> bool:
        with self._lock:
            if (self._q.qsize() + len(self._lazy) >= self.maxsize
                    or self._bytes + size > self.max_bytes):
                self.dropped += 1
                return False
            self._bytes += size
            self.received += 1
            return True

    def offer(self, tag: str, key: str, payload: Any) -> bool:
        """Enqueue without waiting; False (and one more drop) when full."""
        if not self._admit(_size(key, payload)):
            return False
        self._q.put_nowait(Item(tag, key, payload, time.monotonic()))
        return True

    def offer_lazy(self, tag: str, key: str, payload: Any) -> bool:
        """As :meth:`offer`, but without waking the owner: the item waits for the owner's next
        :meth:`take_lazy` (its periodic tick).  For streams whose latency does not matter (the
        peers' 2 Hz telemetry): one owner wake-up fewer per sample, which is what a daemon of a
        big fleet pays most for.  Same bounds as :meth:`offer`."""
        if not self._admit(_size(key, payload)):
            return False
        self._lazy.append(Item(tag, key, payload, time.monotonic()))
        return True

    def take_lazy(self) -> list[Item]:
        """The lazily offered items, oldest first (owner only)."""
        out = []
        while self._lazy:
            out.append(self._lazy.popleft())
        if out:
            with self._lock:
                self._bytes -= sum(_size(i.key, i.payload) for i in out)
        return out

    def offer_stop(self) -> None:
        self._q.put_nowait(None)

    def wait_get(self, timeout_s: float) -> Item | None:
        """The next item, or None on timeout or stop marker."""
        try:
            item = self._q.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None
        if item is not None:
            with self._lock:
                self._bytes -= _size(item.key, item.payload)
        return item

    def statistics(self) -> dict[str, int]:
        return {"received": self.received, "dropped": self.dropped,
                "queued": self._q.qsize() + len(self._lazy)}


def _size(key: str, payload: Any) -> int:
    return len(key) + (len(payload) if isinstance(payload, bytes) else 0)
