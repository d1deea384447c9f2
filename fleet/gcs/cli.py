"""``fleet gcs watch|snapshot``: watch the fleet from a laptop; never needed for the mission."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

from fleet import config as fconfig
from fleet.gcs import map_cli


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gcs", help="ground station: watch, snapshot, serve (the live map)")
    gsub = p.add_subparsers(dest="gcs_command", metavar="COMMAND", required=True)
    w = gsub.add_parser("watch", help="live table of every roster drone")
    w.add_argument("-c", "--config", required=True)
    w.add_argument("--seconds", type=float, default=None, help="stop after this long")
    w.add_argument("--refresh-hz", type=float, default=4.0)
    w.set_defaults(func=watch_main)
    s = gsub.add_parser("snapshot", help="print the fleet once and exit")
    s.add_argument("-c", "--config", required=True)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--wait", type=float, default=3.0, help="longest wait for the fleet, s")
    s.set_defaults(func=snapshot_main)
    map_cli.register(gsub)


def snapshot_main(args: argparse.Namespace) -> int:
    from fleet.gcs.observer import Observer

    cfg = fconfig.load(args.config)
    with Observer(cfg) as obs:
        deadline = time.monotonic() + args.wait
        while time.monotonic() < deadline and not obs.settled():
            time.sleep(0.05)
        snap = obs.snapshot()
    if args.json:
        print(json.dumps(snap))
    else:
        from rich.console import Console

        from fleet.gcs.table import fleet_table

        Console().print(fleet_table(snap))
    return 0


def watch_main(args: argparse.Namespace) -> int:
    from rich.live import Live

    from fleet.gcs.observer import Observer
    from fleet.gcs.table import fleet_table

    from fleet.peer import zconf

    cfg = fconfig.load(args.config)
    zconf.use_runtime_env(len(cfg.roster))  # links to every drone (see runtime_env)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    end = None if args.seconds is None else time.monotonic() + args.seconds
    period = 1.0 / max(0.5, args.refresh_hz)
    with Observer(cfg) as obs, Live(fleet_table(obs.snapshot()), refresh_per_second=8,
                                    screen=False, transient=False,
                                    redirect_stderr=False) as live:
        while not stop.is_set() and (end is None or time.monotonic() < end):
            live.update(fleet_table(obs.snapshot()))
            stop.wait(period)
    sys.stdout.flush()
    return 0
