"""The worker's side of work sharing (``fleet worker --strategy shared``).

Runs this drone's :class:`~fleet.mission.claims.SharingCore` through the plan glue of
:class:`~fleet.mission.shared_work.SharedWork` (the same the fast simulator uses) and does what
the core asks of its shell, on the worker's one thread, once per tick.  Who counts as lost, the
minority wait and when to rejoin are decided by the pure :mod:`fleet.worker.sharing_rules`
with the ``now`` this shell is given; the only clock read here is :func:`wait_restart`'s.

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
from fleet.worker.sharing_rules import (DETACH_MARGIN_S, LOST_CONFIRM_S, MINORITY_WAIT_S,
                                        WORKER_GRACE_S, KeptLanes, Lost, MinorityBegan, Rejoin,
                                        SharingRules, restart_verdict)

__all__ = ["DETACH_MARGIN_S", "LOST_CONFIRM_S", "MINORITY_WAIT_S", "WORKER_GRACE_S",
           "WorkSharing", "wait_restart"]

_log = log.get("fleet.worker")
REPORT_PERIOD_S = 1.0
HAND_OVER_BEYOND_M = discs.PICK_NOW_WITHIN_M  # closer discs are picked at once (discs.hand_on)
SPOT_MINE_M = 3.0  # a disc this close to a spot this drone holds is the one it came for
PEERS_SPOT_M = 1.0  # a disc this close to a spot a peer holds is that one (discs lie 2 m apart or more)
# A disc by a cut (the nearest of my lanes no more than this further than a peer's) is mine
# too.  Each drone places a disc with its own estimate, 1-2 m off, so both could put it on the
# other's side and nobody pick it (bench/mission_sim.py seeds 8 and 9, session 13: a disc 0.7
# and 1.5 m from the cut).  The biases of two drones differ by about 1 m per axis (sigma); a
# disc d past the middle between two lanes moves the difference of distances by 2 d.
CUT_BAND_M = 2.0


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
                                speed_m_s=plan.field.mission.speed_m_s, rejoin=rejoin,
                                drop_xy=plan.drop_xy)
        # started_mono_s: time.monotonic() before the local session (None: no detach check)
        self.rules = SharingRules(uav, roster, worker_grace_s, started_mono_s)
        self.shared = SharedWork(plan, self.core)
        self.drop_xy = plan.drop_xy
        self.hand_over_beyond_m = hand_over_beyond_m
        self._plan_lanes = [(ln.id, ln.start, ln.end) for u in plan.uavs for ln in u.lanes]
        self._work: WorkUpdate | None = None
        self._next_report = -1e9
        self._xy: tuple[float, float] | None = None
        self.counts = {"sent": 0, "received": 0, "send_failed": 0, "work_updates": 0,
                       "rejoins": 0}

    # -- once per tick ----------------------------------------------------------------------
    def inputs(self, state: fsm.MissionState, pos, now: float
               ) -> tuple[WorkUpdate | None, bool, bool]:
        """(work, more_work_expected, delegate) for this tick's FSM inputs."""
        self._decide(self.rules.detached(self.client.latest_view(), self.core.retired), now)
        core = self.core
        for msg in self.client.work_nowait():
            self.counts["received"] += 1
            self.rules.hear(msg)
            granted = core.stats["granted"]
            self._run(core.receive(msg, now))
            if isinstance(msg, ClaimReply) and msg.accepted and msg.claimer == self.uav \
                    and set(msg.lanes) <= set(core.own):
                self._event("work_taken", f"took lanes {list(msg.lanes)} from uav {msg.victim}",
                            msg.victim, msg.lanes)
            elif isinstance(msg, Claim) and core.stats["granted"] > granted:
                self._event("work_given", f"gave lanes {list(msg.lanes)} to uav {msg.claimer}",
                            msg.claimer, msg.lanes)
        self._decide(self.rules.told_lost(self.core.epoch, self.core.retired), now)
        core = self.core
        for d in self.rules.gone(self.client.latest_view(), now):
            self._decide(d, now)
        if state.mode in RETIRED and not core.retired:
            self._run(core.retire(now))
            if core.own:
                self._event("work_handed_back", f"retired: handed back lanes {list(core.own)}",
                            self.uav, core.own)
        xy = self._xy = (pos[0], pos[1])
        if now >= self._next_report:
            self._next_report = now + REPORT_PERIOD_S
            self._run(core.report(xy, state.carrying, now, busy_s(state, xy, self.cfg)))
        else:
            self._run(core.tick(now))
        w, self._work = self._work, None
        return w, core.more_work_expected(), discs.hand_on(xy, self.drop_xy, self.hand_over_beyond_m)

    def commands(self, cmds, now: float, state: fsm.MissionState | None = None) -> None:
        """Feed the FSM's commands of this tick; ``state`` (the FSM's, after the step) tells the
        core at once whether it now carries a disc and how long it is busy, so a claim made on
        a ``LaneDone`` (a spot's disc just picked) counts the delivery first."""
        if state is not None and self._xy is not None:
            self.core.carrying = state.carrying
            self.core.busy_s = busy_s(state, self._xy, self.cfg)
        for c in cmds:
            self._run(self.shared.command(c, now))

    def _decide(self, d, now: float) -> None:
        """Carry out one of the rules' decisions (:mod:`fleet.worker.sharing_rules`; None:
        nothing to do)."""
        if isinstance(d, Lost):
            before = set(self.core.own)
            self._run(self.core.peer_lost(d.uav, now))
            took = sorted(set(self.core.own) - before)
            self._event("work_adopted", f"drone {d.uav} {d.why}: adopted lanes {took}",
                        d.uav, took)
        elif isinstance(d, Rejoin):
            self._rejoin(d.why, now)
        elif isinstance(d, MinorityBegan):
            _log.warning("uav %d: sees %d of %d daemons: takes no lost drone's lanes for %.0f s",
                         self.uav, d.up, d.members, MINORITY_WAIT_S, extra={"uav": self.uav})
        elif isinstance(d, KeptLanes):
            _log.info("uav %d: detached from the daemon for %.1f s, too short for a peer to take "
                      "it for lost: keeps its lanes", self.uav, d.detached_s,
                      extra={"uav": self.uav})

    def _rejoin(self, why: str, now: float) -> None:
        """Start over as a restarted worker does: the next epoch, no lanes (the FSM is told at
        once), its previous epoch's lanes a record for the others."""
        old = self.core
        self.core = SharingCore(self.uav, self._lanes_of, self._ends, epoch=old.epoch + 1,
                                speed_m_s=self.plan.field.mission.speed_m_s, rejoin=True,
                                drop_xy=self.plan.drop_xy)
        self.shared = SharedWork(self.plan, self.core)
        self.rules.rejoined(now)  # the new core learns the losses again from the view
        self._next_report = -1e9  # say "rejoined" at once
        self._work = self.shared.update(Work((), ()))
        self.counts["rejoins"] += 1
        self._event("work_rejoined", f"{why}: rejoined with no lanes, gave up {list(old.own)}",
                    self.uav, old.own)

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
        if self.peers_spot(p):
            return False
        ours = set(core.own) | set(core.done)
        own_d = peer_d = math.inf
        for ln, a, b in self._plan_lanes:
            d = _seg_dist(p, a, b)
            if ln in ours:
                own_d = min(own_d, d)
            else:
                peer_d = min(peer_d, d)
        # by a cut, mine too: a peer may see it too, and one of us comes to an empty place (not
        # told apart by a wider peers_spot: a disc 2.7 m from a peer's spot was then missed)
        return own_d - peer_d <= CUT_BAND_M

    def peers_spot(self, p) -> bool:
        """Is the disc at ``p`` a spot a live peer holds (its ``Progress.spots``, or one I granted
        it)?  Then it is that peer's to collect, even in my area: picking it on my way
        elsewhere sent the peer to an empty spot (docs/mission.md)."""
        core = self.core
        for u in core.active() - {self.uav}:
            if any(math.dist(p, (x, y)) <= PEERS_SPOT_M for _sid, x, y in core.views[u].spots):
                return True
        live = core.active()
        return any(u in live and ln in core.lane_ends and math.dist(p, core.lane_ends[ln][0])
                   <= PEERS_SPOT_M for ln, u in core.given_to.items() if ln >= SPOT_BASE
                   and ln not in core.done)

    def statistics(self) -> dict:
        return {**self.counts, **self.core.stats, "own": len(self.core.own),
                "lost": sorted(self.rules.lost)}


def wait_restart(client, started_mono_s: float, timeout_s: float = 10.0) -> bool:
    """Whether this worker is a restart: its daemon has seen a worker attach before it since the
    daemon started.  Blocks until the daemon's view shows an attachment at or after
    ``started_mono_s`` (this worker's; ``time.monotonic()`` taken before the local session that
    declares it), at most ``timeout_s``; then it answers False (start from the plan: see
    ``docs/mission.md``, "A restarted worker"), as it does for a daemon too old to count
    attachments.  The verdict itself is :func:`~fleet.worker.sharing_rules.restart_verdict`."""
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        try:
            view = client.wait_view(max(0.1, min(2.0, left)))
        except LinkError as exc:  # the daemon not answering is a timeout like any other
            view, err = None, exc
        else:
            err = None
        verdict = restart_verdict(view, started_mono_s)
        if verdict is not None:
            return verdict
        if time.monotonic() >= deadline:
            _log.warning("daemon did not show this worker attached in %.0f s (%s): starting from "
                         "the plan, as a first start", timeout_s, err or "no attachment")
            return False
        time.sleep(0.1)  # the daemon has not seen this worker's token yet
