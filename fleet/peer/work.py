"""The transport of the work-sharing protocol (:mod:`fleet.mission.sharing`) through the daemon.

A daemon *service* (see :class:`fleet.peer.daemon.Service`) that relays the sharing messages
(:mod:`fleet.mission.sharing_messages`) between this drone's worker, which runs the
:class:`~fleet.mission.sharing.SharingCore`, and the other drones' daemons:

``local/worker/work``           worker -> daemon: one encoded message the core ``Send``s
``fleet/<f>/uav/<uav>/work``    this drone's messages on the fleet network (its own key only)
``fleet/<f>/uav/*/work``        the peers' messages (the daemon's ``uav/*`` subscriber; the
                                :class:`~fleet.peer.intake.Intake` checks them)
``local/fleet/work``            daemon -> worker: one peer message, as it was checked

Validation, both ways: a payload must decode as a sharing ``Message`` and speak for the drone
whose key it came on (``Progress.uav``, ``Claim.claimer``, ``ClaimReply.victim``, ``Adopt.uav``):
from the worker, that is this drone (else ``local/wrong_sender``); from the fleet, the uav of
the key (``work/id_mismatch``, and ``work/spoofed`` for a remote sample on this drone's own
key).  Garbage is ``local/bad_payload`` / ``work/bad_payload``, another message type
``*/wrong_schema``.  Each is counted in the daemon's ``bad_input`` and logged once per kind and
sender; none stops anything.

Guarantees relied on (what :mod:`fleet.mission.sharing` asks of a transport):

* *Broadcast*: a put on this drone's key reaches every peer daemon that is connected (zenoh
  peer-to-peer, each daemon subscribes ``uav/*``); the daemon never hears its own puts.
* *At least once while both drones are up*: zenoh's links are TCP and its default reliability
  is RELIABLE.  Congestion control is DROP, not BLOCK: these puts run on the daemon's owner
  thread, which also keeps the fleet view and ticks the drop-zone lease, and a put that
  blocks on a full queue (a peer whose link is dying, a worker that is hung and reads nothing)
  would stall the whole daemon for seconds; a queue is full only then (sharing traffic is a
  few small messages a second).  The local hops are zenoh over a Unix socket on the same
  machine, same settings.  What is lost anyway (a peer not yet connected, a link that breaks)
  is healed by the core: ``Progress`` is
  re-sent about once a second with all the state that matters, and an unanswered ``Claim`` times
  out (``claim_timeout_s``) and is claimed afresh; a granted ``ClaimReply`` that comes after
  that is still taken.  One lost for good would leave its lanes with nobody until the victim is
  reported lost; zenoh's reliable links make this a link-failure case, not a congestion one.
* *Duplicates, delays, reordering* are harmless: the core keeps the highest ``(epoch, seq)`` per
  drone and claims name the victim's version.
* *Lost drones* are not this module's: the worker reads them from the fleet view (liveliness).

Callbacks only offer to the daemon's inbox; every zenoh call here runs on its owner thread.
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Any

import zenoh

from fleet import log, messages as m
from fleet.errors import DecodeError
from fleet.keys import Keys, LocalKeys
from fleet.mission import sharing_messages as sm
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
        who = sm.sender(msg)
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
