"""A deterministic in-process network for the lease core: seeded faults, one global time.

``run(SimConfig(...))`` drives N :class:`DroneCore` instances with message loss, delay,
reordering, duplication, crash/restart, partitions, clock offsets and clock rates, plays a simple
worker on each drone (request, enter on Entered, stay a while, leave, release; leave at once on
MustExit) and hands every physical inside-interval to :class:`fleet.consensus.simcheck.Checker`.
The last ``quiet_s`` seconds have no faults, so that liveness can be checked.  Pure Python, no
threads, no wall clock: the same seed gives the same run.
"""

from __future__ import annotations

import dataclasses

import heapq
import random
from dataclasses import dataclass, field
from typing import Any

from fleet.wire.zone import encode
from fleet.wire.zone import Clear as ClearMsg
from fleet.consensus.node import DroneCore
from fleet.consensus.simcheck import Checker
from fleet.consensus.types import (
    AskReceived, ClearReceived, Entered, LeaseConfig, MustExit, NoteReceived, Now, Occupancy,
    Publish, QueryVoters, Renewed, Reply, VoteReceived,
)

ZONE = "drop"


@dataclass
class SimConfig:
    n: int = 3
    seed: int = 0
    duration_s: float = 60.0
    quiet_s: float = 20.0  # fault-free tail for the liveness check
    loss: float = 0.0
    dup: float = 0.0
    delay_s: tuple[float, float] = (0.002, 0.02)
    crash_every_s: float = 0.0  # mean time between crashes (0: none)
    down_s: tuple[float, float] = (0.5, 8.0)
    partition_every_s: float = 0.0
    partition_s: tuple[float, float] = (1.0, 8.0)
    offset_s: float = 0.0  # wall and monotonic offsets are drawn in [-offset_s, offset_s]
    rate_skew: float = 0.0  # clock rates drawn in [1 - rate_skew, 1 + rate_skew]
    hold_s: tuple[float, float] = (0.1, 1.0)
    idle_s: tuple[float, float] = (0.0, 1.0)
    tick_s: float = 0.05
    report_s: float = 0.1
    reports: bool = True  # False: no position reports, the lease timing alone must keep safety
    lease: LeaseConfig = field(default_factory=LeaseConfig)


@dataclass
class Drone:
    uav: int
    mono0: float
    wall0: float
    rate: float
    core: DroneCore | None = None
    inside: bool = False
    deadline_t: float = 0.0  # global time the worker must be out by
    cycle: int = 0  # bumps on every enter/exit so stale worker timers do nothing
    request_t: float | None = None


class SimNet:
    def __init__(self, cfg: SimConfig) -> None:
        self.cfg, self.rng = cfg, random.Random(cfg.seed)
        self.t, self.seq = 0.0, 0
        self.heap: list[tuple[float, int, str, Any]] = []
        self.roster = list(range(1, cfg.n + 1))
        self.quorum = cfg.n // 2 + 1
        r = self.rng
        self.drones = {
            u: Drone(u, r.uniform(-cfg.offset_s, cfg.offset_s) + 1000.0,
                     r.uniform(-cfg.offset_s, cfg.offset_s), r.uniform(1 - cfg.rate_skew, 1 + cfg.rate_skew))
            for u in self.roster
        }
        self.groups: dict[int, int] | None = None  # uav -> side while partitioned
        self.partition_since = 0.0
        self.queries: dict[int, tuple[int, float]] = {}
        self.next_qid = 1
        self.messages: dict[str, int] = {}
        self.quiet_from = cfg.duration_s - cfg.quiet_s
        self.check = Checker(cfg.n, cfg.lease.lease_s, self.quiet_from)
        self.quiet_from = cfg.duration_s - cfg.quiet_s

    # ---- clocks and scheduling ---------------------------------------------------------

    def now(self, d: Drone) -> Now:
        return Now(d.mono0 + d.rate * self.t, 1.7e9 + d.wall0 + d.rate * self.t)

    def to_global(self, d: Drone, mono_s: float) -> float:
        return (mono_s - d.mono0) / d.rate

    def at(self, t: float, kind: str, data: Any) -> None:
        self.seq += 1
        heapq.heappush(self.heap, (t, self.seq, kind, data))

    def faulty(self) -> bool:
        return self.t < self.quiet_from

    def connected(self, a: int, b: int) -> bool:
        return self.groups is None or self.groups[a] == self.groups[b]

    def send(self, src: int, dst: int, event: Any, kind: str) -> None:
        if src == dst:  # a drone reaches its own voter without the network
            self.at(self.t, "deliver", (dst, event))
            return
        self.messages[kind] = self.messages.get(kind, 0) + 1
        if not self.connected(src, dst) or (self.faulty() and self.rng.random() < self.cfg.loss):
            return
        copies = 2 if self.faulty() and self.rng.random() < self.cfg.dup else 1
        for _ in range(copies):
            self.at(self.t + self.rng.uniform(*self.cfg.delay_s), "deliver", (dst, event))

    # ---- running -------------------------------------------------------------------------

    def run(self) -> Checker:
        c = self.cfg
        for d in self.drones.values():
            self.start(d)
            self.at(self.rng.uniform(0, c.tick_s), "tick", d.uav)
            self.at(self.rng.uniform(0, c.report_s), "report", d.uav)
        if c.crash_every_s:
            self.at(self.rng.expovariate(1 / c.crash_every_s), "crash", None)
        if c.partition_every_s:
            self.at(self.rng.expovariate(1 / c.partition_every_s), "partition", None)
        while self.heap:
            t, _, kind, data = heapq.heappop(self.heap)
            if t > c.duration_s:
                break
            self.t = t
            getattr(self, "on_" + kind)(data)
        self.check.finish(self.t, {u: d.request_t for u, d in self.drones.items() if d.core})
        self.check.messages = dict(self.messages)
        return self.check

    def start(self, d: Drone) -> None:
        # the fleet's drift bound must cover its clocks' offsets (as a real fleet configures it)
        lease = self.cfg.lease
        if lease.max_ahead_s < 2 * self.cfg.offset_s + 0.5:
            lease = dataclasses.replace(lease, max_ahead_s=2 * self.cfg.offset_s + 0.5)
        d.core = DroneCore(d.uav, self.roster, [ZONE], self.now(d), lease)
        d.request_t = None
        if not d.inside:  # else the worker is still flying out; phys_exit asks again
            self.at(self.t + self.rng.uniform(*self.cfg.idle_s), "want", (d.uav, d.cycle))

    def apply(self, d: Drone, effects: list) -> None:
        for e in effects:
            if isinstance(e, QueryVoters):
                qid, self.next_qid = self.next_qid, self.next_qid + 1
                self.queries[qid] = (d.uav, self.t + e.timeout_s)
                for v in self.roster:
                    self.send(d.uav, v, AskReceived(qid, d.uav, e.payload), "ask")
            elif isinstance(e, Reply):
                querier, until = self.queries.get(e.query_id, (None, 0.0))
                if querier is not None:
                    self.send(d.uav, querier, ("reply", until, VoteReceived(d.uav, e.payload)), "vote")
            elif isinstance(e, Publish):
                if e.key_suffix.startswith("held/"):
                    continue  # observers only: no daemon subscribes to it (see the shell)
                for v in self.roster:
                    self.send(d.uav, v, NoteReceived(d.uav, e.payload), "note")
            elif isinstance(e, Entered):
                assert d.core is not None
                d.inside, d.cycle = True, d.cycle + 1
                d.deadline_t = self.to_global(d, e.deadline_mono_s)
                req = d.core.requesters[ZONE].req
                self.check.enter(d.uav, self.t, e.epoch, req, self.minority(d.uav), self.faulty())
                d.request_t = None
                self.at(self.t + self.rng.uniform(*self.cfg.hold_s), "leave", (d.uav, d.cycle))
            elif isinstance(e, Renewed):
                d.deadline_t = self.to_global(d, e.deadline_mono_s)
            elif isinstance(e, MustExit):
                self.exit(d)
                self.at(self.t + self.rng.uniform(*self.cfg.idle_s), "want", (d.uav, d.cycle))

    def exit(self, d: Drone) -> None:
        if d.inside:
            d.inside, d.cycle = False, d.cycle + 1
            self.check.exit(d.uav, self.t, d.deadline_t)

    def minority(self, uav: int) -> bool:
        """Partitioned into a minority for longer than any vote granted before could last."""
        if self.groups is None or self.t - self.partition_since < 1.2 * self.cfg.lease.lease_s:
            return False
        side = self.groups[uav]
        return sum(1 for g in self.groups.values() if g == side) < self.quorum

    # ---- handlers --------------------------------------------------------------------------

    def on_tick(self, uav: int) -> None:
        d = self.drones[uav]
        if d.core is not None:
            self.apply(d, d.core.tick(self.now(d)))
        self.at(self.t + self.cfg.tick_s, "tick", uav)

    def on_report(self, uav: int) -> None:
        d = self.drones[uav]
        if d.core is not None and self.cfg.reports:
            stamp = d.core.hlc.now(self.now(d).wall_s).pack()
            for v in self.roster:
                self.send(uav, v, Occupancy(ZONE, uav, d.inside, stamp), "occupancy")
        self.at(self.t + self.cfg.report_s, "report", uav)

    def on_deliver(self, data: tuple[int, Any]) -> None:
        dst, event = data
        d = self.drones[dst]
        if d.core is None:
            return
        if isinstance(event, tuple):  # a reply: zenoh drops it after the get's timeout
            _, until, event = event
            if self.t > until:
                return
        if isinstance(event, Occupancy):
            d.core.handle(event, self.now(d))
            return
        self.apply(d, d.core.handle(event, self.now(d)))

    def on_want(self, data: tuple[int, int]) -> None:
        d = self.drones[data[0]]
        if d.core is None or d.inside or data[1] != d.cycle:
            return
        effects = d.core.request(ZONE, self.now(d))
        if effects:
            d.request_t = self.t
            self.check.request(d.uav, self.t, d.core.requesters[ZONE].req)
        self.apply(d, effects)

    def on_leave(self, data: tuple[int, int]) -> None:
        d = self.drones[data[0]]
        if not d.inside or data[1] != d.cycle:
            return
        self.exit(d)
        if d.core is not None:
            self.apply(d, d.core.release(ZONE, self.now(d)))
            self.at(self.t + self.rng.uniform(*self.cfg.idle_s), "want", (d.uav, d.cycle))

    def on_phys_exit(self, data: tuple[int, int]) -> None:
        d = self.drones[data[0]]
        if d.inside and data[1] == d.cycle:
            self.exit(d)
            if d.core is not None:
                self.at(self.t + self.rng.uniform(*self.cfg.idle_s), "want", (d.uav, d.cycle))

    def on_crash(self, _: None) -> None:
        if not self.faulty():
            return
        live = [d for d in self.drones.values() if d.core is not None]
        if live:
            d = self.rng.choice(live)
            d.core = None
            self.check.crash(d.uav)
            if d.inside:  # the worker flies out by its own deadline
                self.at(max(self.t, d.deadline_t - 0.01), "phys_exit", (d.uav, d.cycle))
                self.at(self.t + 2.0 * self.cfg.lease.lease_s, "clear", d.uav)
            self.at(min(self.t + self.rng.uniform(*self.cfg.down_s), self.quiet_from), "restart", d.uav)
        self.at(self.t + self.rng.expovariate(1 / self.cfg.crash_every_s), "crash", None)

    def on_restart(self, uav: int) -> None:
        d = self.drones[uav]
        if d.core is None:
            self.start(d)

    def on_clear(self, uav: int) -> None:
        """The operator clears a drone that crashed inside, once it is surely out."""
        if self.drones[uav].core is not None or self.drones[uav].inside:
            return
        payload = encode(ClearMsg(ZONE, 0, 0, 0, uav))
        for d in self.drones.values():
            if d.core is not None:
                d.core.handle(ClearReceived(payload), self.now(d))

    def on_partition(self, _: None) -> None:
        if not self.faulty():
            return
        if self.groups is None:
            uavs = self.roster[:]
            self.rng.shuffle(uavs)
            cut = self.rng.randint(1, len(uavs) - 1)
            self.groups = {u: (0 if i < cut else 1) for i, u in enumerate(uavs)}
            self.partition_since = self.t
            end = min(self.t + self.rng.uniform(*self.cfg.partition_s), self.quiet_from)
            self.at(end, "heal", None)
        self.at(self.t + self.rng.expovariate(1 / self.cfg.partition_every_s), "partition", None)

    def on_heal(self, _: None) -> None:
        self.groups = None


def run(cfg: SimConfig) -> Checker:
    return SimNet(cfg).run()
