"""The fast strategy simulator: the real mission FSMs on kinematic drones in virtual time.

Each drone is stepped on its own clock: every 0.05 s (20 Hz camera and control) while picking or
at the drop zone, every 0.25 s while searching or in transit, so a mission of several minutes
takes well under a second.  Strategies:

* ``riscuer``: the paper - static partitions, pick at once, return and resume, home when done;
* ``scan-first``: everyone scans its partition without picking, then the sighted discs (merged
  across drones) are shared out greedily by estimated cost and collected by spot searches;
* ``shared``: :mod:`fleet.mission.sharing` over an in-process bus.  A disc seen further than
  ``pick_now_within_m`` from the drop zone becomes a spot lane at the end of the finder's list
  (closer ones are picked at once); drones with nothing left claim spots first, then the tail of
  the lanes of the drone expected to finish last; a lost drone's lanes are adopted, and a drone
  that heads home (``go_home_at_s``: an operator's go-home, or its area done) retires and hands
  back what it holds.  :meth:`Sim.settle` delivers what is still on the bus (for tests).

The lease is the in-process first-come-first-served :class:`~fleet.mission.lease.FcfsMutex`.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from fleet.mission import fsm, simkin
from fleet.mission.commands import (Delivered, GotoEnu, HandOver, Inputs, Land, LaneDone, Picked, Release,
                                    ReleaseLease, RenewLease, RequestLease, Sighting, WorkUpdate)
from fleet.mission.errors import MissionError
from fleet.mission.lease import FcfsMutex
from fleet.mission.plan import Plan, mission_config
from fleet.mission.shared_work import RETIRED, SharedWork, busy_s, sharing_inputs, spot_lane
from fleet.mission.sharing import Send, SharingCore, Work

STRATEGIES = ("riscuer", "scan-first", "shared")
FINE = {"picking", "drop", "waiting", "hold"}


@dataclass
class Agent:
    uav: int
    cfg: fsm.MissionConfig
    state: fsm.MissionState
    drone: simkin.Drone
    t_next: float = 0.0
    work: WorkUpdate | None = None
    core: SharingCore | None = None
    shared: SharedWork | None = None
    last_report_s: float = -1e9


@dataclass
class Result:
    time_s: float
    delivered: int
    discs: int
    completed: bool
    zone_overlap_s: float
    ungranted_s: float
    lease_grants: int
    steps: int

    @property
    def all_delivered(self) -> bool:
        return self.delivered == self.discs


class Sim:
    def __init__(self, plan: Plan, strategy: str, seed: int, n_discs: int = 6,
                 lose_at_s: float | None = None, lose_uav: int | None = None,
                 params: simkin.SimParams = simkin.SimParams(), max_time_s: float = 2400.0,
                 bus_delay_s: float = 0.05, lost_after_s: float = 3.0, hand_over: bool = True,
                 pick_now_within_m: float = 20.0, go_home_at_s: float | None = None,
                 go_home_uav: int | None = None) -> None:
        if strategy not in STRATEGIES:
            raise MissionError(f"unknown strategy {strategy!r}; expected one of {', '.join(STRATEGIES)}")
        self.plan, self.strategy, self.p = plan, strategy, params
        self.rng = random.Random(seed)
        layout = random.Random(seed * 7919 + 1)
        self.discs = simkin.place_discs(layout, n_discs, plan.field.area, plan.field.drop_zone)
        self.zone = plan.field.drop_zone.bounds
        self.mutex = FcfsMutex()
        self.max_time_s = max_time_s
        self.lose_at_s, self.lose_uav = lose_at_s, lose_uav
        self.go_home_at_s, self.go_home_uav = go_home_at_s, go_home_uav
        self.bus: list[tuple[float, int, object]] = []
        self.bus_delay_s, self.lost_after_s = bus_delay_s, lost_after_s
        self.hand_over = hand_over  # shared: leave discs seen as spot lanes (claimable) ...
        self.pick_now_within_m = pick_now_within_m  # ... unless this close to the drop zone
        self.sightings: list[list[float]] = []  # x, y, count (scan-first)
        self.assigned = False
        self.now = 0.0
        self.steps = 0
        self.overlap_s = 0.0
        self.ungranted_s = 0.0
        lanes_of, ends = sharing_inputs(plan)
        self.agents: list[Agent] = []
        for u in plan.uavs:
            cfg = mission_config(plan, u.uav)
            st = fsm.initial(u.lanes, pick_on_sight=strategy != "scan-first")
            core = (SharingCore(u.uav, lanes_of, ends, speed_m_s=plan.field.mission.speed_m_s)
                    if strategy == "shared" else None)
            drone = simkin.Drone(u.uav, [u.home_xy[0], u.home_xy[1], 0.0])
            self.agents.append(Agent(u.uav, cfg, st, drone, core=core,
                                     shared=SharedWork(plan, core) if core else None))

    # ------------------------------------------------------------------------------------
    def run(self) -> Result:
        while True:
            live = [a for a in self.agents if a.drone.alive and a.state.mode != "done"]
            if not live:
                break
            a = min(live, key=lambda x: x.t_next)
            self.now = a.t_next
            if self.now > self.max_time_s:
                break
            if self.lose_at_s is not None and self.now >= self.lose_at_s:
                self._lose(self.lose_uav)
                self.lose_at_s = None
                continue
            self._deliver(a)
            self._step(a)
        done = all(a.state.mode == "done" or not a.drone.alive for a in self.agents)
        delivered = sum(d.delivered for d in self.discs)
        return Result(min(self.now, self.max_time_s), delivered, len(self.discs), done,
                      self.overlap_s, self.ungranted_s, self.mutex.grants, self.steps)

    def settle(self) -> None:
        """Deliver everything still on the bus, in time order, to every drone still up (its
        FSM is not stepped), until nothing is left: the state the protocol converges to."""
        while self.bus:
            self.now = max(self.now, min(m[0] for m in self.bus))
            for a in self.agents:
                if a.drone.alive and a.core is not None:
                    self._deliver(a)
            self.bus = [m for m in self.bus if any(a.uav == m[1] and a.drone.alive for a in self.agents)]

    def _lose(self, uav: int | None) -> None:
        for a in self.agents:
            if a.uav == uav and a.drone.alive:
                a.drone.alive = False
                if a.drone.holding is not None:
                    simkin.release(a.drone, in_zone=False)  # falls where the drone went down
                for b in self.agents:
                    if b is not a and b.core is not None:
                        self.bus.append((self.now + self.lost_after_s, b.uav, ("lost", uav)))

    def _deliver(self, a: Agent) -> None:
        if not self.bus:
            return
        due = [m for m in self.bus if m[1] == a.uav and m[0] <= self.now]
        if not due:
            return
        self.bus = [m for m in self.bus if not (m[1] == a.uav and m[0] <= self.now)]
        for _t, _dst, msg in sorted(due, key=lambda m: m[0]):
            if isinstance(msg, tuple):
                self._effects(a, a.core.peer_lost(msg[1], self.now))
            else:
                self._effects(a, a.core.receive(msg, self.now))

    def _effects(self, a: Agent, effects) -> None:
        for e in effects:
            if isinstance(e, Send):
                for b in self.agents:
                    if b is not a and b.drone.alive:
                        self.bus.append((self.now + self.bus_delay_s, b.uav, e.msg))
            elif isinstance(e, Work) and a.shared is not None:
                a.work = a.shared.update(e)

    def _inputs(self, a: Agent) -> Inputs:
        d = a.drone
        obj = simkin.detect(d, self.discs, self.p, self.rng)
        more = delegate = False
        if a.core is not None:
            more = a.core.more_work_expected()
            far = math.dist((d.pos[0], d.pos[1]), self.plan.drop_xy) > self.pick_now_within_m
            delegate = self.hand_over and far
        elif self.strategy == "scan-first":
            more = not self.assigned
        w, a.work = a.work, None
        battery = 1.0 - d.flown_s / self.p.battery_s
        home = self.go_home_at_s is not None and a.uav == self.go_home_uav and self.now >= self.go_home_at_s
        return Inputs((d.pos[0], d.pos[1], d.pos[2]), (d.vel[0], d.vel[1], d.vel[2]),
                      landed=d.landed, battery_frac=battery, seen=obj is not None, object_xy=obj,
                      gripper_picked=d.holding is not None,
                      lease=self.mutex.status(a.uav, self.now), work=w, more_work_expected=more,
                      delegate=delegate, operator="go_home" if home else None)

    def _step(self, a: Agent) -> None:
        self.steps += 1
        d = a.drone
        a.state, cmds = fsm.step(a.state, self._inputs(a), self.now, a.cfg)
        for c in cmds:
            self._apply(a, c)
        if a.core is not None and a.state.mode in RETIRED and not a.core.retired:
            self._effects(a, a.core.retire(self.now))
        if a.core is not None and self.now - a.last_report_s >= 1.0:
            a.last_report_s = self.now
            self._effects(a, a.core.report((d.pos[0], d.pos[1]), d.holding is not None, self.now,
                                           busy_s(a.state, (d.pos[0], d.pos[1]), a.cfg)))
        if self.strategy == "scan-first" and not self.assigned:
            self._maybe_assign()
        dt = 0.05 if a.state.mode in FINE else 0.25
        simkin.move(d, dt, self.p, self.rng)
        simkin.touch(d, self.discs, self.p, self.rng)
        self._count_overlap(dt)
        a.t_next = self.now + dt

    def _apply(self, a: Agent, c) -> None:
        d = a.drone
        if isinstance(c, GotoEnu):
            d.target, d.speed_m_s, d.landing = (c.x_m, c.y_m, c.z_m), c.speed_m_s, False
        elif isinstance(c, Land):
            d.landing = True
        elif isinstance(c, Release):
            simkin.release(d, self._in_zone(d))
        elif isinstance(c, RequestLease):
            self.mutex.request(a.uav, self.now)
        elif isinstance(c, RenewLease):
            self.mutex.renew(a.uav, self.now)
        elif isinstance(c, ReleaseLease):
            self.mutex.release(a.uav, self.now)
        elif isinstance(c, (LaneDone, HandOver)) and a.shared is not None:
            self._effects(a, a.shared.command(c, self.now))
        elif isinstance(c, Sighting) and self.strategy == "scan-first" and not self.assigned:
            self._sighted(c.x_m, c.y_m)
        elif isinstance(c, (Picked, Delivered)):
            pass

    def _in_zone(self, d: simkin.Drone) -> bool:
        x0, y0, x1, y1 = self.zone
        return x0 <= d.pos[0] <= x1 and y0 <= d.pos[1] <= y1

    def _count_overlap(self, dt: float) -> None:
        inside = [b for b in self.agents if b.drone.alive and b.drone.pos[2] > 0.05
                  and self._in_zone(b.drone)]
        if len(inside) > 1:
            self.overlap_s += dt
        if any(b.uav != self.mutex.holder for b in inside):
            self.ungranted_s += dt  # in the zone without holding the lease

    # ---- scan-first ---------------------------------------------------------------------
    def _sighted(self, x: float, y: float) -> None:
        for s in self.sightings:
            if math.hypot(s[0] - x, s[1] - y) < 1.5:
                s[2] += 1
                s[0] += (x - s[0]) / s[2]
                s[1] += (y - s[1]) / s[2]
                return
        self.sightings.append([x, y, 1])

    def _maybe_assign(self) -> None:
        live = [a for a in self.agents if a.drone.alive]
        if not all(a.state.mode == "await_work" for a in live):
            return
        self.assigned = True
        load = {a.uav: 0.0 for a in live}
        spots: dict[int, list[tuple[float, float]]] = {a.uav: [] for a in live}
        pos = {a.uav: (a.drone.pos[0], a.drone.pos[1]) for a in live}
        drop = self.plan.drop_xy
        objs = sorted(self.sightings, key=lambda s: -math.dist((s[0], s[1]), drop))
        for s in objs:
            xy = (s[0], s[1])
            u = min(load, key=lambda k: (load[k] + math.dist(pos[k], xy) + math.dist(xy, drop), k))
            load[u] += math.dist(pos[u], xy) + math.dist(xy, drop) + 30.0
            pos[u] = drop
            spots[u].append(xy)
        for a in live:
            lanes = tuple(spot_lane(-1000 - k, s) for k, s in enumerate(spots[a.uav]))
            a.work = WorkUpdate(lanes, pick_on_sight=True)
