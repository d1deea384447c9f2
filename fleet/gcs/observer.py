"""The ground station's observer: a zenoh peer that only listens to the fleet.

It needs no daemon of its own and declares no token, so it starts and stops without disturbing
anyone.  Its owner thread (started by :meth:`Observer.start`) is the only one that touches the
view; readers take :meth:`snapshot`, which is built under a lock.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable

import zenoh

from fleet import log, messages as m
from fleet.config import FleetConfig
from fleet.consensus.status import merge_zones
from fleet.keys import Keys, parse_uav
from fleet.peer import zconf
from fleet.peer.daemon import sample_offer, token_offer
from fleet.peer.inbox import Inbox, Item
from fleet.peer.intake import Accepted, Intake
from fleet.peer.view import View

_log = log.get("fleet.gcs")


class Observer:
    def __init__(self, cfg: FleetConfig, view_query_period_s: float = 2.0,
                 on_message: Callable[[Accepted], None] | None = None) -> None:
        self.cfg = cfg
        self.on_message = on_message  # called on the owner thread with every accepted message
        self.keys = Keys(cfg.fleet)
        self.inbox = Inbox()
        self.view = View(cfg.roster, cfg.status.stale_after_s)
        self.intake = Intake(self.keys, cfg.roster, cfg.signing_key(), _log)
        self.remote_bad: dict[int, dict[str, int]] = {}
        self.events: list[m.Event] = []
        self.zone_status: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period = view_query_period_s
        self.views_answered = 0
        connect = [ep for u in cfg.uav for ep in u.listen]
        self.session = zenoh.open(zconf.fleet_config(cfg.zenoh, [], connect))
        k = self.keys
        self._decls = [
            self.session.declare_subscriber(k.uav_all("*"), sample_offer(self.inbox, "uav")),
            self.session.liveliness().declare_subscriber(
                k.alive_all(), token_offer(self.inbox, "alive"), history=True),
        ]
        self._thread = threading.Thread(target=self._run, name="gcs-observer", daemon=True)

    def start(self) -> "Observer":
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self.inbox.offer_stop()
        self._thread.join(timeout=5)
        for d in self._decls:
            d.undeclare()
        self.session.close()

    def __enter__(self) -> "Observer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        next_query = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_query:
                self._query_views()
                next_query = now + self._period
            item = self.inbox.wait_get(min(0.1, next_query - now))
            if item is not None:
                with self._lock:
                    self._handle(item, time.monotonic())

    def _query_views(self) -> None:
        """Ask every daemon for its view: they tell us of drones that died before we started."""
        replies = self.session.get(self.keys.uav_all("view"), timeout=1.0,
                                   target=zenoh.QueryTarget.ALL,
                                   consolidation=zenoh.ConsolidationMode.NONE)
        views = []
        for reply in replies:
            if reply.ok is None:
                continue
            acc = self.intake.accept(str(reply.ok.key_expr), reply.ok.payload.to_bytes(),
                                     time.time())
            if acc is not None:
                views.append(acc.msg)
                with self._lock:
                    self.views_answered += 1
                    self.view.on_remote_view(acc.msg.members)
        if views:
            zones = merge_zones(views)
            with self._lock:
                self.zone_status = zones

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
            del self.events[:-50]

    def snapshot(self) -> dict[str, Any]:
        now = time.monotonic()
        with self._lock:
            drones = []
            for mv in self.view.snapshot(now):
                t = self.view.members[mv.uav].telemetry
                d = m.to_builtins(mv)
                d.pop("type", None)
                d["state"] = m.MissionState.name_of(mv.state)
                d["age_s"] = None if mv.age_s is None else round(mv.age_s, 3)
                d["flight_mode"] = t.flight_mode if t else ""
                d["inbox_dropped"] = t.inbox_dropped if t else 0
                drones.append(d)
            return {"fleet": self.cfg.fleet, "stamp_s": round(time.time(), 3),
                    "drones": drones, "gcs_bad_input": dict(self.intake.counts),
                    "zones": dict(self.zone_status)}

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
