"""The latest verified compact state of every other drone.

The compact state is a "latest value wins" stream (STYLE.md point 3): a daemon needs each
neighbour's newest state, never a backlog of old ones.  So its samples skip the inbox:
:meth:`LatestStates.offer` checks the signature and decodes the frame and keeps the result in a
slot per drone.  It runs in the subscriber's callback as each frame comes (pure work of a few
microseconds, no zenoh call, no wait), or, in a big fleet, on the owner thread as it drains
zenoh's FIFO (:func:`fleet.peer.offers.queued`).  Verifying before keeping is what makes the
slot safe: a forged or replayed frame is counted and dropped before it could displace a genuine
one.  The owner takes the fresh slots with :meth:`LatestStates.take_nowait` before it handles
anything else, so the fleet view and the zone services see states in the order they came
relative to the inbox's other items.  Bad frames are counted under ``state/<kind>`` as the
inbox path counts them (:class:`fleet.peer.intake.Intake`, own instance, behind a lock: zenoh
may call back from several threads).
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from typing import Callable, Mapping

from fleet.errors import DecodeError
from fleet.keys import Keys, parse_uav
from fleet.mavlink.state import CompactState, StateDecoder
from fleet.peer.intake import Intake


class LatestStates:
    def __init__(self, keys: Keys, roster: list[int], signing_key: bytes | Mapping[int, bytes],
                 logger: logging.Logger, me: int, wall: Callable[[], float],
                 mono: Callable[[], float], max_ahead_s: float = 0.5) -> None:
        self.me = me
        self._keys, self._roster = keys, frozenset(roster)
        self._intake = Intake(keys, roster, signing_key, logger, me=me, max_ahead_s=max_ahead_s)
        self._decoder = StateDecoder(signing_key, max_ahead_s)
        self._uav_of: dict[str, int] = {}
        self._wall, self._mono = wall, mono
        self._lock = threading.Lock()
        self._fresh: dict[int, tuple[CompactState, float]] = {}
        self.received = 0  # frames that passed intake (not counting drops)

    def offer(self, key: str, payload: bytes) -> None:
        """Verify, decode, keep as the sender's latest; never blocks beyond this short lock.
        From the zenoh callback, or from the owner as it drains the FIFO."""
        with self._lock:
            t_mono = self._mono()
            uav = self._uav_of.get(key)
            if uav is None:  # first frame on this key, or a bad key: Intake counts those
                uav = self._learn(key, payload)
                if uav is None:
                    return
            try:
                s = self._decoder.decode(payload, uav, self._wall())
            except DecodeError as exc:
                self._intake.drop("state", exc.kind, str(uav), exc.detail)
                return
            self._fresh[uav] = (s, t_mono)
            self.received += 1
            self.stored(payload, s, t_mono)

    def _learn(self, key: str, payload: bytes) -> int | None:
        parts = self._keys.parse(key)
        uav = parse_uav(parts[1]) if len(parts) == 3 and parts[0] == "uav" else None
        if uav is not None and uav in self._roster and uav != self.me and parts[2] == "state":
            self._uav_of[key] = uav  # the roster bounds this map
            return uav
        self._intake.accept(key, payload, self._wall())  # counts why (bad key, spoofed, ...)
        return None

    def stored(self, frame: bytes, s: CompactState, t_mono: float) -> None:
        """Called under the lock once a state is kept (the benchmark's probe point)."""

    def take_nowait(self) -> list[tuple[CompactState, float]]:
        """The states stored since the last call, one per drone, with their arrival times."""
        if not self._fresh:
            return []
        with self._lock:
            fresh, self._fresh = self._fresh, {}
        return list(fresh.values())

    def counts(self) -> Counter[str]:
        with self._lock:
            return Counter(self._intake.counts)
