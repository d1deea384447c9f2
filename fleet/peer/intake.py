"""Inbound fleet samples in, typed messages out; everything else counted and logged once.

Pure apart from the logger: :meth:`Intake.accept` takes a key, the payload bytes and the wall
time, and returns a decoded message or None.  A drop is counted under ``<family>/<kind>`` (for
example ``state/bad_signature``, ``telemetry/wrong_schema``, ``event/id_mismatch``) and logged
once per kind and sender, where the sender is the uav part of the key.  A sample from another
session on this drone's own keys is counted as ``<family>/spoofed``.  The ``work`` family carries
the work-sharing messages (:mod:`fleet.wire.work`).  The drone a message speaks for
(:func:`fleet.wire.checks.speaker`) must be the key's, else ``<family>/id_mismatch``, and a
message not after the last of its kind from that drone is a ``<family>/replay``
(:class:`fleet.wire.checks.Freshness`, the same check the lease's messages get).
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from typing import Any, Mapping

from fleet.wire import messages as m
from fleet.errors import DecodeError
from fleet.keys import Keys, parse_uav
from fleet.log import OnceLogger
from fleet.mavlink.state import StateDecoder
from fleet.wire import work as sm
from fleet.wire.checks import Freshness, speaker

# family -> msgspec type of the payload (the state family is MAVLink, handled apart)
_TYPES: dict[str, Any] = {"telemetry": m.Telemetry, "event": m.Event, "view": m.FleetView,
                          "work": sm.Message, "ack": m.CommandAck}
# Every counter is ``<family>/<kind>`` from these fixed sets: whatever a stranger puts in a key
# or payload, the counters (which travel in telemetry) stay this size.  An unknown family counts
# under ``other``, an unknown kind under ``unknown``.
FAMILIES = frozenset({"state", "telemetry", "event", "view", "work", "ack", "command", "alive",
                      "zone_vote", "zone_lease", "local", "other"})
KINDS = frozenset({"bad_key", "unknown_uav", "spoofed", "id_mismatch", "bad_payload",
                   "wrong_schema", "too_large", "not_mavlink", "bad_crc", "unsigned",
                   "bad_signature", "replay", "future", "wrong_message",
                   "unknown_tag", "bad_lease_request", "wrong_sender", "unknown"})
MAX_COUNTERS = 64  # a remote drone's counters taken into the view (its telemetry), at most


@dataclass(frozen=True)
class Accepted:
    family: str
    uav: int | None
    msg: Any  # CompactState | Telemetry | Event | FleetView | Command | sharing Message


class Intake:
    def __init__(self, keys: Keys, roster: list[int], key: bytes | Mapping[int, bytes],
                 logger: logging.Logger, me: int | None = None,
                 max_ahead_s: float = 0.5) -> None:
        self.keys = keys
        self.roster = set(roster)
        self.me = me
        self.counts: Counter[str] = Counter()
        self.accepted: Counter[str] = Counter()  # per family: messages that passed
        self._state = StateDecoder(key, max_ahead_s)
        self._fresh = Freshness(roster, max_ahead_s)
        self._once = OnceLogger(logger)
        self._parsed: dict[str, tuple[str, ...]] = {}

    def drop(self, family: str, kind: str, sender: str, detail: str) -> None:
        family = family if family in FAMILIES else "other"
        kind = kind if kind in KINDS else "unknown"
        self.counts[f"{family}/{kind}"] += 1
        self._once.warn_once((family, kind, sender[:40]), "dropped %s message from %s: %s: %s",
                             family, sender[:40], kind, detail[:200], uav=self.me)

    def accept(self, key: str, payload: bytes, wall_s: float) -> Accepted | None:
        parts = self._parsed.get(key)
        if parts is None:
            parts = self.keys.parse(key)
            if len(self._parsed) < 4096:  # the fleet uses few keys; junk keys are not kept
                self._parsed[key] = parts
        if len(parts) == 3 and parts[0] == "uav":
            return self._uav_message(parts[2], parts[1], payload, wall_s)
        if len(parts) >= 3 and parts[:2] == ("gcs", "command"):
            return self._command(parts[2], payload)
        self.drop("other", "bad_key", key, "key outside the fleet's scheme")
        return None

    def _uav_message(self, family: str, part: str, payload: bytes, wall_s: float
                     ) -> Accepted | None:
        uav = parse_uav(part)
        if uav is None or uav not in self.roster:
            self.drop(family, "unknown_uav", part, "uav id not in the roster")
            return None
        if uav == self.me:
            # Only this daemon writes under its own key: anything else there is an impostor.
            self.drop(family, "spoofed", part, "a remote sample on this drone's own key")
            return None
        try:
            if family == "state":
                msg: Any = self._state.decode(payload, uav, wall_s)
                self.accepted[family] += 1
                return Accepted(family, uav, msg)
            kind = _TYPES.get(family)
            if kind is None:
                self.drop(family, "bad_key", part, f"unknown topic {family!r}")
                return None
            msg = m.decode(payload, kind)
        except DecodeError as exc:
            self.drop(family, exc.kind, part, exc.detail)
            return None
        who = speaker(msg)
        if who != uav:
            self.drop(family, "id_mismatch", part, f"message says uav {who}")
            return None
        if family in ("telemetry", "view") and len(msg.bad_input) > MAX_COUNTERS:
            self.drop(family, "too_large", part, f"{len(msg.bad_input)} counters")
            return None
        stale = self._fresh.check(msg, uav, wall_s)  # last: only what is taken sets the order
        if stale is not None:
            self.drop(family, stale, part, "not after the last of its kind from this drone")
            return None
        self.accepted[family] += 1
        return Accepted(family, uav, msg)

    def _command(self, verb: str, payload: bytes) -> Accepted | None:
        try:
            cmd = m.decode(payload, m.Command)
        except DecodeError as exc:
            self.drop("command", exc.kind, verb, exc.detail)
            return None
        if cmd.verb != verb:
            self.drop("command", "id_mismatch", verb, f"payload verb {cmd.verb!r}")
            return None
        self.accepted["command"] += 1
        return Accepted("command", cmd.uav, cmd)

