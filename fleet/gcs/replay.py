"""``fleet gcs replay FILE.mcap``: a recorded mission said again, with its timing, under a fleet
id of its own, so that ``gcs watch``, the map, a recorder or any subscriber can watch it.

What is republished, at ``t0 + (log_time - first) / speed``: the compact states (signed afresh
with the fleet file's key: the recorded frames' signed timestamps are old, and a receiver
rightly rejects old frames), telemetry, events, command answers and work messages, each on its
key under ``fleet/<as-fleet>/``, and the drones' liveliness tokens under the same prefix (so
the replayed drones show alive, then lost when they were lost).  Never republished: operator
commands, lease traffic (lease notes, zone clears) and the recording's derived channels.  A
replay can never command or disturb a live fleet: ``--as-fleet`` (default ``<fleet>-replay``)
must differ from the recorded fleet id and from the fleet file's, and replay refuses to start
when a token already lives under ``fleet/<as-fleet>/alive/**`` (a live fleet by that id).  On a
secured fleet the id is the fleet file's ``<fleet>-replay``, the one namespace its access
control opens to an operator's puts and tokens (docs/security.md), and ``-l`` takes ``tls/``.

Prints one JSON line at the end: messages published per kind, skipped per kind, the replay's
duration and the recording's (scaled), and the latest a message went out.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import Counter
from typing import Any

import msgspec
import zenoh

from fleet import config as fconfig
from fleet import log
from fleet.wire import messages as m
from fleet.errors import ConfigError
from fleet.gcs import channels, mcapio
from fleet.gcs.watching import check_endpoints
from fleet.gcs.command import close_bounded
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.peer import zconf
from fleet.stopping import on_stop_signals
from fleet.trust.files import default_operator, signing_keys
from fleet.trust.zsec import replay_fleet

_log = log.get("fleet.gcs.replay")
REPLAYED = {"state", "telemetry", "event", "ack", "work"}
NEVER = {"command", "zone_clear", "lease"}  # operator commands and lease traffic


def _payload(msg: mcapio.Msg, encoders: dict[int, StateEncoder], key) -> bytes:
    if msg.kind == "state":
        s = msgspec.json.decode(msg.data, type=channels.StateRecord)
        enc = encoders.get(s.uav)
        if enc is None:
            enc = encoders[s.uav] = StateEncoder(
                s.uav, key[s.uav] if isinstance(key, dict) else key, time.time())
        return enc.encode(CompactState(s.uav, s.state, s.lat_deg, s.lon_deg, s.alt_m), time.time())
    return m.encode(msgspec.json.decode(msg.data, type=channels.type_of(msg.kind)))


class Replay:
    def __init__(self, rec: mcapio.Recording, session: zenoh.Session, as_fleet: str,
                 signing_key, speed: float = 1.0) -> None:  # one key, or each drone's
        self.rec, self.session, self.speed = rec, session, speed
        self.keys = Keys(as_fleet)
        self.key = signing_key
        self.published: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()
        self.late_max_s = 0.0
        self._tokens: dict[str, Any] = {}

    def run(self, stop: threading.Event) -> dict[str, Any]:
        msgs = [x for x in self.rec.messages if not x.derived]
        encoders: dict[int, StateEncoder] = {}
        t_start = time.monotonic()
        first = msgs[0].log_ns if msgs else 0
        try:
            for msg in msgs:
                due = t_start + (msg.log_ns - first) / 1e9 / self.speed
                if stop.wait(max(0.0, due - time.monotonic())):
                    break
                self.late_max_s = max(self.late_max_s, time.monotonic() - due)
                self._one(msg, encoders)
        finally:
            for tok in self._tokens.values():
                tok.undeclare()
            self._tokens.clear()
        span = (msgs[-1].log_ns - first) / 1e9 if msgs else 0.0
        return {"published": dict(self.published), "skipped": dict(self.skipped),
                "recording_s": round(span, 3), "expected_s": round(span / self.speed, 3),
                "replay_s": round(time.monotonic() - t_start, 3),
                "late_max_s": round(self.late_max_s, 4), "as_fleet": self.keys.fleet}

    def _one(self, msg: mcapio.Msg, encoders: dict[int, StateEncoder]) -> None:
        if msg.kind == "alive":
            self._alive(msg.json())
        elif msg.kind in REPLAYED:
            self.session.put(f"{self.keys.base}{msg.topic}", _payload(msg, encoders, self.key))
            self.published[msg.kind] += 1
        else:
            self.skipped[msg.kind or "unknown"] += 1

    def _alive(self, rec: dict[str, Any]) -> None:
        if rec["uav"] is None:
            self.skipped["alive"] += 1
            return
        key = (self.keys.worker_alive(rec["uav"]) if rec["worker"] else
               self.keys.alive(rec["uav"]))
        tok = self._tokens.pop(key, None)
        if tok is not None:
            tok.undeclare()
        if rec["alive"]:
            self._tokens[key] = self.session.liveliness().declare_token(key)
        self.published["alive"] += 1


def replay_id(cfg: fconfig.FleetConfig, recorded: str, asked: str | None) -> str:
    """The fleet id to replay under: ``asked``, or ``<recorded>-replay``; on a secured fleet
    only the fleet file's :func:`replay_fleet` (any other id every session refuses)."""
    if cfg.security.mode != "tls":
        return asked or f"{recorded}-replay"
    opened = replay_fleet(cfg.fleet)
    if asked not in (None, opened):
        raise ConfigError("--as-fleet", f"{asked!r}: on the secured fleet {cfg.fleet!r} a "
                                        f"replay goes under {opened!r}, the only namespace "
                                        "its access control opens to an operator's puts")
    return opened


def check_fleet_id(as_fleet: str, recorded: str, live: str, session: zenoh.Session) -> None:
    if as_fleet in (recorded, live):
        raise ConfigError("--as-fleet", f"{as_fleet!r} is a live fleet's id (the recording's "
                                        f"is {recorded!r}, the fleet file's {live!r}): a "
                                        "replay must have an id of its own")
    tokens = [str(r.ok.key_expr) for r in session.liveliness().get(
        Keys(as_fleet).alive_all(), timeout=1.0) if r.ok is not None]
    if tokens:
        raise ConfigError("--as-fleet", f"a fleet {as_fleet!r} is alive here ({tokens[0]}): "
                                        "choose another id")


def _wait_subscriber(session: zenoh.Session, keys: Keys, rec: mcapio.Recording,
                     wait_s: float) -> None:
    """Bounded: until something subscribes to the first replayed message's key."""
    first = next((x for x in rec.messages if x.kind in REPLAYED), None)
    if first is None or wait_s <= 0:
        return
    pub = session.declare_publisher(f"{keys.base}{first.topic}")
    deadline = time.monotonic() + wait_s
    while not pub.matching_status.matching and time.monotonic() < deadline:
        time.sleep(0.02)
    pub.undeclare()


def main(args: argparse.Namespace) -> int:
    cfg = fconfig.load(args.config)
    rec = mcapio.read(args.recording)
    recorded = rec.fleet or cfg.fleet
    as_fleet = replay_id(cfg, recorded, args.as_fleet)
    if args.speed <= 0:
        raise ConfigError("--speed", f"must be > 0, got {args.speed}")
    listen = check_endpoints(cfg, args.listen, "--listen")
    stop = on_stop_signals("replay")
    joined = cfg.gcs_session()
    session = zconf.open_session(cfg, default_operator(cfg), msgspec.structs.replace(
        joined, listen=[*joined.listen, *listen]), "fleet gcs replay")
    try:
        check_fleet_id(as_fleet, recorded, cfg.fleet, session)
        _wait_subscriber(session, Keys(as_fleet), rec, args.wait_s)
        _log.info("replaying %s (%d messages, fleet %s) as fleet %s at speed %g",
                  args.recording, len(rec.messages), recorded, as_fleet, args.speed)
        out = Replay(rec, session, as_fleet, signing_keys(cfg), args.speed).run(stop)
    finally:
        close_bounded(session)
    print(json.dumps({"replayed": args.recording, "complete": rec.complete, **out}), flush=True)
    return 0
