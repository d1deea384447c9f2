"""The fast simulator's drop-zone lease: the real lease core on a seeded, delayed in-process bus.

One :class:`fleet.consensus.DroneCore` per drone (voter and requester, the configured roster's
majority, the fleet file's timing from :class:`fleet.config.Lease`) exchanging asks, votes and
notes with a delay drawn per message, occupancy reports from the drones' true positions (the
zone rectangle grown by :attr:`fleet.config.Zone.margin_m`, as the peer daemon computes them;
on every change and once a second, the shell's contract),
ticked at 20 Hz while anything may change.  The worker's side is the worker's own
:class:`fleet.worker.lease.LeaseTracker`, fed the ``LeaseUpdate`` that the daemon would send
(the shell's shape: event, phase, holding, remaining and deadline), so the FSM sees the lease
exactly as a real worker does, self-fencing included.

The mission FSM's ``RequestLease``/``RenewLease`` are the worker's ``request_lease`` (ignored by
the daemon while it wants or holds), ``ReleaseLease`` its ``release_lease``.  A lost drone's core
and tracker simply stop (a powered-off drone): its voter no longer answers, a majority is still
two of three.  Pure and seeded: time comes in as ``now`` (the simulator's seconds).
"""

from __future__ import annotations

import heapq
import random
from typing import Callable

from fleet.wire import messages as m
from fleet.config import Lease, Zone
from fleet.consensus import (AskReceived, ClearReceived, DroneCore, Entered, LeaseConfig, MustExit, NoteReceived,
                             Now, Occupancy, Publish, QueryVoters, Renewed, Reply, VoteReceived)
from fleet.wire.zone import Clear, encode
from fleet.mission.commands import LeaseStatus
from fleet.worker.lease import LeaseTracker

ZONE = "drop"
MONO0_S = 1000.0  # every drone's monotonic clock at simulated time 0
WALL0_S = 1.7e9
STATUS_PERIOD_S = 0.2  # the daemon's LeaseUpdate period while not idle (the shell's 5 Hz)


def lease_config(lc: Lease = Lease()) -> LeaseConfig:
    """The lease core's timing from the fleet file's ``[lease]`` (as the daemon builds it)."""
    return LeaseConfig(lease_s=lc.duration_s, min_enter_s=lc.enter_margin_s,
                       renew_below_s=lc.renew_before_s)


class CoreLease:
    """``inside(uav) -> bool``: is the drone's true position in the zone (margin included)?"""

    def __init__(self, roster: list[int], rng: random.Random, inside: Callable[[int], bool],
                 cfg: LeaseConfig | None = None, delay_s: tuple[float, float] = (0.002, 0.03),
                 local_delay_s: float = 0.005, tick_s: float = 0.05, report_s: float = 1.0,
                 operator_clear_s: float = 30.0) -> None:
        self.cfg = cfg or lease_config()
        self.rng, self.inside = rng, inside
        self.delay_s, self.local_delay_s = delay_s, local_delay_s
        self.tick_s, self.report_s = tick_s, report_s
        self.roster = sorted(roster)
        self.t = 0.0
        self.cores = {u: DroneCore(u, self.roster, [ZONE], self._now(0.0), self.cfg)
                      for u in self.roster}
        self.trackers = {u: LeaseTracker() for u in self.roster}
        self.inbox: dict[int, list[tuple[float, m.LeaseUpdate]]] = {u: [] for u in self.roster}
        self.heap: list[tuple[float, int, int, object]] = []
        self.seq = 0
        self.queries: dict[int, tuple[int, float]] = {}
        self.next_qid = 1
        self.next_tick = 0.0
        self.next_report = 0.0
        self.next_status = 0.0
        self.last_inside: dict[int, bool] = {}
        self.active_until = -1.0
        self.grants = 0
        self.messages = 0
        self.operator_clear_s = operator_clear_s
        self.clears: list[tuple[float, int]] = []  # (when, uav) operator clears to come

    # ---- the worker's API --------------------------------------------------------------
    def request(self, uav: int, now: float) -> None:
        self.advance(now)
        core = self.cores.get(uav)
        if core is not None:
            self._wake()
            self._apply(uav, core.request(ZONE, self._now(now)))

    def renew(self, uav: int, now: float) -> None:
        self.request(uav, now)  # the daemon renews on its own; a re-ask is ignored while holding

    def release(self, uav: int, now: float) -> None:
        self.advance(now)
        core = self.cores.get(uav)
        if core is not None:
            self._wake()
            self._apply(uav, core.release(ZONE, self._now(now)))
            self._to_worker(uav, "released")

    def status(self, uav: int, now: float) -> LeaseStatus:
        self.advance(now)
        tr = self.trackers[uav]
        due = [x for x in self.inbox[uav] if x[0] <= now]
        if due:
            self.inbox[uav] = [x for x in self.inbox[uav] if x[0] > now]
            tr.feed([(MONO0_S + t, u) for t, u in due])
        return tr.status(MONO0_S + now)

    def lose(self, uav: int) -> None:
        """The drone is powered off: its core, voter and worker are gone.  If it went down
        inside the zone its last known position blocks every grant (safety over liveness):
        the operator clears it from the ground station ``operator_clear_s`` later."""
        if self.cores.pop(uav, None) is not None and self.inside(uav):
            self.clears.append((self.t + self.operator_clear_s, uav))

    @property
    def holder(self) -> int | None:
        """The drone whose requester holds the lease now (for the simulator's checks)."""
        for u, core in self.cores.items():
            if core.requesters[ZONE].phase == "hold":
                return u
        return None

    # ---- the bus -------------------------------------------------------------------------
    def _now(self, t: float) -> Now:
        return Now(MONO0_S + t, WALL0_S + t)

    def _wake(self) -> None:
        self.active_until = max(self.active_until, self.t + 2.0 * self.cfg.lease_s)
        if self.next_tick < self.t:
            self.next_tick = self.t
            self.next_report = self.t

    def _at(self, t: float, dst: int, event: object) -> None:
        self.seq += 1
        heapq.heappush(self.heap, (t, self.seq, dst, event))

    def _send(self, src: int, dst: int, event: object) -> None:
        self.messages += src != dst
        self._at(self.t + (0.0 if src == dst else self.rng.uniform(*self.delay_s)), dst, event)

    def advance(self, now: float) -> None:
        """Run the bus and the cores' ticks up to ``now``."""
        for when, uav in [c for c in self.clears if c[0] <= now]:
            self.clears.remove((when, uav))
            payload = encode(Clear(ZONE, 0, 0, 0, uav))
            for core in self.cores.values():
                core.handle(ClearReceived(payload), self._now(max(when, self.t)))
            self._wake()
        while True:
            te = self.heap[0][0] if self.heap else float("inf")
            tt = self.next_tick if self.next_tick <= self.active_until else float("inf")
            t = min(te, tt)
            if t > now:
                break
            self.t = t
            if te <= tt:
                _, _, dst, event = heapq.heappop(self.heap)
                self._deliver(dst, event)
                continue
            self.next_tick = t + self.tick_s
            periodic = t >= self.next_report
            if periodic:
                self.next_report = t + self.report_s
            self._reports(periodic)
            status = t >= self.next_status
            if status:
                self.next_status = t + STATUS_PERIOD_S
            for u, core in list(self.cores.items()):
                self._apply(u, core.tick(self._now(t)))
                if status and u in self.cores and core.requesters[ZONE].phase != "idle":
                    self._to_worker(u, "status")
            if any(c.requesters[ZONE].phase != "idle" for c in self.cores.values()):
                self._wake()
        self.t = max(self.t, now)

    def _reports(self, periodic: bool) -> None:
        """Occupancy as the shell feeds it: every change of ``inside``, and once a second."""
        for u, core in self.cores.items():
            inside = self.inside(u)
            if not periodic and self.last_inside.get(u) == inside:
                continue
            self.last_inside[u] = inside
            stamp = core.hlc.now(self._now(self.t).wall_s).pack()
            occ = Occupancy(ZONE, u, inside, stamp)
            for v in self.cores:
                self._send(u, v, occ)

    def _deliver(self, dst: int, event: object) -> None:
        core = self.cores.get(dst)
        if core is None:
            return
        if isinstance(event, tuple):  # a vote: zenoh drops a reply after the get's timeout
            until, event = event
            if self.t > until:
                return
        self._apply(dst, core.handle(event, self._now(self.t)))

    def _apply(self, uav: int, effects: list) -> None:
        for e in effects:
            if isinstance(e, QueryVoters):
                qid, self.next_qid = self.next_qid, self.next_qid + 1
                self.queries[qid] = (uav, self.t + e.timeout_s)
                for v in self.roster:
                    self._send(uav, v, AskReceived(qid, uav, e.payload))
            elif isinstance(e, Reply):
                querier, until = self.queries.get(e.query_id, (None, 0.0))
                if querier is not None:
                    self._send(uav, querier, (until, VoteReceived(uav, e.payload)))
            elif isinstance(e, Publish):
                if not e.key_suffix.startswith("held/"):  # observers only, as in the daemon
                    for v in self.roster:
                        self._send(uav, v, NoteReceived(uav, e.payload))
            elif isinstance(e, Entered):
                self.grants += 1
                self._to_worker(uav, "entered", e.deadline_mono_s)
            elif isinstance(e, Renewed):
                self._to_worker(uav, "renewed", e.deadline_mono_s)
            elif isinstance(e, MustExit):
                self._to_worker(uav, "must_exit", e.deadline_mono_s, e.reason)

    def _to_worker(self, uav: int, event: str, deadline: float = 0.0, reason: str = "") -> None:
        """The daemon's ``LeaseUpdate`` (the shell's ``_update``) over the local link."""
        core = self.cores.get(uav)
        if core is None:
            return
        now = self._now(self.t)
        st = core.status(ZONE, now)
        if not deadline and st.holding:
            deadline = now.mono_s + st.remaining_s
        upd = m.LeaseUpdate(zone=ZONE, event=event, phase=st.phase, holding=st.holding,
                            remaining_s=round(st.remaining_s, 3), epoch=st.epoch,
                            queue_position=st.queue_position, votes=st.votes,
                            deadline_mono_s=deadline, reason=reason)
        self.inbox[uav].append((self.t + self.local_delay_s, upd))


def zone_inside(bounds: tuple[float, float, float, float], margin_m: float = Zone(name=ZONE).margin_m):
    """``(x, y, z) -> bool``: inside the zone rectangle grown by the daemon's margin, airborne."""
    x0, y0, x1, y1 = bounds

    def inside(pos) -> bool:
        return (pos[2] > 0.05 and x0 - margin_m <= pos[0] <= x1 + margin_m
                and y0 - margin_m <= pos[1] <= y1 + margin_m)

    return inside
