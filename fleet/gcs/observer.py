"""The ground station's observer: a zenoh peer that only listens to the fleet.

It needs no daemon of its own and declares no token, so it starts and stops without disturbing
anyone.  Its owner thread (started by :meth:`Observer.start`) is the only one that touches the
view; readers take :meth:`snapshot`, which is built under a lock.  Nothing it does waits on a
drone: samples, tokens and the answers to its view queries all come through callbacks into the
inbox, so a hung drone (SIGSTOPped, half-open link) only ages (``age_s``) and turns stale or
lost.  It keeps the fleet's events and the alerts (:mod:`fleet.gcs.alerts`), overhearing the
operator's commands and the daemons' answers.  A bug in the owner thread is kept in
:attr:`Observer.failure`; :meth:`Observer.check` raises it, naming the thread, so the program
ends non-zero.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import zenoh

from fleet import log
from fleet.wire import messages as m
from fleet.config import FleetConfig
from fleet.wire.zone import clear_of
from fleet.consensus.status import merge_zones
from fleet.errors import FleetError
from fleet.gcs.alerts import Alerts
from fleet.keys import Keys, parse_uav
from fleet.peer import zconf
from fleet.peer.offers import sample_offer, token_offer
from fleet.peer.inbox import Inbox, Item
from fleet.peer.intake import Accepted, Intake
from fleet.peer.view import View
from fleet.trust.files import default_operator, signing_keys
from fleet.trust.zsec import Role

_log = log.get("fleet.gcs")
EVENTS_KEPT = 200
ALERT_PERIOD_S = 0.25


class ObserverDied(FleetError):
    pass


class Observer:
    def __init__(self, cfg: FleetConfig, view_query_period_s: float = 2.0,
                 keep_events: int = EVENTS_KEPT, role: Role | None = None,
                 on_message: Callable[[Accepted], None] | None = None,
                 fleet: str | None = None) -> None:
        """``fleet``: the fleet id to listen to if not the file's (a replay's; the session,
        its certificate and access control stay the fleet file's)."""
        self.cfg = cfg
        self.on_message = on_message  # called on the owner thread with every accepted message
        self.keys = Keys(fleet or cfg.fleet)
        self.inbox = Inbox()
        self.view = View(cfg.roster, cfg.status.stale_after_s)
        self.intake = Intake(self.keys, cfg.roster, signing_keys(cfg), _log)
        self.remote_bad: dict[int, dict[str, int]] = {}
        self.events: list[m.Event] = []
        self.alerts = Alerts(cfg.roster)
        self.failure: BaseException | None = None
        self.zone_status: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period = view_query_period_s
        self.keep_events = keep_events  # the newest events kept in ``events``
        self.views_answered = 0
        self.session = zconf.open_session(cfg, role or default_operator(cfg), cfg.gcs_session(),
                                          "ground station")
        k = self.keys
        self._view_handler = zconf.direct(self._view_reply_cb)
        self._views: dict[int, m.FleetView] = {}
        self._decls = [
            self.session.declare_subscriber(k.uav_all("*"), sample_offer(self.inbox, "uav")),
            self.session.declare_subscriber(k.command_all(), sample_offer(self.inbox, "command")),
            self.session.liveliness().declare_subscriber(
                k.alive_all(), token_offer(self.inbox, "alive"), history=True),
        ]
        self._thread = threading.Thread(target=self._run, name="gcs-observer", daemon=True)

    def start(self) -> "Observer":
        self._thread.start()
        return self

    def close(self, timeout_s: float | None = None) -> bool:
        """Stop and close the session; with ``timeout_s``, give up waiting after that long
        (True: closed).  zenoh closes each TCP link with SO_LINGER: a link to a hung drone
        (SIGSTOPped, half-open) holds ``session.close()`` for about 10 s, which a one-shot
        command must not wait for; it leaves the close to finish in a daemon thread."""
        self._stop.set()
        self.inbox.offer_stop()
        self._thread.join(timeout=5 if timeout_s is None else timeout_s)

        def close_all() -> None:
            for d in self._decls:
                d.undeclare()
            self.session.close()

        if timeout_s is None:
            close_all()
            return True
        t = threading.Thread(target=close_all, name="gcs-close", daemon=True)
        t.start()
        t.join(timeout_s)
        return not t.is_alive()

    def __enter__(self) -> "Observer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def check(self) -> None:
        """Raise :class:`ObserverDied` if the owner thread has died (call from ``main``)."""
        if self.failure is not None:
            raise ObserverDied(f"thread {self._thread.name} died: "
                               f"{type(self.failure).__name__}: {self.failure}")

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # noqa: BLE001 (kept for main, which exits non-zero)
            _log.error("thread %s died", self._thread.name, exc_info=exc)
            self.failure = exc

    def _loop(self) -> None:
        next_query = next_alerts = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_query:
                self._query_views()
                next_query = now + self._period
            if now >= next_alerts:
                next_alerts = now + ALERT_PERIOD_S
                self._update_alerts(now)
            item = self.inbox.wait_get(min(0.1, next_query - now, next_alerts - now))
            if item is not None:
                with self._lock:
                    self._handle(item, time.monotonic())

    def _query_views(self) -> None:
        """Ask every daemon for its view (they tell us of drones that died before we started);
        the answers come to the inbox (never waited for: a hung daemon answers nothing)."""
        self._views = {}
        self.session.get(self.keys.uav_all("view"), handler=self._view_handler, timeout=1.0,
                         target=zenoh.QueryTarget.ALL,
                         consolidation=zenoh.ConsolidationMode.NONE)

    def _view_reply_cb(self, reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            self.inbox.offer("view", str(reply.ok.key_expr), reply.ok.payload.to_bytes())

    def _update_alerts(self, now: float) -> None:
        wall = time.time()
        with self._lock:
            for d in self._drones(now):
                self.alerts.on_drone(d, wall)
            self.alerts.bad_counts("ground station", dict(self.intake.counts), wall)
            self.alerts.tick(wall)

    def _handle(self, item: Item, now: float) -> None:
        if item.tag == "alive":
            parts = self.keys.parse(item.key)
            uav = parse_uav(parts[1]) if len(parts) >= 2 else None
            if uav is None or uav not in self.view.members:
                return
            if len(parts) == 2:
                self.view.on_token(uav, item.payload, now)
            elif len(parts) == 3 and parts[2] == "worker":
                self.view.on_worker_token(uav, item.payload)
            return
        if item.tag == "command" and item.key.endswith("/zone/clear"):
            clear = clear_of(item.payload)
            if clear is not None:
                self.alerts.on_command("zone_clear", clear.cmd_id, self._reachable(now),
                                       time.time())
            return
        acc = self.intake.accept(item.key, item.payload, time.time())
        if acc is None:
            return
        if self.on_message is not None:
            self.on_message(acc)
        if acc.family == "state":
            self.view.on_state(acc.msg, now)
        elif acc.family == "telemetry":
            self.view.on_telemetry(acc.msg, now)
        elif acc.family == "event":
            self.events.append(acc.msg)
            del self.events[:-self.keep_events]
            self.alerts.on_event(acc.msg, time.time())
        elif acc.family == "ack":
            self.alerts.on_ack(acc.msg, time.time())
        elif acc.family == "command":
            cmd = acc.msg
            to = [cmd.uav] if cmd.uav is not None else list(cmd.uavs or self.cfg.roster)
            self.alerts.on_command(cmd.verb, cmd.cmd_id, to, time.time())
        elif acc.family == "view":
            self.views_answered += 1
            self.view.on_remote_view(acc.msg.members)
            self._views[acc.msg.uav] = acc.msg
            self.zone_status = merge_zones(list(self._views.values()))

    def events_copy(self) -> list[m.Event]:
        with self._lock:
            return list(self.events)

    def _reachable(self, now: float) -> list[int]:
        return [u for u in self.cfg.roster if self.view.status(u, now) in ("alive", "stale")]

    def _drones(self, now: float) -> list[dict[str, Any]]:
        """Every roster drone as the snapshot shows it (the caller holds the lock)."""
        drones = []
        for mv in self.view.snapshot(now):
            t = self.view.members[mv.uav].telemetry
            d = m.to_builtins(mv)
            d.pop("type", None)
            d["state"] = m.MissionState.name_of(mv.state)
            d["age_s"] = None if mv.age_s is None else round(mv.age_s, 3)
            d["flight_mode"] = t.flight_mode if t else ""
            d["inbox_dropped"] = t.inbox_dropped if t else 0
            for f in ("e_m", "n_m", "u_m", "delivered", "holding_object", "armed"):
                d[f] = getattr(t, f) if t else None
            drones.append(d)
        return drones

    def snapshot(self, events: int = 20) -> dict[str, Any]:
        """The fleet's current picture: drones, zones, the last ``events`` events, the alerts."""
        now = time.monotonic()
        self._update_alerts(now)  # the alerts of what this picture shows
        with self._lock:
            return {"fleet": self.keys.fleet, "stamp_s": round(time.time(), 3),
                    "drones": self._drones(now), "gcs_bad_input": dict(self.intake.counts),
                    "zones": dict(self.zone_status),
                    "events": [m.to_builtins(e) for e in self.events[-events:]],
                    "alerts": self.alerts.recent()}

    def settled(self) -> bool:
        """Every roster drone has an answer: alive with a state, or lost, or stale."""
        now = time.monotonic()
        with self._lock:
            if self.views_answered == 0 and any(
                    not mb.token for mb in self.view.members.values()):
                return False
            for uav, mb in self.view.members.items():
                st = self.view.status(uav, now)
                if st == "unknown" or (st == "alive" and mb.state is None):
                    return False
            return True
