"""The ground station's alerts: what an operator must not miss, kept with its time.

Pure: :class:`Alerts` is fed the observer's picture of each drone (``on_drone``), the fleet's
events (``on_event``), and the operator commands and answers it overhears (``on_command``,
``on_ack``), each with ``now`` (wall seconds); it returns nothing and keeps a bounded list,
newest last, read with :meth:`Alerts.recent`.  Alert kinds:

``drone_lost`` / ``drone_stale`` / ``drone_back``   a drone's link status changed
``worker_lost``          a drone's worker process is gone (its daemon's event, or its token)
``bad_input``            a drone's (or the ground station's) dropped-input counters rose
``zone_override``        an operator zone clear, or a daemon's ``zone_clear`` answer
``low_battery``          battery under ``low_battery_pct`` (once, until it is back above)
``command_unanswered``   an addressed drone did not answer a command in ``ack_deadline_s``
``command_refused``      a drone refused a command (with why)

Used by :mod:`fleet.gcs.observer` (``gcs watch``, ``gcs snapshot --json`` under ``alerts``)
and meant for the live map.
"""

from __future__ import annotations

import collections
from typing import Any

KEEP = 200


class Alerts:
    def __init__(self, roster: list[int], low_battery_pct: float = 25.0,
                 ack_deadline_s: float = 3.0) -> None:
        self.roster = list(roster)
        self.low_battery_pct = low_battery_pct
        self.ack_deadline_s = ack_deadline_s
        self.items: collections.deque[dict[str, Any]] = collections.deque(maxlen=KEEP)
        self._status: dict[int, str] = {}
        self._worker: dict[int, bool] = {}
        self._bad: dict[Any, int] = {}
        self._low: set[int] = set()
        self._worker_lost_s: dict[int, float] = {}
        self._done: set[str] = set()  # command ids already followed (bounded: see tick)
        self._clears: set[str] = set()  # zone clears already alerted (each daemon answers)
        # cmd_id -> (verb, sent wall s, drones still to answer)
        self._waiting: dict[str, tuple[str, float, set[int]]] = {}

    def add(self, kind: str, now: float, uav: int | None, text: str, level: str = "warning"
            ) -> None:
        self.items.append({"stamp_s": round(now, 3), "kind": kind, "uav": uav, "level": level,
                           "text": text})

    def on_drone(self, d: dict[str, Any], now: float) -> None:
        """One drone of the observer's snapshot (status, worker_alive, battery_pct, bad_input)."""
        u, st = d["uav"], d["status"]
        was = self._status.get(u)
        if st != was:
            if st == "lost":
                self.add("drone_lost", now, u, f"drone {u} lost (its token is gone)", "error")
            elif st == "stale":
                self.add("drone_stale", now, u, f"drone {u} stale: no state for "
                                                f"{d.get('age_s') or 0:.1f} s")
            elif st == "alive" and was in ("lost", "stale"):
                self.add("drone_back", now, u, f"drone {u} alive again", "info")
            self._status[u] = st
        worker = bool(d.get("worker_alive"))
        if self._worker.get(u) and not worker and st == "alive":
            self._worker_lost(u, f"drone {u}: worker gone", now)
        self._worker[u] = worker
        self.bad_counts(u, d.get("bad_input") or {}, now)
        batt = d.get("battery_pct")
        if batt is not None:
            if batt < self.low_battery_pct and u not in self._low:
                self._low.add(u)
                self.add("low_battery", now, u, f"drone {u} battery {batt:.0f} %")
            elif batt >= self.low_battery_pct + 5:
                self._low.discard(u)

    def bad_counts(self, who: Any, counts: dict[str, int], now: float) -> None:
        total = sum(counts.values())
        before = self._bad.get(who, 0)
        if total > before:
            top = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if v)
            name = f"drone {who}" if isinstance(who, int) else str(who)
            self.add("bad_input", now, who if isinstance(who, int) else None,
                     f"{name} dropped {total - before} more bad input ({top})")
        self._bad[who] = total

    def on_event(self, ev: Any, now: float) -> None:
        if ev.kind == "worker_lost":
            self._worker[ev.uav] = False
            self._worker_lost(ev.uav, f"drone {ev.uav}: {ev.text}", now)
        elif ev.kind == "warning" and "battery" in ev.text:
            self.add("low_battery", now, ev.uav, f"drone {ev.uav}: {ev.text}")

    def _worker_lost(self, uav: int, text: str, now: float) -> None:
        """Once per loss: the daemon's event and the token's end both tell of it."""
        if now - self._worker_lost_s.get(uav, -1e9) > 5.0:
            self._worker_lost_s[uav] = now
            self.add("worker_lost", now, uav, text, "error")

    def on_command(self, verb: str, cmd_id: str, addressed: list[int], now: float) -> None:
        if verb == "zone_clear" and cmd_id not in self._clears:
            self._clears.add(cmd_id)
            self.add("zone_override", now, None, "operator zone clear sent", "info")
        if cmd_id and cmd_id not in self._waiting and cmd_id not in self._done:
            self._done.add(cmd_id)
            self._waiting[cmd_id] = (verb, now, set(addressed or self.roster))

    def on_ack(self, ack: Any, now: float) -> None:
        if ack.verb != "zone_clear" and ack.cmd_id not in self._done:
            # a command this observer did not hear itself (sent from another session) is
            # known from its first answer, which says whom it was addressed to
            self.on_command(ack.verb, ack.cmd_id, list(ack.addressed), now)
            self._done.add(ack.cmd_id)
        w = self._waiting.get(ack.cmd_id)
        if w is not None:
            w[2].discard(ack.uav)
        if ack.result == "refused" and not ack.duplicate:
            self.add("command_refused", now, ack.uav,
                     f"drone {ack.uav} refused {ack.verb}: {ack.why}")
        if ack.verb == "zone_clear" and ack.result == "accepted" and ack.cmd_id not in self._clears:
            self._clears.add(ack.cmd_id)  # a clear sent before this observer started
            self.add("zone_override", now, ack.uav, f"drone {ack.uav}: {ack.why}", "info")

    def tick(self, now: float) -> None:
        if len(self._done) > 4096:
            self._done = set(self._waiting)
        for cid, (verb, sent, left) in list(self._waiting.items()):
            if not left:
                del self._waiting[cid]
            elif now - sent >= self.ack_deadline_s:
                del self._waiting[cid]
                for u in sorted(left):
                    self.add("command_unanswered", now, u,
                             f"drone {u} did not answer {verb} in {self.ack_deadline_s:g} s",
                             "error")

    def recent(self, n: int = KEEP) -> list[dict[str, Any]]:
        return list(self.items)[-n:]
