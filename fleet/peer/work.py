"""The transport of the work-sharing protocol (:mod:`fleet.mission.claims`) through the daemon.

Keys, checks and congestion control: ``docs/mission.md``, "The work-sharing transport".
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Any

import zenoh

from fleet import log
from fleet.wire import messages as m
from fleet.errors import DecodeError
from fleet.keys import Keys, LocalKeys
from fleet.wire import work as sm
from fleet.wire.checks import speaker
from fleet.peer.inbox import Item
from fleet.peer.intake import Accepted

if TYPE_CHECKING:
    from fleet.peer.daemon import Daemon

_log = log.get("fleet.peer.work")
FAMILY = "work"


class WorkRelay:
    tags = frozenset({"work_local"})

    def __init__(self, uav: int, fleet: str) -> None:
        self.uav = uav
        self.keys = Keys(fleet)
        self.counts: Counter[str] = Counter()  # work.out, work.in: messages relayed each way
        self.d: Daemon | None = None
        self._decls: list[Any] = []
        self._pub: zenoh.Publisher | None = None

    # -- Service ------------------------------------------------------------------------------
    def start(self, d: "Daemon") -> None:
        from fleet.peer.offers import sample_offer

        self.d = d
        assert d.fleet is not None and d.local is not None
        self._pub = d.fleet.declare_publisher(self.keys.uav(self.uav, FAMILY),
                                              congestion_control=zenoh.CongestionControl.DROP)
        self._decls += [self._pub,
                        d.local.declare_subscriber(LocalKeys.WORK_OUT,
                                                   sample_offer(d.inbox, "work_local"))]
        d.families[FAMILY] = self.from_peer

    def handle(self, item: Item, now: float) -> None:
        """A message from this drone's worker: check it, publish it on the drone's key."""
        assert self.d is not None and self._pub is not None
        try:
            msg = m.decode(item.payload, sm.Message)
        except DecodeError as exc:
            self.d.intake.drop("local", exc.kind, "worker", exc.detail)
            return
        who = speaker(msg)
        if who != self.uav:
            self.d.intake.drop("local", "wrong_sender", "worker",
                               f"{type(msg).__name__} speaks for uav {who}, not {self.uav}")
            return
        self._pub.put(item.payload)
        self.counts["work.out"] += 1

    def from_peer(self, acc: Accepted, now: float) -> None:
        """A peer's message the intake accepted: hand it to the worker."""
        assert self.d is not None and self.d.local is not None
        self.d.local.put(LocalKeys.WORK_IN, sm.encode(acc.msg),
                         congestion_control=zenoh.CongestionControl.DROP)
        self.counts["work.in"] += 1

    def tick(self, now: float) -> None:
        pass

    def status(self) -> dict[str, int]:
        return dict(self.counts)

    def observe_state(self, s) -> None:
        pass

    def worker_lost(self) -> None:
        pass  # the peers see the drone's Progress stop; its lanes stay its own while it is alive

    def zone_views(self, now: float) -> list[m.ZoneView]:
        return []

    def bad_input(self) -> Counter[str]:
        return Counter()  # its drops are counted by the daemon's intake

    def close(self) -> None:
        if self.d is not None:
            self.d.families.pop(FAMILY, None)
        for dcl in reversed(self._decls):
            dcl.undeclare()
        self._decls.clear()
        self._pub = None
