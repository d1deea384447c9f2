"""The worker's loss, minority and rejoin rules for work sharing: pure.

Data and ``now`` in, decisions out.  :class:`SharingRules` reads the daemon's fleet view
(``FleetView``) and the peers' ``Progress`` as they came, and decides which peers count as gone
(:class:`Lost`), when this drone must start over with the next epoch (:class:`Rejoin`), and what
is worth a log line (:class:`MinorityBegan`, :class:`KeptLanes`); :func:`restart_verdict` says
whether a starting worker is a restart.  No clock and no I/O: the shell
(:class:`fleet.worker.sharing.WorkSharing`) passes ``now`` (``time.monotonic()`` in the worker,
the clock of the daemon's attachment stamps; simulated time in :mod:`fleet.fastsim`), runs the
sharing core and logs.

The rules and their reasons: ``docs/mission.md``, "The worker's side of work sharing".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from fleet.wire import messages as m
from fleet.wire.work import Progress

WORKER_GRACE_S = 5.0  # a peer's worker gone this long (its daemon up) counts as the drone lost
# a detachment this much shorter than the grace period cannot have been one (a peer's view of
# the worker comes at 2 Hz and its check runs each tick, so it may see the gap ~1 s longer)
DETACH_MARGIN_S = 1.5
MINORITY_WAIT_S = 60.0  # a drone seeing fewer than a majority adopts lost drones' lanes after
# a peer's daemon lost this long counts (a partition's links do not all drop at the same
# moment: deciding at the first would see a majority that is about to go too)
LOST_CONFIRM_S = 1.5


@dataclass(frozen=True)
class Lost:
    """``uav`` counts as gone for sharing: call the core's ``peer_lost`` (once per loss)."""

    uav: int
    why: str  # "lost", or "without its worker for N s"


@dataclass(frozen=True)
class Rejoin:
    """Start over as a restarted worker does: the next epoch, no lanes."""

    why: str


@dataclass(frozen=True)
class MinorityBegan:
    """This drone's daemon sees ``up`` of ``members`` daemons, fewer than a majority."""

    up: int
    members: int


@dataclass(frozen=True)
class KeptLanes:
    """Detached for ``detached_s``: too short for a peer to take the drone for lost."""

    detached_s: float


def restart_verdict(view: m.FleetView | None, started_mono_s: float) -> bool | None:
    """Whether this worker is a restart (its daemon counted an attachment before it), or None
    while the view does not yet show this worker's own attachment (at or after
    ``started_mono_s``)."""
    if view is None or view.worker_attached_mono_s < started_mono_s:
        return None
    return view.worker_attaches > 1


def daemons_up(view: m.FleetView, me: int) -> int:
    """The daemons counted for a majority: this one and the peers ``alive`` (in a partition a
    peer goes stale before it is lost, and counting too few only delays an adoption)."""
    return sum(1 for mv in view.members if mv.uav == me or mv.status == "alive")


class SharingRules:
    """One worker's memory for the rules: when each peer's daemon or worker went, whether this
    drone is in a minority, its own attachments, the peers' newest Progress."""

    def __init__(self, me: int, roster: Sequence[int], worker_grace_s: float = WORKER_GRACE_S,
                 started_mono_s: float | None = None) -> None:
        self.me = me
        self.quorum = len(roster) // 2 + 1
        self.worker_grace_s = worker_grace_s
        # when this worker started (the daemon's clock, before its local session): the daemon's
        # first attachment at or after it is this worker's; a later one means it was detached
        self.started_mono_s = started_mono_s
        self.attached_mono_s: float | None = None
        self.attaches = 0
        self.rejoined_s = -math.inf  # when this worker last rejoined (``now``)
        self.minority_since: float | None = None  # seeing fewer daemons than a majority since
        self.heard: dict[int, Progress] = {}  # each peer's newest Progress, as it was sent
        self.daemon_lost: dict[int, float] = {}  # peer -> since when its daemon is lost
        self.worker_seen: set[int] = set()  # peers whose worker has been seen alive
        self.worker_down: dict[int, float] = {}  # peer -> since when its worker is not seen
        self.lost: set[int] = set()  # peers the core was told are lost (this epoch's core)

    # -- this drone: detached and back, told it was lost --------------------------------------
    def detached(self, view: m.FleetView | None, retired: bool) -> Rejoin | KeptLanes | None:
        """Rejoin when the daemon shows a later attachment than this worker's own and its peers
        may have taken the drone for lost meanwhile: its daemon restarted (it counts
        attachments from one again), or the worker was gone for a peer's grace period (less
        ``DETACH_MARGIN_S``).  A shorter gap keeps the lanes.  A retired drone stays retired."""
        if self.started_mono_s is None or retired:
            return None
        if view is None or view.worker_attached_mono_s < self.started_mono_s:
            return None  # a view from before this worker attached
        if self.attached_mono_s is None:
            self.attached_mono_s = view.worker_attached_mono_s  # this worker's own attachment
            self.attaches = view.worker_attaches
            return None
        if view.worker_attached_mono_s <= self.attached_mono_s:
            return None
        restarted = view.worker_attaches <= self.attaches
        self.attached_mono_s, self.attaches = view.worker_attached_mono_s, view.worker_attaches
        if self.rejoined_s >= view.worker_attached_mono_s - view.worker_detached_s:
            return None  # already rejoined since the detachment began (told by its peers)
        if not restarted and view.worker_detached_s < self.worker_grace_s - DETACH_MARGIN_S:
            return KeptLanes(view.worker_detached_s)
        return Rejoin("its daemon restarted" if restarted
                      else f"detached from its daemon for {view.worker_detached_s:.1f} s")

    def hear(self, msg) -> None:
        """A sharing message from a peer: keep its newest ``Progress`` as sent (the core ignores
        a drone it took for lost, so :meth:`told_lost` reads them here)."""
        if isinstance(msg, Progress) and msg.uav != self.me:
            last = self.heard.get(msg.uav)
            if last is None or (msg.epoch, msg.seq) > (last.epoch, last.seq):
                self.heard[msg.uav] = msg

    def told_lost(self, epoch: int, retired: bool) -> Rejoin | None:
        """Rejoin when a peer says it took this drone (in ``epoch``) for lost: that peer has
        shared out its lanes, so flying them on would fly them twice."""
        if retired:
            return None
        tellers = sorted(u for u, p in self.heard.items() if (self.me, epoch) in p.lost)
        return Rejoin(f"drones {tellers} took it for lost") if tellers else None

    def rejoined(self, now: float) -> None:
        """The shell started over at ``now`` with a new core: it learns the losses again."""
        self.lost.clear()
        self.rejoined_s = now

    # -- the peers: lost, in a minority ---------------------------------------------------------
    def gone(self, view: m.FleetView | None, now: float) -> list[MinorityBegan | Lost]:
        """A :class:`Lost` for each peer newly gone (:meth:`gone_why`).  While this drone's
        daemon sees fewer daemons than a majority of the roster it takes no lost daemon's lanes
        for ``MINORITY_WAIT_S`` (more likely cut off than the last one flying); past the wait
        it assumes crashes.  A peer whose daemon is up but whose worker is gone counts even
        then."""
        if view is None:
            return []
        out: list[MinorityBegan | Lost] = []
        up = daemons_up(view, self.me)
        if up >= self.quorum:
            self.minority_since = None
        elif self.minority_since is None:
            self.minority_since = now
            out.append(MinorityBegan(up, len(view.members)))
        wait = self.minority_since is not None and now - self.minority_since < MINORITY_WAIT_S
        for mv in view.members:
            if mv.uav == self.me:
                continue
            why = self.gone_why(mv, now)
            if why is None:
                self.lost.discard(mv.uav)  # back (a new epoch): a later loss counts again
            elif wait and mv.status == "lost":
                continue  # in a minority: maybe a partition (decided when it ends)
            elif mv.uav not in self.lost:
                self.lost.add(mv.uav)
                out.append(Lost(mv.uav, why))
        return out

    def gone_why(self, mv: m.MemberView, now: float) -> str | None:
        """Why a peer counts as gone (None: it does not): its daemon has been lost for
        ``LOST_CONFIRM_S``, or its worker, once seen alive, has not been for
        ``worker_grace_s`` (the drone streams no setpoints: PX4 has left OFFBOARD)."""
        if mv.worker_alive:
            self.worker_seen.add(mv.uav)
            self.worker_down.pop(mv.uav, None)
        elif mv.uav in self.worker_seen:
            self.worker_down.setdefault(mv.uav, now)
        if mv.status == "lost":
            since = self.daemon_lost.setdefault(mv.uav, now)
            return "lost" if now - since >= LOST_CONFIRM_S else None
        self.daemon_lost.pop(mv.uav, None)
        down = self.worker_down.get(mv.uav)
        if down is not None and now - down >= self.worker_grace_s:
            return f"without its worker for {now - down:.0f} s"
        return None
