"""The zenoh shell of the drop-zone lease: runs a :class:`DroneCore` inside the peer daemon.

It is a daemon *service* (see :class:`fleet.peer.service.Service`) and a monitor: every entry
into the core, from a zenoh callback (asks, votes, notes, the worker's requests, status
queries) or from the daemon's owner thread (ticks, occupancy, views), holds the service's lock
and runs the core's effects (replies, gets, puts) before letting go, so the core sees one event
at a time and effects leave in the order the core made them.

Why not the inbox, occupancy, and the key expressions: ``docs/zone-lease.md``, "The zone
service in the daemon".
"""

from __future__ import annotations

import itertools
import logging
import os
import threading
from collections import Counter, OrderedDict
from typing import TYPE_CHECKING, Any

import msgspec
import pymap3d
import zenoh

from fleet import log
from fleet.wire import messages as m
from fleet.wire import zone as zone_wire
from fleet.config import FleetConfig
from fleet.consensus import (
    AskReceived, ClearReceived, DroneCore, Entered, LeaseConfig, MustExit, NoteReceived, Now,
    Occupancy, Publish, QueryVoters, Renewed, Reply, VoteReceived,
)
from fleet.wire.zone import clear_of
from fleet.errors import DecodeError
from fleet.keys import Keys, parse_uav
from fleet.mavlink.state import CompactState
from fleet.peer import zconf
from fleet.peer.inbox import Item
from fleet.peer.intake import Intake
from fleet.peer.zconf import URGENT

if TYPE_CHECKING:
    from fleet.peer.daemon import Daemon

_log = log.get("fleet.consensus")
STATUS_PERIOD_S = 0.2


# A deliberately broken lease for the fault campaign's own test (tests/faults/test_campaign.py):
# with this variable set to "1" a restarted voter votes at once, forgetting the promises it
# made before its crash.  Only the environment turns it on, never a fleet file; it is logged.
UNSAFE_FORGETFUL_VOTER_ENV = "FLEET_UNSAFE_TEST_FORGETFUL_VOTER"


def lease_config(cfg: FleetConfig) -> LeaseConfig:
    lc = cfg.lease
    recover_s = None
    if os.environ.get(UNSAFE_FORGETFUL_VOTER_ENV) == "1":
        _log.error("%s=1: this voter forgets its promises on restart (UNSAFE, tests only)",
                   UNSAFE_FORGETFUL_VOTER_ENV)
        recover_s = 0.0
    return LeaseConfig(lease_s=lc.duration_s, min_enter_s=lc.enter_margin_s,
                       renew_below_s=lc.renew_before_s, recover_s=recover_s,
                       max_ahead_s=cfg.security.max_drift_ms / 1000)


def local_key(zone: str, topic: str) -> str:
    return f"local/zone/{zone}/{topic}"


OWN_QUERY = 0  # the query id of this drone's own Ask to its own voter (zenoh queries count from 1)


class ZoneService:
    tags: frozenset[str] = frozenset()  # nothing through the inbox: see the module docstring

    def __init__(self, cfg: FleetConfig, uav: int) -> None:
        self.cfg, self.uav = cfg, uav
        self.keys = Keys(cfg.fleet)
        self.zones = {z.name: z for z in cfg.zone}
        self.lease_cfg = lease_config(cfg)
        self.core: DroneCore | None = None
        self._lock = threading.RLock()  # re-entrant: a reply could come back inside a get
        self._open = False
        self._queries: dict[int, zenoh.Query] = {}  # only during _ask: its Reply's query
        self._ids = itertools.count(1)
        self._decls: list[Any] = []
        self._next_status = 0.0
        self._asked_at: dict[str, float] = {}
        self._intake = Intake(self.keys, cfg.roster, {}, _log, me=uav)
        self._cleared: OrderedDict[str, m.CommandAck] = OrderedDict()  # cmd_id -> answer
        self.d: Daemon | None = None

    # -- Service ------------------------------------------------------------------------------
    def start(self, d: "Daemon") -> None:
        self.d = d
        self.core = DroneCore(self.uav, self.cfg.roster, list(self.zones), self._now(),
                              self.lease_cfg)
        assert d.fleet is not None and d.local is not None
        f, loc, k = d.fleet, d.local, self.keys
        self._on_vote = self._entry(self._vote)  # one handler for the replies of every get
        self._open = True
        for z in self.zones:
            self._decls.append(f.declare_queryable(k.vote(z, self.uav), self._entry(self._ask)))
            self._decls.append(loc.declare_queryable(local_key(z, "status"),
                                                     self._entry(self._status_query)))
        self._decls += [
            f.declare_subscriber(f"{k.base}/zone/*/lease/*", self._entry(self._note)),
            f.declare_subscriber(k.command("zone/clear"), self._entry(self._clear)),
            loc.declare_subscriber("local/zone/*/request", self._entry(self._local)),
        ]

    def close(self) -> None:
        with self._lock:
            self._open = False  # callbacks still in flight return at once
        for dcl in reversed(self._decls):
            dcl.undeclare()
        self._decls.clear()

    def _entry(self, fn):
        """A zenoh callback that runs ``fn`` under the lock on zenoh's thread; a bug in it
        stops the daemon."""
        def cb(arg: Any) -> None:
            try:
                with self._lock:
                    if self._open:
                        fn(arg)
            except Exception as exc:  # noqa: BLE001 (reaches the owner thread, which raises)
                assert self.d is not None
                self.d.fail(exc)

        return zconf.direct(cb)

    def _now(self) -> Now:
        assert self.d is not None
        return Now(self.d.clock.monotonic(), self.d.clock.wall())

    def handle(self, item: Item, now_mono: float) -> None:
        raise AssertionError(f"zone service: no inbox items expected, got {item.tag!r}")

    # -- events from zenoh (each under the lock, on zenoh's thread) ---------------------------
    def _ask(self, q: zenoh.Query) -> None:
        assert self.core is not None
        qid = next(self._ids)
        self._queries[qid] = q
        payload = q.payload.to_bytes() if q.payload is not None else b""
        self._run(self.core.handle(AskReceived(qid, None, payload), self._now()))
        left = self._queries.pop(qid, None)
        if left is not None:
            left.drop()  # no vote for it: finalise the query at once

    def _vote(self, reply: zenoh.Reply) -> None:
        assert self.core is not None
        ok = reply.ok
        if ok is None:
            return
        sender = self._sender(str(ok.key_expr), "vote")
        if sender is not None:
            payload = ok.payload.to_bytes()
            if _log.isEnabledFor(logging.DEBUG):
                _trace_vote(sender, payload, self.uav)
            self._run(self.core.handle(VoteReceived(sender, payload), self._now()))

    def _note(self, sample: zenoh.Sample) -> None:
        assert self.core is not None
        sender = self._sender(str(sample.key_expr), "lease")
        if sender is not None:
            self._run(self.core.handle(NoteReceived(sender, sample.payload.to_bytes()),
                                       self._now()))

    def _clear(self, sample: zenoh.Sample) -> None:
        """Applied once per ``cmd_id`` and answered on this drone's ack key (every copy)."""
        assert self.core is not None and self.d is not None
        payload = sample.payload.to_bytes()
        clear = clear_of(payload)
        cid = clear.cmd_id if clear is not None else ""
        done = self._cleared.get(cid) if cid else None
        if done is not None:
            self.d._put_ack(msgspec.structs.replace(done, duplicate=True))
            return
        _log.warning("operator clear received", extra={"uav": self.uav})
        self._run(self.core.handle(ClearReceived(payload), self._now()))
        if clear is None or not cid:
            return
        ok = clear.zone in self.zones
        ack = m.CommandAck(uav=self.uav, cmd_id=cid, verb="zone_clear",
                           result="accepted" if ok else "not_applicable",
                           stamp_s=self._now().wall_s, state=self.d.compact_state().state,
                           why=(f"drone {clear.target_uav}'s claim on zone {clear.zone} ended"
                                if ok else f"no zone {clear.zone!r} here"))
        self._cleared[cid] = ack
        while len(self._cleared) > 256:
            self._cleared.popitem(last=False)
        self.d._put_ack(ack)

    def _status_query(self, q: zenoh.Query) -> None:
        zone = str(q.key_expr).split("/")[2]
        if zone in self.zones:
            q.reply(local_key(zone, "status"),
                    m.encode(self._update(zone, "status", self._now())), express=True)
        q.drop()

    # -- calls from the daemon's owner thread ---------------------------------------------------
    def tick(self, now_mono: float) -> None:
        assert self.core is not None
        with self._lock:
            now = self._now()
            self._run(self.core.tick(now))
            if now.mono_s >= self._next_status:
                self._next_status = now.mono_s + STATUS_PERIOD_S
                for zone in self.zones:
                    if self.core.status(zone, now).phase != "idle":
                        self._to_worker(self._update(zone, "status", now))

    # -- events from the daemon -----------------------------------------------------------------
    def observe_state(self, s: CompactState) -> None:
        """A compact state with a position (any drone, this one included): occupancy."""
        if self.core is None or s.lat_deg is None or s.lon_deg is None:
            return
        insides, dist = {}, {}
        for name, z in self.zones.items():
            if z.lat_deg is None or z.lon_deg is None:
                continue
            e, n, _ = pymap3d.geodetic2enu(s.lat_deg, s.lon_deg, 0.0, z.lat_deg, z.lon_deg, 0.0)
            insides[name] = (abs(e) <= z.width_m / 2 + z.margin_m
                             and abs(n) <= z.length_m / 2 + z.margin_m)
            dist[name] = e * e + n * n
        if s.state == m.MissionState.DROP and dist:
            # a dropping drone may be inside whatever its estimate says (a GPS estimate errs by
            # a metre, the margin's size): its nearest zone counts it in until it reports a
            # state past the drop, or an operator clears it
            insides[min(dist, key=dist.__getitem__)] = True
        with self._lock:
            # HLC stamps order these reports after any operator Clear (also HLC-stamped)
            stamp = self.core.hlc.now(self._now().wall_s).pack()
            for name, inside in insides.items():
                self.core.handle(Occupancy(name, s.uav, bool(inside), stamp), self._now())

    def worker_lost(self) -> None:
        if self.core is None:
            return
        with self._lock:
            for zone in self.zones:
                if self.core.status(zone, self._now()).phase != "idle":
                    _log.warning("worker lost while wanting or holding zone %s: abandoning it, "
                                 "no release (the drone may still be inside)", zone,
                                 extra={"uav": self.uav})
                self.core.abandon(zone)

    # -- internals ----------------------------------------------------------------------------
    def _local(self, sample: zenoh.Sample) -> None:
        """The worker's request or release (under the lock, on zenoh's thread)."""
        assert self.core is not None
        now = self._now()
        zone = str(sample.key_expr).split("/")[2]
        try:
            req = m.decode(sample.payload.to_bytes(), m.LeaseRequest)
        except DecodeError as exc:
            self._intake.drop("local", exc.kind, "worker", exc.detail)
            return
        if zone not in self.zones or req.action not in ("request", "release"):
            self._intake.drop("local", "bad_lease_request", "worker",
                              f"zone {zone!r}, action {req.action!r}")
            return
        self._intake.accepted["local"] += 1
        if req.action == "request":
            self._asked_at[zone] = now.mono_s  # when the request reached this daemon
            fx = self.core.request(zone, now)
        else:
            self._asked_at.pop(zone, None)
            fx = self.core.release(zone, now)
        self._run(fx)
        if req.action != "request":
            self._to_worker(self._update(zone, "status", now))
        _log.debug("worker asks to %s zone %s", req.action, zone, extra={"uav": self.uav})

    def _sender(self, key: str, family: str) -> int | None:
        parts = self.keys.parse(key)
        if len(parts) != 4 or parts[0] != "zone" or parts[2] != family:
            self._intake.drop(f"zone_{family}", "bad_key", key, "not a zone key")
            return None
        uav = parse_uav(parts[3])
        if uav is None or uav not in self.cfg.roster:
            self._intake.drop(f"zone_{family}", "unknown_uav", parts[3], "not in the roster")
            return None
        return uav

    def _run(self, effects: list) -> None:
        assert self.d is not None and self.d.fleet is not None
        f, k = self.d.fleet, self.keys
        own_asks: list[bytes] = []
        own_votes: list[bytes] = []
        for fx in effects:
            if isinstance(fx, QueryVoters):
                f.get(f"{k.base}/zone/{fx.zone}/vote/*", self._on_vote,
                      payload=fx.payload, target=zenoh.QueryTarget.ALL,
                      consolidation=zenoh.ConsolidationMode.NONE, timeout=fx.timeout_s,
                      allowed_destination=zenoh.Locality.REMOTE, **URGENT)
                own_asks.append(fx.payload)
                _log.debug("zone %s: ask", fx.zone, extra={"uav": self.uav})
            elif isinstance(fx, Reply):
                if fx.query_id == OWN_QUERY:
                    own_votes.append(fx.payload)
                    continue
                q = self._queries.pop(fx.query_id, None)
                if q is not None:
                    q.reply(k.vote(fx.zone, self.uav), fx.payload, express=True)
                    q.drop()
            elif isinstance(fx, Publish):
                f.put(f"{k.base}/zone/{fx.zone}/{fx.key_suffix}", fx.payload, **URGENT)
            elif isinstance(fx, (Entered, Renewed, MustExit)):
                event = {Entered: "entered", Renewed: "renewed", MustExit: "must_exit"}[type(fx)]
                upd = self._update(fx.zone, event, self._now(), fx.deadline_mono_s,
                                   getattr(fx, "reason", ""))
                if event == "entered" and fx.zone in self._asked_at:
                    upd = msgspec.structs.replace(upd, acquire_s=round(
                        self._now().mono_s - self._asked_at.pop(fx.zone), 6))
                self._to_worker(upd)  # first: the worker waits on it; the log line can wait
                if event != "renewed":
                    _log.info("zone %s: %s (epoch %d)", fx.zone, event, fx.epoch,
                              extra={"uav": self.uav})
        assert self.core is not None
        for payload in own_asks:  # the same Ask to this drone's own voter, in-process
            self._run(self.core.handle(AskReceived(OWN_QUERY, None, payload), self._now()))
        for vote in own_votes:  # and its vote straight back to the requester
            self._run(self.core.handle(VoteReceived(self.uav, vote), self._now()))

    def _update(self, zone: str, event: str, now: Now, deadline: float = 0.0,
                reason: str = "") -> m.LeaseUpdate:
        assert self.core is not None
        st = self.core.status(zone, now)
        if not deadline and st.holding:
            deadline = now.mono_s + st.remaining_s
        return m.LeaseUpdate(zone=zone, event=event, phase=st.phase, holding=st.holding,
                             remaining_s=round(st.remaining_s, 3), epoch=st.epoch,
                             queue_position=st.queue_position, votes=st.votes,
                             deadline_mono_s=deadline, reason=reason)

    def _to_worker(self, upd: m.LeaseUpdate) -> None:
        assert self.d is not None and self.d.local is not None
        self.d.local.put(local_key(upd.zone, "status"), m.encode(upd), **URGENT)

    def zone_views(self, now_mono: float) -> list[m.ZoneView]:
        if self.core is None:
            return []
        out = []
        with self._lock:
            now = self._now()
            for name, voter in self.core.voters.items():
                p = voter.promise
                queue = [r.uav for r, _ in sorted(voter.pending.values())]
                out.append(m.ZoneView(
                    zone=name, holder=p.req.uav if p else None,
                    holder_remaining_s=round(p.expires_mono_s - now.mono_s, 3) if p else None,
                    epoch=voter.epoch, queue=queue, mine=self.core.status(name, now).phase,
                    occupied=sorted(u for u, (inside, _) in voter.inside.items() if inside)))
        return out

    def status(self) -> dict[str, int]:
        with self._lock:
            out = self.core.statistics() if self.core else {}
            out["local.accepted"] = self._intake.accepted["local"]
            return out

    def bad_input(self) -> Counter[str]:
        with self._lock:
            return Counter(self._intake.counts)


def zone_services(cfg: FleetConfig, uav: int) -> list[ZoneService]:
    return [ZoneService(cfg, uav)] if cfg.zone else []


def _trace_vote(sender: int, payload: bytes, uav: int) -> None:
    """A vote at DEBUG (why a drone waits: ``FLEET_LOG_LEVEL=DEBUG``)."""
    try:
        v = zone_wire.decode(payload)
    except DecodeError:
        return  # the core counts and logs it
    if isinstance(v, zone_wire.Vote):
        _log.debug("zone %s: vote from %d round %d %s free in %.3f s", v.zone, sender, v.round,
                   v.reason, v.free_in_s, extra={"uav": uav})
