"""The peer daemon: a drone's only face to the fleet network.

It declares the drone's liveliness token, publishes the compact state (10 Hz) and telemetry
(2 Hz), keeps the fleet view, answers view queries, mirrors its worker's liveliness, hosts the
services that plug into it (the drop-zone lease) and serves the worker over the local interface
(:mod:`fleet.peer.local`).  One owner thread (the caller of :meth:`Daemon.run`) handles the
inbox and the timers; direct callbacks (:func:`fleet.peer.zconf.direct`) only offer to the inbox,
except two: the compact states' (verified into a slot per drone: :mod:`fleet.peer.latest`) and
the drop-zone lease's (its core, under its own lock: :mod:`fleet.peer.zone`).  In a fleet of
``rates.batch_from`` drones or more the other drones' ``uav/*/*`` samples have no callback: they
wait in zenoh's FIFO until the owner drains them (:func:`fleet.peer.offers.queued`).
"""

from __future__ import annotations

import threading
from collections import Counter
from typing import Any, Callable

import zenoh

from fleet import log
from fleet.wire import messages as m
from fleet.clock import Clock, SystemClock
from fleet.config import FleetConfig
from fleet.errors import DecodeError, LinkError
from fleet.keys import Keys, LocalKeys, parse_uav
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.peer import zconf
from fleet.peer.commands import CommandDesk
from fleet.peer.offers import drain, query_offer, queued, sample_offer, token_offer, uav_offer
from fleet.peer.inbox import Inbox, Item
from fleet.peer.intake import Accepted, Intake
from fleet.peer.latest import LatestStates
from fleet.peer.service import Service
from fleet.peer.view import View
from fleet.trust.files import StampFile, private_socket_dir, signing_keys
from fleet.trust.zsec import Role

_log = log.get("fleet.peer")


class Daemon:
    def __init__(self, cfg: FleetConfig, uav: int, clock: Clock | None = None,
                 services: list[Service] | None = None) -> None:
        self.cfg, self.uav = cfg, uav
        self.member = cfg.member(uav)
        self.session = cfg.uav_session(uav)  # mode and endpoints: a mesh peer or via a router
        self.clock = clock or SystemClock()
        self.keys = Keys(cfg.fleet)
        self.inbox = Inbox()
        self.view = View(cfg.roster, cfg.status.stale_after_s)
        self.signing_keys = signing_keys(cfg)  # every drone's (verify), this drone's signs
        ahead_s = cfg.security.max_drift_ms / 1000
        self.intake = Intake(self.keys, cfg.roster, self.signing_keys, _log, me=uav,
                             max_ahead_s=ahead_s)
        self.latest = LatestStates(self.keys, cfg.roster, self.signing_keys, _log, uav,
                                   self.clock.wall, self.clock.monotonic, ahead_s)
        self.services = list(services or [])
        # uav/* families beyond state and telemetry -> the service that takes them (its start()
        # registers here, e.g. "work": fleet.peer.work.WorkRelay)
        self.families: dict[str, Callable[[Accepted, float], None]] = {}
        self._stamps = StampFile(cfg, uav)
        self._encoder = StateEncoder(uav, self.signing_keys[uav], self.clock.wall(),
                                     self._stamps.load())
        self.report: m.WorkerReport | None = None
        self.delivered_before = 0  # by this drone's earlier workers (a restart counts from 0)
        self.worker_alive = False
        self.worker_attaches = 0  # since the daemon started; more than one: a worker restarted
        self.worker_attached_mono = 0.0
        self.worker_detached_s = 0.0  # before the current attachment (0.0: the first)
        self._worker_lost_mono: float | None = None
        self.started_mono = self.clock.monotonic()
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self._decls: list[Any] = []
        self._worker_token: zenoh.LivelinessToken | None = None
        self._uav_sub: zenoh.Subscriber | None = None  # the peers' uav/*/* (offers.queued)
        self.fleet: zenoh.Session | None = None
        self.local: zenoh.Session | None = None
        self.commands = CommandDesk(uav, self._put_ack, self._put_command, self.clock.wall)
        self.sent: Counter[str] = Counter()  # puts on the fleet network per family

    # -- life cycle -------------------------------------------------------------------------
    def open(self) -> None:
        cfg, k, inbox = self.cfg, self.keys, self.inbox
        private_socket_dir(cfg.local_endpoint(self.uav))
        try:
            self.fleet = zenoh.open(zconf.session_config(cfg, Role.uav(self.uav), self.session))
            self.local = zenoh.open(zconf.local_config(cfg.local_endpoint(self.uav),
                                                       listen=True))
        except zenoh.ZError as exc:
            s = self.session
            raise LinkError(f"cannot open the zenoh sessions of drone {self.uav} ({s.mode}, "
                            f"listen {s.listen}, connect {s.connect}, local "
                            f"{cfg.local_endpoint(self.uav)}): {exc}") from None
        f, loc = self.fleet, self.local
        remote, n = zenoh.Locality.REMOTE, len(cfg.roster)
        self._uav_sub = (queued(f, k.uav_all("*"), 32 * n + 256)  # 3.2 s of the fleet's states
                         if n >= cfg.rates.batch_from else None)
        peers = self._uav_sub if self._uav_sub is not None else f.declare_subscriber(
            k.uav_all("*"), uav_offer(inbox, self.latest), allowed_origin=remote)
        # Remote destinations only (`uav/*/*` takes remote samples only; local costs ~40 us more)
        self._state_pub = f.declare_publisher(
            k.uav(self.uav, "state"), congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.DATA_HIGH, express=True, allowed_destination=remote)
        self._telemetry_pub = f.declare_publisher(k.uav(self.uav, "telemetry"),
                                                  allowed_destination=remote)
        self._decls += [
            self._state_pub, self._telemetry_pub, peers,
            f.declare_subscriber(k.command("*"), sample_offer(inbox, "command")),
            f.liveliness().declare_subscriber(k.alive_all(), token_offer(inbox, "alive"),
                                              history=True),
            f.declare_queryable(k.uav(self.uav, "view"), query_offer(inbox, "view_query")),
            loc.declare_subscriber(LocalKeys.REPORT, sample_offer(inbox, "report")),
            loc.declare_subscriber(LocalKeys.EVENT, sample_offer(inbox, "worker_event")),
            loc.declare_subscriber(LocalKeys.ACK, sample_offer(inbox, "worker_ack")),
            loc.liveliness().declare_subscriber(LocalKeys.WORKER_ALIVE,
                                                token_offer(inbox, "worker_alive"), history=True),
            loc.declare_queryable(LocalKeys.VIEW, query_offer(inbox, "local_view_query")),
        ]
        self._token = f.liveliness().declare_token(k.alive(self.uav))
        self._local_token = loc.liveliness().declare_token(LocalKeys.DAEMON_ALIVE)
        for svc in self.services:
            svc.start(self)
        _log.info("peer daemon up: fleet %s, %s, listen %s, connect %s, local %s", cfg.fleet,
                  self.session.mode, self.session.listen, self.session.connect,
                  cfg.local_endpoint(self.uav),
                  extra={"uav": self.uav})

    def stop(self) -> None:
        """Ask :meth:`run` to return; safe from a signal handler or another thread."""
        self._stop.set()
        self.inbox.offer_stop()

    def fail(self, exc: BaseException) -> None:
        """A service's callback thread hit a bug: stop, and have :meth:`run` raise it (STYLE
        point 10: a crashed thread stops the process)."""
        _log.error("%s in a zenoh callback: stopping", type(exc).__name__, exc_info=exc,
                   extra={"uav": self.uav})
        if self._failure is None:
            self._failure = exc
        self.stop()

    def close(self) -> None:
        for svc in reversed(self.services):
            svc.close()
        for tok in (self._worker_token, getattr(self, "_token", None),
                    getattr(self, "_local_token", None)):
            if tok is not None:
                tok.undeclare()
        for d in reversed(self._decls):
            d.undeclare()
        self._decls.clear()
        for s in (self.local, self.fleet):
            if s is not None:
                s.close()
        self._stamps.close(self._encoder.timestamp)
        _log.info("peer daemon down", extra={"uav": self.uav})

    # -- the owner loop -----------------------------------------------------------------------
    def run(self) -> int:
        rates = self.cfg.rates
        periods = {"state": 1 / rates.state_hz, "telemetry": 1 / rates.telemetry_hz,
                   "local_view": 1 / rates.local_view_hz, "services": 0.02}
        due = dict.fromkeys(periods, self.clock.monotonic())
        while not self._stop.is_set():
            now = self.clock.monotonic()
            for name, t in due.items():
                if now >= t:
                    self._periodic(name, now)
                    due[name] = max(t + periods[name], now)
            item = self.inbox.wait_get(min(due.values()) - self.clock.monotonic())
            if item is not None:
                self.dispatch(item)
                # drain what is already there before looking at the timers again
                for _ in range(256):
                    item = self.inbox.wait_get(0)
                    if item is None:
                        break
                    self.dispatch(item)
        if self._failure is not None:
            raise self._failure
        return 0

    def _periodic(self, name: str, now: float) -> None:
        if name == "state":
            self._state_pub.put(self._encoder.encode(self.compact_state(), self.clock.wall()))
            self.sent["state"] += 1
        elif name == "telemetry":
            self._telemetry_pub.put(m.encode(self.telemetry(now)))
            self.sent["telemetry"] += 1
            # the last signing stamp: a restart whose clock went back starts past it (StampFile)
            self._stamps.save(self._encoder.timestamp)
        elif name == "local_view":
            assert self.local is not None
            self.local.put(LocalKeys.VIEW, m.encode(self.fleet_view(now)))
        else:
            self.take_states()
            for item in self.inbox.take_lazy():  # the peers' telemetry (offered lazily)
                self.dispatch(item)
            for svc in self.services:
                svc.tick(now)
            self.commands.tick(now, self.compact_state().state)

    def take_states(self, limit: int = 4096) -> None:
        """The peers' queued samples taken, the fresh states to the view and services (owner)."""
        if self._uav_sub is not None:  # a big fleet's (offers.queued); else nothing to take
            now = self.clock.monotonic()
            for key, payload in drain(self._uav_sub, limit):
                if key.endswith("/state"):
                    self.latest.offer(key, payload)
                else:
                    self._on_uav(Item("uav", key, payload, now), now)
        for s, t_mono in self.latest.take_nowait():
            self.view.on_state(s, t_mono)
            for svc in self.services:
                svc.observe_state(s)

    def dispatch(self, item: Item) -> None:
        self.take_states()  # states that came before this item are seen before it
        now = self.clock.monotonic()
        handler = _HANDLERS.get(item.tag)
        if handler is not None:
            getattr(self, handler)(item, now)
            return
        for svc in self.services:
            if item.tag in svc.tags:
                svc.handle(item, now)
                return
        self.intake.drop("other", "unknown_tag", item.tag, "no handler")

    # -- handlers ---------------------------------------------------------------------------
    def _on_uav(self, item: Item, now: float) -> None:
        acc = self.intake.accept(item.key, item.payload, self.clock.wall())
        if acc is None or acc.uav == self.uav:
            return
        if acc.family == "telemetry":  # (states come through self.latest)
            self.view.on_telemetry(acc.msg, now)
        elif acc.family in self.families:
            self.families[acc.family](acc, now)

    def _on_command(self, item: Item, now: float) -> None:
        acc = self.intake.accept(item.key, item.payload, self.clock.wall())
        if acc is not None:
            self.commands.on_command(acc.msg, item.payload, self.worker_alive,
                                     self.compact_state().state, now)

    def _on_worker_ack(self, item: Item, now: float) -> None:
        self.commands.on_worker_ack(item.payload, self.intake.drop)

    def _put_command(self, payload: bytes) -> None:
        assert self.local is not None
        self.local.put(LocalKeys.COMMAND, payload)

    def _put_ack(self, ack: m.CommandAck) -> None:
        assert self.fleet is not None
        self.fleet.put(self.keys.ack(self.uav), m.encode(ack))
        self.sent["ack"] += 1

    def _on_alive(self, item: Item, now: float) -> None:
        parts = self.keys.parse(item.key)
        uav = parse_uav(parts[1]) if len(parts) >= 2 else None
        if uav is None or uav not in self.view.members or len(parts) > 3:
            self.intake.drop("alive", "unknown_uav", item.key, "token outside the roster")
            return
        if len(parts) == 2:
            self.view.on_token(uav, item.payload, now)
        elif parts[2] == "worker":
            self.view.on_worker_token(uav, item.payload)

    def _on_view_query(self, item: Item, now: float) -> None:  # the fleet's or the worker's
        q: zenoh.Query = item.payload
        q.reply(LocalKeys.VIEW if item.tag == "local_view_query" else
                self.keys.uav(self.uav, "view"), m.encode(self.fleet_view(now)))
        q.drop()

    def _on_report(self, item: Item, now: float) -> None:
        try:
            self.report = m.decode(item.payload, m.WorkerReport)
        except DecodeError as exc:
            self.intake.drop("local", exc.kind, "worker", exc.detail)
            return
        self.intake.accepted["local"] += 1
        own = self.compact_state()
        for svc in self.services:
            svc.observe_state(own)

    def _on_worker_event(self, item: Item, now: float) -> None:
        try:
            ev = m.decode(item.payload, m.WorkerEvent)
        except DecodeError as exc:
            self.intake.drop("local", exc.kind, "worker", exc.detail)
            return
        self.intake.accepted["local"] += 1
        self.publish_event(ev.kind, ev.text, ev.data)

    def _on_worker_alive(self, item: Item, now: float) -> None:
        alive = bool(item.payload)
        if alive == self.worker_alive:
            return
        self.worker_alive = alive
        assert self.fleet is not None
        if alive:
            self.worker_attaches += 1
            self.worker_attached_mono = self.clock.monotonic()
            if self._worker_lost_mono is not None:
                self.worker_detached_s = self.worker_attached_mono - self._worker_lost_mono
            self._worker_token = self.fleet.liveliness().declare_token(
                self.keys.worker_alive(self.uav))
            self.publish_event("worker_up", "worker attached" if self.worker_attaches == 1 else
                               f"worker attached again ({self.worker_attaches} times)")
        else:
            if self._worker_token is not None:
                self._worker_token.undeclare()
                self._worker_token = None
            self.delivered_before += self.report.delivered if self.report else 0
            self.report = None
            self._worker_lost_mono = self.clock.monotonic()
            for svc in self.services:
                svc.worker_lost()
            self.commands.worker_lost(m.MissionState.NO_WORKER)
            _log.warning("worker lost", extra={"uav": self.uav})
            self.publish_event("worker_lost", "worker process gone; daemon keeps running")

    # -- what the daemon says ----------------------------------------------------------------
    def publish_event(self, kind: str, text: str = "", data: dict[str, Any] | None = None) -> None:
        assert self.fleet is not None
        ev = m.Event(uav=self.uav, stamp_s=self.clock.wall(), kind=kind, text=text,
                     data=data or {})
        self.fleet.put(self.keys.uav(self.uav, "event"), m.encode(ev))
        self.sent["event"] += 1

    def compact_state(self) -> CompactState:
        r = self.report
        if r is None or not self.worker_alive:
            return CompactState(self.uav, m.MissionState.NO_WORKER)
        return CompactState(self.uav, r.state, r.lat_deg, r.lon_deg, r.alt_m)

    def delivered(self) -> int:
        return self.delivered_before + (self.report.delivered if self.report else 0)

    def bad_input(self) -> dict[str, int]:
        total = self.intake.counts + self.latest.counts()
        for svc in self.services:
            total += svc.bad_input()
        return dict(total)

    def accepted(self) -> dict[str, int]:
        """Messages that passed the checks, per family (with :meth:`bad_input` and the inbox's
        drops, every message that reached the daemon is accounted for)."""
        out = dict(self.intake.accepted)
        out["state"] = out.get("state", 0) + self.latest.received
        return out

    def telemetry(self, now: float) -> m.Telemetry:
        r = self.report if self.worker_alive else None
        carried = {f: getattr(r, f) for f in _CARRIED} if r else {}
        work = sum(svc.status().get("work.out", 0) for svc in self.services)
        carried["delivered"] = self.delivered()
        return m.Telemetry(
            uav=self.uav, stamp_s=self.clock.wall(), state=self.compact_state().state,
            worker_alive=self.worker_alive, uptime_s=now - self.started_mono,
            bad_input=self.bad_input(), inbox_dropped=self.inbox.dropped,
            sent={**self.sent, "work": work}, **carried)

    def fleet_view(self, now: float) -> m.FleetView:
        self.take_states()
        members = []
        for mv in self.view.snapshot(now):
            if mv.uav == self.uav:
                s = self.compact_state()
                mv = m.MemberView(uav=self.uav, status="alive", age_s=0.0, state=s.state,
                                  worker_alive=self.worker_alive, lat_deg=s.lat_deg,
                                  lon_deg=s.lon_deg, alt_m=s.alt_m,
                                  battery_pct=self.report.battery_pct if self.report else None,
                                  bad_input=self.bad_input(), delivered=self.delivered())
            members.append(mv)
        zones = [z for svc in self.services for z in svc.zone_views(now)]
        stats = {k: v for svc in self.services for k, v in svc.status().items()}
        stats.update(self.commands.statistics())
        return m.FleetView(uav=self.uav, stamp_s=self.clock.wall(), members=members,
                           bad_input=self.bad_input(), inbox_dropped=self.inbox.dropped,
                           zones=zones, zone_stats=stats, accepted=self.accepted(),
                           worker_attaches=self.worker_attaches,
                           worker_attached_mono_s=self.worker_attached_mono,
                           worker_detached_s=round(self.worker_detached_s, 3))


# what a worker report carries over into the telemetry as it is
_CARRIED = tuple(f for f in m.WorkerReport.__struct_fields__
                 if f in m.Telemetry.__struct_fields__ and f not in ("stamp_s", "state"))

# inbox tag -> handler method (looked up by name, so subclasses and tests can wrap one)
_HANDLERS = {
    "uav": "_on_uav", "command": "_on_command", "alive": "_on_alive",
    "view_query": "_on_view_query", "local_view_query": "_on_view_query",
    "report": "_on_report", "worker_event": "_on_worker_event",
    "worker_ack": "_on_worker_ack", "worker_alive": "_on_worker_alive",
}
