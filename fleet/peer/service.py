"""What a part of the daemon with zenoh declarations of its own offers the daemon (the zone
lease, the work relay): started with the daemon, fed the inbox items of its tags, ticked by the
owner loop, asked for its status, views and bad-input counts, told of the worker's loss."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Any, Protocol

from fleet.wire import messages as m
from fleet.mavlink.state import CompactState
from fleet.peer.inbox import Item

if TYPE_CHECKING:
    from fleet.peer.daemon import Daemon


class Service(Protocol):
    """A part of the daemon with its own zenoh declarations (for example the zone lease)."""

    tags: frozenset[str]

    def start(self, daemon: "Daemon") -> None: ...

    def handle(self, item: Item, now: float) -> None: ...

    def tick(self, now: float) -> None: ...

    def status(self) -> dict[str, Any]: ...

    def observe_state(self, s: CompactState) -> None: ...

    def worker_lost(self) -> None: ...

    def zone_views(self, now: float) -> list[m.ZoneView]: ...

    def bad_input(self) -> Counter[str]: ...

    def close(self) -> None: ...
