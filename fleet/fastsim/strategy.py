"""The fast strategy simulator: the real mission FSMs on kinematic drones in virtual time.

Each drone is stepped on its own clock: every 0.05 s (20 Hz camera and control) while picking or
at the drop zone, every 0.25 s while searching or in transit, so a mission of several minutes
takes about a second; the full-stack preset's camera runs at its own frame rate and latency
(:meth:`Sim._camera`).  Strategies:

* ``riscuer``: the paper - static partitions, pick at once, return and resume, home when done;
* ``scan-first``: everyone scans its partition without picking, then the sighted discs (merged
  across drones) are shared out greedily by estimated cost and collected by spot searches;
* ``shared``: the worker's own sharing shell (:class:`fleet.worker.sharing.WorkSharing`, its
  pure loss, rejoin and minority rules of :mod:`fleet.worker.sharing_rules`, given the
  simulated ``now``) over :mod:`fleet.fastsim.simworker`'s in-process daemon link;
  who picks a disc seen is :mod:`fleet.mission.discs`' decision;
* ``oracle``: a lower bound - every disc's position known at the start, assigned and ordered by
  :mod:`fleet.mission.oracle`, collected by spot searches, no scan.

The lease is the real lease core (:mod:`fleet.fastsim.lease_net`), with the fleet file's
timing.  A drone only picks the discs the worker would (its partition for ``riscuer``,
``WorkSharing.mine`` for ``shared``).  Pick, detection and wind figures: :mod:`simkin`.
:meth:`Sim.settle` delivers what is still on the bus (for tests).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import msgspec

from fleet.config import Lease
from fleet.fastsim import simkin
from fleet.mission import discs, fsm, oracle
from fleet.mission.commands import (GotoEnu, Inputs, Land, Picked, Release, ReleaseLease,
                                    RenewLease, RequestLease, Sighting, StateChanged, WorkUpdate)
from fleet.mission.errors import MissionError
from fleet.fastsim.lease_net import CoreLease, zone_inside
from fleet.mission.plan import Plan, mission_config
from fleet.mission.shared_work import spot_lane
from fleet.mission.claims import Send, SharingCore
from fleet.fastsim.simworker import Fleet, LinkTiming, SimLink
from fleet.worker.perception import partition_test
from fleet.worker.sharing import WorkSharing
from fleet.worker.trim import WindTrim

STRATEGIES = ("riscuer", "scan-first", "shared", "oracle")
FINE = {"picking", "drop", "waiting", "hold"}
MINE_REUSE_M = 0.3


@dataclass
class Agent:
    uav: int
    cfg: fsm.MissionConfig
    state: fsm.MissionState
    drone: simkin.Drone
    t_next: float = 0.0
    work: WorkUpdate | None = None
    ws: WorkSharing | None = None
    link: SimLink | None = None
    mine: object = None
    mine_cache: tuple | None = None
    # the camera (SimParams.frame_period_s, frame_latency_s): frames captured, not yet seen,
    # as (capture_s, fix or None); the newest seen one, which the worker repeats until the next
    frames: list = field(default_factory=list)
    seen_frame: tuple = (None, ())
    next_frame_s: float = 0.0

    @property
    def core(self) -> SharingCore | None:
        return self.ws.core if self.ws is not None else None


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
    all_delivered_s: float | None = None  # when the last disc was released in the zone
    # (seconds from "object seen" to the grasp, descents) of every pick that held
    pick_steps: tuple[tuple[float, int], ...] = ()
    descents: int = 0  # every descent, of picks held and failed

    @property
    def all_delivered(self) -> bool:
        return self.delivered == self.discs


def worker_config(plan: Plan, uav: int, lc: Lease = Lease(), layered: bool = False
                  ) -> fsm.MissionConfig:
    """The mission FSM's configuration as ``fleet worker`` builds it (the fleet file's lease;
    ``layered``: each drone at its own altitude, as the worker flies)."""
    return msgspec.structs.replace(mission_config(plan, uav, layered), enter_margin_s=lc.enter_margin_s,
                                   renew_below_s=lc.renew_before_s, exit_margin_s=0.3)


class Sim:
    def __init__(self, plan: Plan, strategy: str, seed: int, n_discs: int = 6,
                 lose_at_s: float | None = None, lose_uav: int | None = None,
                 params: simkin.SimParams = simkin.SimParams(), max_time_s: float = 2400.0,
                 timing: LinkTiming = LinkTiming(), go_home_at_s: float | None = None,
                 go_home_uav: int | None = None, layout: list[tuple[float, float]] | None = None,
                 pick_now_within_m: float = discs.PICK_NOW_WITHIN_M,
                 home_when_delivered: bool = False, layered: bool = False,
                 start_s: float = 0.0) -> None:
        if strategy not in STRATEGIES:
            raise MissionError(f"unknown strategy {strategy!r}; expected one of {', '.join(STRATEGIES)}")
        self.plan, self.strategy, self.p = plan, strategy, params
        self.rng = random.Random(seed)
        if layout is None:
            self.discs = simkin.place_discs(random.Random(seed * 7919 + 1), n_discs, plan.field.area,
                                            plan.field.drop_zone)
        else:
            self.discs = [simkin.Disc(i, x, y) for i, (x, y) in enumerate(layout)]
        self.zone = plan.field.drop_zone.bounds
        self.max_time_s = max_time_s
        self.lose_at_s, self.lose_uav = lose_at_s, lose_uav
        self.go_home_at_s, self.go_home_uav = go_home_at_s, go_home_uav
        ids = [u.uav for u in plan.uavs]
        self.fleet = Fleet(ids, timing)
        in_zone = zone_inside(self.zone)
        self.lease = CoreLease(ids, random.Random(seed * 104729 + 3),
                               lambda u: self.by_uav[u].drone.alive and in_zone(self.by_uav[u].drone.pos))
        # the operator of ``fleet sim mission``: go_home to all once every disc is delivered
        self.home_when_delivered = home_when_delivered
        self.all_delivered_s: float | None = None
        self.sightings: list[list[float]] = []  # x, y, count (scan-first)
        self.assigned = False
        self.now = 0.0
        self.steps = 0
        self.pick_since: dict[int, float] = {}
        self.pick_steps: list[tuple[float, int]] = []
        self.descents = 0
        self.overlap_s = 0.0
        self.ungranted_s = 0.0
        self.agents: list[Agent] = []
        to = random.Random(seed * 7 + 5).uniform(0.0, 2.0 * math.pi)  # where the wind blows
        wind = (params.wind_m_s * math.sin(to), params.wind_m_s * math.cos(to))
        assign = {}
        if strategy == "oracle":  # it knows the loss too: the lost drone is given nothing
            assign = oracle.assign(plan, [(d.x_m, d.y_m) for d in self.discs],
                                   without=lose_uav if lose_at_s is not None else None)
        for k, u in enumerate(plan.uavs):
            cfg = worker_config(plan, u.uav, layered=layered)
            lanes = u.lanes
            if strategy == "oracle":
                lanes = tuple(spot_lane(-1000 - j, xy) for j, xy in enumerate(assign.get(u.uav, [])))
            st = fsm.initial(lanes, pick_on_sight=strategy != "scan-first")
            drone = simkin.Drone(u.uav, [u.home_xy[0], u.home_xy[1], 0.0], wind=wind,
                                 trim=WindTrim() if params.trim else None)
            simkin.start_bias(drone, params, random.Random(seed * 613 + 11 * u.uav))
            a = Agent(u.uav, cfg, st, drone, t_next=start_s)  # on the ground until start_s
            if strategy == "shared":
                a.link = SimLink(u.uav, self.fleet, view_phase_s=0.17 * k)
                a.ws = WorkSharing(u.uav, plan, ids, a.link, cfg, hand_over_beyond_m=pick_now_within_m)
                a.mine = a.ws.mine
            elif strategy == "riscuer":
                a.mine = partition_test(u.partition)  # the worker's static rule
            self.agents.append(a)
        self.by_uav = {a.uav: a for a in self.agents}

    # ------------------------------------------------------------------------------------
    def run(self) -> Result:
        while True:
            live = [a for a in self.agents if a.drone.alive and a.state.mode != "done"]
            if not live:
                break
            a = min(live, key=lambda x: x.t_next)
            self.now = self.fleet.now = a.t_next
            if self.now > self.max_time_s:
                break
            if self.lose_at_s is not None and self.now >= self.lose_at_s:
                self._lose(self.lose_uav)
                self.lose_at_s = None
                continue
            self._step(a)
        done = all(a.state.mode == "done" or not a.drone.alive for a in self.agents)
        delivered = sum(d.delivered for d in self.discs)
        return Result(min(self.now, self.max_time_s), delivered, len(self.discs), done,
                      self.overlap_s, self.ungranted_s, self.lease.grants, self.steps,
                      self.all_delivered_s, tuple(self.pick_steps), self.descents)

    def settle(self) -> None:
        """Deliver everything still on the bus, in time order, to every drone still up (its
        FSM is not stepped), until nothing is left: the state the protocol converges to."""
        bus = self.fleet.bus
        while bus:
            self.now = self.fleet.now = max(self.now, min(m[0] for m in bus))
            for a in self.agents:
                if a.drone.alive and a.link is not None:
                    for msg in a.link.work_nowait():
                        for e in a.ws.core.receive(msg, self.now):
                            if isinstance(e, Send):
                                a.link.put_work(e.msg)
            bus[:] = [m for m in bus if self.fleet.alive(m[1])]

    def _lose(self, uav: int | None) -> None:
        a = self.by_uav.get(uav)
        if a is None or not a.drone.alive:
            return
        self.lease.advance(self.now)
        self.lease.lose(uav)  # while its position is still known (inside the zone or not)
        a.drone.alive = False
        if a.drone.holding is not None:
            simkin.release(a.drone, in_zone=False)  # falls where the drone went down
        self.fleet.lost_at_s[uav] = self.now

    def _inputs(self, a: Agent) -> Inputs:
        d = a.drone
        fixes, fix_s = self._camera(a)
        # perception's filter (fleet.worker.perception.choose): the first this drone's to pick
        obj = next((f for f in fixes if (a.mine is None or self._mine(a, f))
                    and not fsm.leaves(a.state, f, a.cfg)), None)
        more = delegate = False
        w, a.work = a.work, None
        if a.ws is not None:
            w, more, delegate = a.ws.inputs(a.state, d.pos, self.now)
        elif self.strategy == "scan-first":
            more = not self.assigned
        battery = 1.0 - d.flown_s / self.p.battery_s
        home = (self.go_home_at_s is not None and a.uav == self.go_home_uav and self.now >= self.go_home_at_s
                or self.home_when_delivered and self.all_delivered_s is not None)
        return Inputs((d.pos[0], d.pos[1], d.pos[2]), (d.vel[0], d.vel[1], d.vel[2]),
                      landed=d.landed, battery_frac=battery, seen=obj is not None, object_xy=obj,
                      fix_s=fix_s if obj is not None else None,
                      gripper_picked=d.holding is not None,
                      lease=self.lease.status(a.uav, self.now), work=w, more_work_expected=more,
                      delegate=delegate, operator="go_home" if home else None,
                      drop_xy=a.cfg.drop_xy)  # the zone always in sight (simkin.Drone.bias)

    def _camera(self, a: Agent):
        """The fixes of the frame the FSM has now, and its capture instant: with ``frame_period_s`` 0, a frame
        captured at every step and seen at once; else frames at that period, each seen
        ``frame_latency_s`` after its capture, the newest repeated until the next is seen."""
        p = self.p
        if p.frame_period_s <= 0.0:
            return simkin.detect(a.drone, self.discs, p, self.rng), None
        if self.now >= a.next_frame_s:
            a.frames.append((self.now, simkin.detect(a.drone, self.discs, p, self.rng)))
            a.next_frame_s = max(a.next_frame_s + p.frame_period_s, self.now)
        while a.frames and a.frames[0][0] + p.frame_latency_s <= self.now + 1e-9:
            a.seen_frame = a.frames.pop(0)
        capture_s, obj = a.seen_frame
        return obj, capture_s

    def _mine(self, a: Agent, obj) -> bool:
        """``a.mine`` (perception's filter), asked again only when the estimate moves more than
        ``MINE_REUSE_M`` or the drone's work changed: the worker's nearest-lane search is the
        simulator's most costly call, and at 20 Hz over one disc it answers the same."""
        key = (a.core.version, len(a.core.done)) if a.core is not None else None
        c = a.mine_cache
        if c is None or c[0] != key:
            c = a.mine_cache = (key, [])
        for xy, verdict in c[1]:
            if math.dist(xy, obj) < MINE_REUSE_M:
                return verdict
        verdict = bool(a.mine(*obj))
        c[1][:] = c[1][-3:] + [(obj, verdict)]  # the few discs in view
        return verdict

    def _step(self, a: Agent) -> None:
        self.steps += 1
        d = a.drone
        a.state, cmds = fsm.step(a.state, self._inputs(a), self.now, a.cfg)
        for c in cmds:
            self._apply(a, c)
        if a.ws is not None:
            a.ws.commands(cmds, self.now, a.state)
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
            if self.all_delivered_s is None and all(x.delivered for x in self.discs):
                self.all_delivered_s = self.now
        elif isinstance(c, (RequestLease, RenewLease)):
            self.lease.request(a.uav, self.now)  # the daemon renews on its own
        elif isinstance(c, ReleaseLease):
            self.lease.release(a.uav, self.now)
        elif isinstance(c, Sighting) and self.strategy == "scan-first" and not self.assigned:
            self._sighted(c.x_m, c.y_m)
        elif isinstance(c, StateChanged):
            if c.new == "picking":
                self.pick_since[a.uav] = self.now
            elif c.old == "picking" and c.reason.startswith("pick failed after "):
                self.descents += int(c.reason.split()[3])
        elif isinstance(c, Picked):
            self.pick_steps.append((round(self.now - self.pick_since.get(a.uav, self.now), 2),
                                    c.attempts))
            self.descents += c.attempts

    def _in_zone(self, d: simkin.Drone) -> bool:
        x0, y0, x1, y1 = self.zone
        return x0 <= d.pos[0] <= x1 and y0 <= d.pos[1] <= y1

    def _count_overlap(self, dt: float) -> None:
        inside = [b for b in self.agents if b.drone.alive and b.drone.pos[2] > 0.05
                  and self._in_zone(b.drone)]
        if len(inside) > 1:
            self.overlap_s += dt
        holder = self.lease.holder
        if any(b.uav != holder for b in inside):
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
