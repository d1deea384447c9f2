"""Who a fleet message speaks for, and whether it is fresh: the identity and replay checks of
every family, written once.

:func:`speaker`: the drone a message speaks for (0: the operator; None: a local-interface
message, which speaks for the socket's own worker).  A daemon drops a message whose speaker is
not the drone of the key it came on, and the access control lets each certificate write only
its own keys: together, a drone speaks only for itself.

:class:`Freshness`: per (type, speaker) the last order taken.  The order grows with every
message of a type its sender sends: the hybrid-logical-clock ``stamp`` of the lease's messages,
``(epoch, seq)`` of a drone's work progress, the sender's wall ``stamp_s`` of telemetry, events
and views.  An HLC stamp or an (epoch, seq) not after the last is a ``replay``, and so is a wall
stamp before it (equal passes: it is a clock, not a counter); an HLC stamp more than
``max_ahead_s`` ahead of this drone's wall clock is from the ``future`` (the HLC would adopt
it).  Claims, their replies and adoptions carry no order (the sharing core applies each once by
version), commands and their answers neither (applied once by their id).  Pure, and bounded:
only speakers in ``known`` are remembered.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

from fleet.wire import messages as m
from fleet.wire.work import Claim, ClaimReply, Progress
from fleet.wire.zone import Ask, Clear, Held, Released, Vote, Yielded

_SPEAKER: dict[type, Callable[[Any], int]] = {
    Claim: lambda msg: msg.claimer,
    ClaimReply: lambda msg: msg.victim,
    m.Command: lambda msg: 0,  # ``uav`` names the drone it is for: an operator speaks
}
HLC_ORDERED = frozenset({Ask, Vote, Held, Released, Yielded, Clear})
WALL_ORDERED = frozenset({m.Telemetry, m.Event, m.FleetView})


def speaker(msg: Any) -> int | None:
    """The drone ``msg`` speaks for (its ``uav`` unless the type says otherwise)."""
    get = _SPEAKER.get(type(msg))
    return get(msg) if get is not None else getattr(msg, "uav", None)


class Freshness:
    def __init__(self, known: Iterable[int], max_ahead_s: float = 0.5) -> None:
        self.known = frozenset(known) | {0}
        self.max_ahead_s = max_ahead_s
        self._last: dict[tuple[type, int], Any] = {}

    def check(self, msg: Any, who: int, wall_s: float) -> str | None:
        """None when ``msg`` from ``who`` is fresh (and remembered), else ``"replay"`` or
        ``"future"``."""
        kind = type(msg)
        if kind in HLC_ORDERED:
            if (msg.stamp >> 16) > (wall_s + self.max_ahead_s) * 1000:
                return "future"
            value, equal_ok = msg.stamp, False
        elif kind is Progress:
            value, equal_ok = (msg.epoch, msg.seq), False
        elif kind in WALL_ORDERED:
            value, equal_ok = msg.stamp_s, True
        else:
            return None
        if who not in self.known:
            return None  # not stored: a stranger's ids must not grow this map (the caller
            # counts the stranger)
        last = self._last.get((kind, who))
        if last is not None and (value < last if equal_ok else value <= last):
            return "replay"
        self._last[(kind, who)] = value
        return None
