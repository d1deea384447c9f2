"""``fleet gcs record``: everything the fleet says, into an MCAP file (channels: :mod:`.channels`).

A zenoh peer that only listens (no token, nothing put): one subscriber on ``fleet/<fleet>/**``
(states, telemetry, events, answers, work, lease notes, operator commands) and one on the
liveliness tokens.  Callbacks stamp each sample with its arrival time and offer it to a
bounded inbox (a full inbox counts a drop, never waits); the writer thread decodes, writes, and
finishes the open chunk about every ``flush_s`` (1 s), so a recording cut off by SIGKILL loses
at most that.  On SIGINT/SIGTERM or ``--seconds`` it writes the summary and prints its
statistics as one JSON line (also stored in the file as metadata ``fleet.recorder``):
``received``, ``dropped`` (inbox full), ``undecodable``, ``written`` and per-channel counts.
A bug in the writer thread ends the program non-zero, naming the thread.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import Counter
from typing import Any

import zenoh
from mcap.writer import CompressionType, Writer

from fleet import config as fconfig
from fleet import sites
from fleet import log
from fleet.config import FleetConfig
from fleet.errors import FleetError
from fleet.gcs.channels import Classifier, Record, schema_of
from fleet.gcs.command import close_bounded
from fleet.keys import Keys
from fleet.peer import zconf
from fleet.peer.inbox import Inbox
from fleet.stopping import on_stop_signals
from fleet.trust.files import default_operator, signing_keys

_log = log.get("fleet.gcs.record")
PROFILE = "fleet"


class RecorderDied(FleetError):
    pass


class McapSink:
    """An MCAP writer with one schema per kind and one channel per topic, registered lazily."""

    name = "recorder"

    def __init__(self, path: str, metadata: dict[str, str]) -> None:
        self._fh = open(path, "wb")
        self.w = Writer(self._fh, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        self.w.start(profile=PROFILE, library="fleet gcs record")
        self.w.add_metadata("fleet.recording", metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: Counter[str] = Counter()
        self.lock = threading.Lock()

    def write(self, rec: Record, log_ns: int, publish_ns: int | None = None) -> None:
        ch = self._channels.get(rec.topic)
        if ch is None:
            sid = self._schemas.get(rec.kind)
            if sid is None:
                name, text = schema_of(rec.kind)
                sid = self._schemas[rec.kind] = self.w.register_schema(name, "jsonschema", text)
            ch = self._channels[rec.topic] = self.w.register_channel(
                rec.topic, "json", sid, {"kind": rec.kind, "derived": str(rec.derived).lower()})
        self.w.add_message(ch, log_time=log_ns, data=rec.data,
                           publish_time=publish_ns if publish_ns is not None else log_ns,
                           sequence=self.counts[rec.topic])
        self.counts[rec.topic] += 1

    def flush(self) -> None:
        self.w.flush()

    def finish(self, stats: dict[str, Any]) -> None:
        self.w.add_metadata("fleet.recorder", {k: json.dumps(v) for k, v in stats.items()})
        self.w.finish()
        self._fh.close()


class Recorder:
    def __init__(self, cfg: FleetConfig, out: "str | Any", flush_s: float = 1.0,
                 inbox_size: int = 200_000, field_toml: str | None = None,
                 fleet: str | None = None) -> None:
        """``out``: an MCAP file's path, or a sink with :class:`McapSink`'s ``write``, ``flush``,
        ``finish``, ``counts`` and ``lock`` (the Foxglove bridge's, :mod:`fleet.gcs.bridge`).
        ``fleet``: the fleet id to record if not the file's (a replay's, :mod:`.watching`)."""
        self.cfg, self.flush_s = cfg, flush_s
        self.keys = Keys(fleet or cfg.fleet)
        self.inbox = Inbox(inbox_size)
        self.classifier = Classifier(self.keys.fleet, signing_keys(cfg))
        meta = {"fleet": self.keys.fleet, "roster": json.dumps(cfg.roster),
                "started_s": f"{time.time():.3f}"}
        self.sink = McapSink(out, meta) if isinstance(out, str) else out
        if field_toml is not None and isinstance(self.sink, McapSink):
            self.sink.w.add_metadata("fleet.field", {"toml": field_toml})
        self.undecodable = 0
        self.failure: BaseException | None = None
        self._stop = threading.Event()
        self.session = zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(),
                                          "fleet gcs record")
        inbox = self.inbox

        def on_sample(s: zenoh.Sample) -> None:
            inbox.offer("s", str(s.key_expr), (s.payload.to_bytes(), time.time_ns()))

        def on_token(s: zenoh.Sample) -> None:
            inbox.offer("a", str(s.key_expr), (s.kind == zenoh.SampleKind.PUT, time.time_ns()))

        self._decls = [
            self.session.declare_subscriber(f"{self.keys.base}/**", zconf.direct(on_sample)),
            self.session.liveliness().declare_subscriber(self.keys.alive_all(),
                                                         zconf.direct(on_token), history=True),
        ]
        self._thread = threading.Thread(target=self._run, name=f"gcs-{self.sink.name}",
                                        daemon=True)

    def start(self) -> "Recorder":
        self._thread.start()
        return self

    def check(self) -> None:
        if self.failure is not None:
            raise RecorderDied(f"thread {self._thread.name} died: "
                               f"{type(self.failure).__name__}: {self.failure}")

    def _run(self) -> None:
        try:
            next_flush = time.monotonic() + self.flush_s
            while True:
                item = self.inbox.wait_get(max(0.0, next_flush - time.monotonic()))
                if item is not None:
                    self._write(item)
                elif self._stop.is_set() and self.inbox.statistics()["queued"] == 0:
                    break
                if time.monotonic() >= next_flush:
                    with self.sink.lock:
                        self.sink.flush()
                    next_flush = time.monotonic() + self.flush_s
        except BaseException as exc:  # noqa: BLE001 (raised in main by check())
            _log.error("thread %s died", self._thread.name, exc_info=exc)
            self.failure = exc

    def _write(self, item) -> None:
        wall_ns = item.payload[1]
        if item.tag == "a":
            recs = [self.classifier.alive(item.key, item.payload[0])]
        else:
            recs = self.classifier.classify(item.key, item.payload[0], wall_ns / 1e9)
        with self.sink.lock:
            for rec in recs:
                if rec.kind == "undecodable":
                    self.undecodable += 1
                self.sink.write(rec, wall_ns)

    def statistics(self) -> dict[str, Any]:
        st = self.inbox.statistics()
        with self.sink.lock:
            counts = dict(self.sink.counts)
        return {"received": st["received"], "dropped": st["dropped"], "queued": st["queued"],
                "undecodable": self.undecodable, "written": sum(counts.values()),
                "channels": counts}

    def close(self) -> dict[str, Any]:
        """Undeclare, drain what came, write the summary; the statistics."""
        for d in self._decls:
            d.undeclare()
        self._stop.set()
        self.inbox.offer_stop()
        self._thread.join(timeout=30)
        stats = self.statistics()
        if self.failure is None:
            self.sink.finish(stats)
        close_bounded(self.session)  # never long on a hung drone
        return stats


def main(args: argparse.Namespace) -> int:
    from fleet.gcs.watching import watching

    cfg, fleet = watching(fconfig.load(args.config), args.fleet, args.connect)
    zconf.use_runtime_env(sites.gcs_links(cfg))
    stop = on_stop_signals("recorder", grace_s=10.0)
    field_text = None
    if args.field:
        from fleet.mission import field as mfield

        mfield.load(args.field)  # a bad field file fails here, not in the plots
        field_text = open(args.field).read()
    rec = Recorder(cfg, args.out, args.flush_s, field_toml=field_text, fleet=fleet).start()
    _log.info("recording fleet %s into %s", fleet, args.out)
    end = None if args.seconds is None else time.monotonic() + args.seconds
    try:
        while not stop.is_set() and (end is None or time.monotonic() < end):
            rec.check()
            stop.wait(0.2)
    finally:
        stats = rec.close()
    rec.check()
    print(json.dumps({"recording": args.out, **stats}), flush=True)
    return 0
