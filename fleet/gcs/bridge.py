"""``fleet gcs bridge``: the live fleet in Foxglove, over the Foxglove WebSocket protocol.

The recorder's pipeline (:class:`fleet.gcs.record.Recorder`: one listening zenoh peer, callbacks
into a bounded inbox, one writer thread) with a different sink: instead of an MCAP file, a
``foxglove-sdk`` WebSocket server, with the same channels, schemas and JSON messages as a
recording (:mod:`fleet.gcs.channels`: ``/uav/<n>/location`` as ``foxglove.LocationFix`` for the
map, ``/log`` as ``foxglove.Log``, JSON Schema elsewhere).  A channel is advertised when the
fleet first says something on it.  It serves on 127.0.0.1 unless ``--host`` says otherwise; it
only shows the fleet (no commands go through it).
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from collections import Counter
from typing import Any

from fleet import config as fconfig
from fleet import sites
from fleet import log
from fleet.gcs.channels import Record, schema_of
from fleet.stopping import on_stop_signals

_log = log.get("fleet.gcs.bridge")


class FoxgloveSink:
    name = "bridge"

    def __init__(self, host: str = "127.0.0.1", port: int = 8765) -> None:
        import foxglove

        self._fg = foxglove
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="fleet", host=host, port=port,
                                            context=self.context)
        self.port = self.server.port
        self._channels: dict[str, Any] = {}
        self.counts: Counter[str] = Counter()
        self.lock = threading.Lock()

    def write(self, rec: Record, log_ns: int, publish_ns: int | None = None) -> None:
        ch = self._channels.get(rec.topic)
        if ch is None:
            name, text = schema_of(rec.kind)
            ch = self._channels[rec.topic] = self._fg.Channel(
                rec.topic, schema=self._fg.Schema(name=name, encoding="jsonschema", data=text),
                message_encoding="json", context=self.context,
                metadata={"kind": rec.kind, "derived": str(rec.derived).lower()})
        ch.log(rec.data, log_time=log_ns)
        self.counts[rec.topic] += 1

    def flush(self) -> None:
        pass

    def finish(self, stats: dict[str, Any]) -> None:
        for ch in self._channels.values():
            ch.close()
        self.server.stop()


def main(args: argparse.Namespace) -> int:
    from fleet.gcs.record import Recorder
    from fleet.peer import zconf

    cfg = fconfig.load(args.config)
    zconf.use_runtime_env(sites.gcs_links(cfg))
    stop = on_stop_signals("bridge")
    sink = FoxgloveSink(args.host, args.port)
    bridge = Recorder(cfg, sink).start()
    print(json.dumps({"bridge": f"ws://{args.host}:{sink.port}", "fleet": cfg.fleet}),
          flush=True)
    end = None if args.seconds is None else time.monotonic() + args.seconds
    try:
        while not stop.is_set() and (end is None or time.monotonic() < end):
            bridge.check()
            stop.wait(0.2)
    finally:
        stats = bridge.close()
    bridge.check()
    print(json.dumps({"bridge_stopped": True, **stats}), flush=True)
    return 0
