"""The worker's side of work sharing (``fleet worker --strategy shared``).

Runs this drone's :class:`~fleet.mission.claims.SharingCore` through the plan glue of
:class:`~fleet.mission.shared_work.SharedWork` (the same the fast simulator uses) and does what
the core asks of its shell, on the worker's one thread, once per tick.

What it does each tick, how it rejoins, its loss and minority rules and their known limits:
``docs/mission.md``, "The worker's side of work sharing".
"""

from __future__ import annotations

import math
import time
from typing import Sequence

from fleet import log
from fleet.errors import LinkError
from fleet.mission import discs, fsm
from fleet.mission.claims import SPOT_BASE, Claim, ClaimReply, Send, SharingCore, Work
from fleet.mission.commands import WorkUpdate
from fleet.mission.plan import Plan
from fleet.mission.shared_work import RETIRED, SharedWork, busy_s, sharing_inputs
from fleet.mission.sharing_messages import Progress

_log = log.get("fleet.worker")
REPORT_PERIOD_S = 1.0
WORKER_GRACE_S = 5.0  # a peer's worker gone this long (its daemon up) counts as the drone lost
# a detachment this much shorter than the grace period cannot have been one (a peer's view of
# the worker comes at 2 Hz and its check runs each tick, so it may see the gap ~1 s longer)
DETACH_MARGIN_S = 1.5
MINORITY_WAIT_S = 60.0  # a drone seeing fewer than a majority adopts lost drones' lanes after
# a peer's daemon lost this long counts (a partition's links do not all drop at the same
# moment: deciding at the first would see a majority that is about to go too)
LOST_CONFIRM_S = 1.5
HAND_OVER_BEYOND_M = discs.PICK_NOW_WITHIN_M  # closer discs are picked at once (discs.hand_on)
SPOT_MINE_M = 3.0  # a disc this close to a spot this drone holds is the one it came for


def _seg_dist(p, a, b) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / L2))
    return math.dist(p, (ax + t * dx, ay + t * dy))


class WorkSharing:
    def __init__(self, uav: int, plan: Plan, roster: Sequence[int], client, cfg: fsm.MissionConfig,
                 epoch: int = 0, hand_over_beyond_m: float = HAND_OVER_BEYOND_M,
                 rejoin: bool = False, worker_grace_s: float = WORKER_GRACE_S,
                 started_mono_s: float | None = None) -> None:
        self._lanes_of, self._ends = sharing_inputs(plan, sorted(roster))
        self.uav, self.client, self.cfg, self.plan = uav, client, cfg, plan
        self.core = SharingCore(uav, self._lanes_of, self._ends, epoch=epoch,
                                speed_m_s=plan.field.mission.speed_m_s, rejoin=rejoin)
        # when this worker started (time.monotonic(), before its local session): the daemon's
        # first attachment at or after it is this worker's; a later one means it was detached
        self.started_mono_s = started_mono_s
        self._attached_mono_s: float | None = None
        self._attaches = 0
        self._rejoined_mono_s = -math.inf  # when this worker last rejoined (time.monotonic())
        self._quorum = len(roster) // 2 + 1
        self._minority_since: float | None = None  # seeing fewer daemons than a majority since
        self._heard: dict[int, Progress] = {}  # each peer's newest Progress, as it was sent
        self._daemon_lost: dict[int, float] = {}  # peer -> since when its daemon is lost
        self.worker_grace_s = worker_grace_s
        self._worker_seen: set[int] = set()  # peers whose worker has been seen alive
        self._worker_down: dict[int, float] = {}  # peer -> since when its worker is not seen
        self.shared = SharedWork(plan, self.core)
        self.drop_xy = plan.drop_xy
        self.hand_over_beyond_m = hand_over_beyond_m
        self._plan_lanes = [(ln.id, ln.start, ln.end) for u in plan.uavs for ln in u.lanes]
        self._work: WorkUpdate | None = None
        self._lost: set[int] = set()
        self._next_report = -1e9
        self.counts = {"sent": 0, "received": 0, "send_failed": 0, "work_updates": 0,
                       "rejoins": 0}

    # -- once per tick ----------------------------------------------------------------------
    def inputs(self, state: fsm.MissionState, pos, now: float
               ) -> tuple[WorkUpdate | None, bool, bool]:
        """(work, more_work_expected, delegate) for this tick's FSM inputs."""
        self._check_detached()
        core = self.core
        for msg in self.client.work_nowait():
            self.counts["received"] += 1
            if isinstance(msg, Progress) and msg.uav != self.uav:
                last = self._heard.get(msg.uav)
                if last is None or (msg.epoch, msg.seq) > (last.epoch, last.seq):
                    self._heard[msg.uav] = msg  # as sent: the core ignores a drone it lost
            granted = core.stats["granted"]
            self._run(core.receive(msg, now))
            if isinstance(msg, ClaimReply) and msg.accepted and msg.claimer == self.uav \
                    and set(msg.lanes) <= set(core.own):
                self._event("work_taken", f"took lanes {list(msg.lanes)} from uav {msg.victim}",
                            msg.victim, msg.lanes)
            elif isinstance(msg, Claim) and core.stats["granted"] > granted:
                self._event("work_given", f"gave lanes {list(msg.lanes)} to uav {msg.claimer}",
                            msg.claimer, msg.lanes)
        self._check_told_lost()
        core = self.core
        self._check_lost(now)
        if state.mode in RETIRED and not core.retired:
            self._run(core.retire(now))
            if core.own:
                self._event("work_handed_back", f"retired: handed back lanes {list(core.own)}",
                            self.uav, core.own)
        xy = (pos[0], pos[1])
        if now >= self._next_report:
            self._next_report = now + REPORT_PERIOD_S
            self._run(core.report(xy, state.carrying, now, busy_s(state, xy, self.cfg)))
        else:
            self._run(core.tick(now))
        w, self._work = self._work, None
        return w, core.more_work_expected(), discs.hand_on(xy, self.drop_xy, self.hand_over_beyond_m)

    def commands(self, cmds, now: float) -> None:
        for c in cmds:
            self._run(self.shared.command(c, now))

    def _check_detached(self) -> None:
        """Rejoin, as a restarted worker does, when the daemon shows a later attachment than
        this worker's own and its peers may have taken the drone for lost meanwhile: its daemon
        restarted (it counts attachments from one again: the drone's liveliness went away), or
        the worker was gone long enough for a peer's grace period (hung past the local
        session's lease, a SIGSTOP, a broken local link).  A shorter gap keeps the lanes: no
        peer can have adopted them, and a needless rejoin would hand them over for nothing.
        A retired drone stays retired."""
        if self.started_mono_s is None or self.core.retired:
            return
        view = self.client.latest_view()
        if view is None or view.worker_attached_mono_s < self.started_mono_s:
            return  # a view from before this worker attached
        if self._attached_mono_s is None:
            self._attached_mono_s = view.worker_attached_mono_s  # this worker's own attachment
            self._attaches = view.worker_attaches
            return
        if view.worker_attached_mono_s <= self._attached_mono_s:
            return
        restarted = view.worker_attaches <= self._attaches
        self._attached_mono_s, self._attaches = view.worker_attached_mono_s, view.worker_attaches
        if self._rejoined_mono_s >= view.worker_attached_mono_s - view.worker_detached_s:
            return  # already rejoined since the detachment began (told by its peers)
        if not restarted and view.worker_detached_s < self.worker_grace_s - DETACH_MARGIN_S:
            _log.info("uav %d: detached from the daemon for %.1f s, too short for a peer to take "
                      "it for lost: keeps its lanes", self.uav, view.worker_detached_s,
                      extra={"uav": self.uav})
            return
        self._rejoin("its daemon restarted" if restarted
                     else f"detached from its daemon for {view.worker_detached_s:.1f} s")

    def _check_told_lost(self) -> None:
        """Rejoin when a peer says it took this drone (this epoch) for lost: it was cut off
        from it (a partition, a hang, a flapping link) and that peer has shared out its lanes,
        so flying them on would fly them twice, while a rejoin makes every peer agree (each
        that had not taken it for lost does so then, and it is live again for all).  The core
        ignores a drone it took for lost, so this reads the peers' Progress as they came."""
        core = self.core
        if core.retired:
            return
        me = (self.uav, core.epoch)
        tellers = sorted(u for u, p in self._heard.items() if me in p.lost)
        if tellers:
            self._rejoin(f"drones {tellers} took it for lost")

    def _rejoin(self, why: str) -> None:
        """Start over as a restarted worker does: the next epoch, no lanes (the FSM is told at
        once), its previous epoch's lanes a record for the others."""
        old = self.core
        self.core = SharingCore(self.uav, self._lanes_of, self._ends, epoch=old.epoch + 1,
                                speed_m_s=self.plan.field.mission.speed_m_s, rejoin=True)
        self.shared = SharedWork(self.plan, self.core)
        self._lost.clear()  # the new core learns the losses again from the view
        self._next_report = -1e9  # say "rejoined" at once
        self._work = self.shared.update(Work((), ()))
        self._rejoined_mono_s = time.monotonic()
        self.counts["rejoins"] += 1
        self._event("work_rejoined", f"{why}: rejoined with no lanes, gave up {list(old.own)}",
                    self.uav, old.own)

    def _check_lost(self, now: float) -> None:
        """``peer_lost`` for each peer gone (:meth:`_gone_why`).  While this drone's daemon sees
        fewer daemons than a majority of the roster (itself included) it takes no lost daemon's
        lanes for ``MINORITY_WAIT_S``: it is more likely cut off (a partition) than the last one
        flying, and the majority, which does take its lanes, tells it so when they meet again
        (:meth:`_check_told_lost`).  Past the wait it assumes crashes and adopts."""
        view = self.client.latest_view()
        if view is None:
            return
        # only "alive" counts: in a partition a peer goes stale before it is lost, and counting
        # too few only delays an adoption
        up = sum(1 for mv in view.members if mv.uav == self.uav or mv.status == "alive")
        if up >= self._quorum:
            self._minority_since = None
        elif self._minority_since is None:
            self._minority_since = now
            _log.warning("uav %d: sees %d of %d daemons: takes no lost drone's lanes for %.0f s",
                         self.uav, up, len(view.members), MINORITY_WAIT_S, extra={"uav": self.uav})
        wait = self._minority_since is not None and now - self._minority_since < MINORITY_WAIT_S
        for mv in view.members:
            if mv.uav == self.uav:
                continue
            why = self._gone_why(mv, now)
            if why is None:
                self._lost.discard(mv.uav)  # back (a new epoch): a later loss counts again
            elif wait and mv.status == "lost":
                continue  # in a minority: maybe a partition (decided when it ends)
            elif mv.uav not in self._lost:
                self._lost.add(mv.uav)
                before = set(self.core.own)
                self._run(self.core.peer_lost(mv.uav, now))
                self._event("work_adopted", f"drone {mv.uav} {why}: adopted lanes "
                            f"{sorted(set(self.core.own) - before)}", mv.uav,
                            sorted(set(self.core.own) - before))

    def _gone_why(self, mv, now: float) -> str | None:
        """Why a peer counts as gone for sharing (None: it does not): its daemon has been lost
        for ``LOST_CONFIRM_S``, or its worker, once seen alive, has not been for
        ``worker_grace_s`` (the drone streams no setpoints: PX4 has left OFFBOARD and holds,
        returns or lands)."""
        if mv.worker_alive:
            self._worker_seen.add(mv.uav)
            self._worker_down.pop(mv.uav, None)
        elif mv.uav in self._worker_seen:
            self._worker_down.setdefault(mv.uav, now)
        if mv.status == "lost":
            since = self._daemon_lost.setdefault(mv.uav, now)
            return "lost" if now - since >= LOST_CONFIRM_S else None
        self._daemon_lost.pop(mv.uav, None)
        down = self._worker_down.get(mv.uav)
        if down is not None and now - down >= self.worker_grace_s:
            return f"without its worker for {now - down:.0f} s"
        return None

    def _event(self, kind: str, text: str, peer: int, lanes) -> None:
        _log.info("uav %d: %s", self.uav, text, extra={"uav": self.uav})
        try:
            self.client.put_event(kind, text, {"peer": peer, "lanes": list(lanes)})
        except Exception as exc:  # an event lost must not stop the drone
            _log.warning("uav %d: event %s not sent: %r", self.uav, kind, exc)

    def _run(self, effects) -> None:
        for e in effects:
            if isinstance(e, Send):
                try:
                    self.client.put_work(e.msg)
                    self.counts["sent"] += 1
                except Exception as exc:  # zenoh refusing a put must not stop the drone
                    self.counts["send_failed"] += 1
                    _log.warning("uav %d: sharing message not sent: %r", self.uav, exc)
            elif isinstance(e, Work):
                self._work = self.shared.update(e)
                self.counts["work_updates"] += 1

    # -- perception ---------------------------------------------------------------------------
    def mine(self, e: float, n: float) -> bool:
        core, p = self.core, (e, n)
        for ln in core.own:
            if ln >= SPOT_BASE and math.dist(p, core.lane_ends[ln][0]) <= SPOT_MINE_M:
                return True
        if any(math.dist(p, s) <= SPOT_MINE_M for s in core.spots):
            return True
        nearest = min(self._plan_lanes, key=lambda t: _seg_dist(p, t[1], t[2]))[0]
        return nearest in core.own or nearest in core.done

    def statistics(self) -> dict:
        return {**self.counts, **self.core.stats, "own": len(self.core.own),
                "lost": sorted(self._lost)}


def wait_restart(client, started_mono_s: float, timeout_s: float = 10.0) -> bool:
    """Whether this worker is a restart: its daemon has seen a worker attach before it since the
    daemon started.  Blocks until the daemon's view shows an attachment at or after
    ``started_mono_s`` (this worker's; ``time.monotonic()`` taken before the local session that
    declares it), at most ``timeout_s``; then it answers False (start from the plan: see the
    module docstring), as it does for a daemon too old to count attachments."""
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        try:
            view = client.wait_view(max(0.1, min(2.0, left)))
        except LinkError as exc:  # the daemon not answering is a timeout like any other
            view, err = None, exc
        else:
            err = None
        if view is not None and view.worker_attached_mono_s >= started_mono_s:
            return view.worker_attaches > 1
        if time.monotonic() >= deadline:
            _log.warning("daemon did not show this worker attached in %.0f s (%s): starting from "
                         "the plan, as a first start", timeout_s, err or "no attachment")
            return False
        time.sleep(0.1)  # the daemon has not seen this worker's token yet
