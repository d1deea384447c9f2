"""``fleet gcs serve``: wires the observer, the map's picture and the web server together."""

from __future__ import annotations

import argparse
import os
import threading
import time

from fleet import config as fconfig
from fleet import sites
from fleet import log
from fleet.errors import ConfigError
from fleet.gcs.watching import watch_options, watching
from fleet.wire import work as sm
from fleet.peer.intake import Accepted
from fleet.stopping import on_stop_signals

_log = log.get("fleet.gcs.serve")


def register(gsub: argparse._SubParsersAction) -> None:
    s = gsub.add_parser("serve", help="the live map in a browser, with the operator's buttons")
    s.add_argument("-c", "--config", required=True)
    s.add_argument("--field", default=None, help="field file: draws the field, zones and lanes")
    s.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (not loopback: needs --token)")
    s.add_argument("--port", type=int, default=8765)
    s.add_argument("--token", default=os.environ.get("FLEET_GCS_TOKEN"),
                   help="operator token every request must carry (default $FLEET_GCS_TOKEN)")
    watch_options(s)  # --fleet (a replay: its buttons are off), -e/--connect
    s.add_argument("--seconds", type=float, default=None, help="stop after this long")
    s.set_defaults(func=serve_main)


def commander(obs, cfg):
    """The map's buttons: ``fleet gcs command`` on the observer's own (operator) session; every
    addressed drone's answer, or ``no_answer`` by the deadline."""
    from fleet.gcs.command import command
    from fleet.worker.operator import VERBS

    def send(verb: str, uavs: list[int] | None) -> dict:
        verb = verb.replace("-", "_")
        if verb not in VERBS:
            raise ValueError(f"unknown command {verb!r} (one of {', '.join(VERBS)})")
        unknown = sorted(set(uavs or ()) - set(cfg.roster))
        if unknown:
            raise ValueError(f"drone(s) {unknown} not in the roster {cfg.roster}")
        out = command(obs.session, cfg.fleet, verb, uavs, cfg.roster, deadline_s=3.0,
                      operator="live map")
        answers = [{"uav": u, "answer": a.result, "why": a.why}
                   for u, a in sorted(out.answers.items())]
        answers += [{"uav": u, "answer": "no_answer", "why": f"none within {out.elapsed_s:.1f} s"}
                    for u in out.silent]
        _log.info("map command %s to %s: %s", verb, uavs or "all", "; ".join(out.lines()))
        return {"verb": verb, "cmd_id": out.cmd_id, "answers": answers}

    return send


def serve_main(args: argparse.Namespace) -> int:
    from fleet.gcs.observer import Observer
    from fleet.gcs.picture import Picture, layout
    from fleet.gcs.serve import Feed, MapServer
    from fleet.mission import field as ffield
    from fleet.mission.plan import build_plan
    from fleet.peer import zconf

    cfg, fleet = watching(fconfig.load(args.config), args.fleet, args.connect)
    replay = fleet != cfg.fleet  # watching a replay: the buttons must not reach the live fleet
    field = ffield.load(args.field) if args.field else None
    plan = build_plan(field, len(cfg.roster)) if field is not None else None
    picture = Picture(field, plan)
    lock = threading.Lock()

    def on_message(acc: Accepted) -> None:  # the observer's owner thread
        with lock:
            if acc.family == "event":
                ev = acc.msg
                picture.on_event(ev.uav, ev.kind, ev.text, dict(ev.data), ev.stamp_s)
            elif acc.family == "work" and isinstance(acc.msg, sm.Progress):
                picture.on_work(acc.msg.uav, acc.msg.lanes, acc.msg.flown)

    zconf.use_runtime_env(sites.gcs_links(cfg))
    stop = on_stop_signals("map")
    lay = layout(field, plan) if field is not None else {"name": "", "area": [], "drop_zones": [],
                                                         "uavs": []}
    lay["fleet"] = fleet
    lay["roster"] = list(cfg.roster)
    with Observer(cfg, view_query_period_s=1.0, on_message=on_message, fleet=fleet) as obs:
        try:
            server = MapServer(args.host, args.port, Feed(obs.snapshot, picture, lock), lay,
                               None if replay else commander(obs, cfg), args.token).start()
        except ValueError as exc:
            raise ConfigError("--host", str(exc)) from None
        except OSError as exc:
            raise ConfigError("--port", f"cannot serve on {args.host}:{args.port}: {exc.strerror}") from None
        _log.info("live map of fleet %s at %s%s", fleet, server.url,
                  " (another fleet id than the file's: no commands)" if replay else "")
        print(f"live map: {server.url}", flush=True)
        end = None if args.seconds is None else time.monotonic() + args.seconds
        try:
            while not stop.wait(0.2) and not server.stop.is_set():
                if end is not None and time.monotonic() >= end:
                    break
        finally:
            server.close()
    if server.failed is not None:
        return 1
    return 0
