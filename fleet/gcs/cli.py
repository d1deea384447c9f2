"""``fleet gcs watch|snapshot|command``: watch the fleet from a laptop and send the operator's
commands (``start``, ``hold``, ``resume``, ``go_home``, ``abort``); never needed for the
mission to run (a worker started without ``--wait-start`` needs no command at all)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

from fleet import config as fconfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gcs", help="ground station: watch, snapshot")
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
    c = gsub.add_parser("command", help="send an operator command to one drone or all")
    c.add_argument("-c", "--config", required=True)
    c.add_argument("verb", choices=list(VERBS))
    c.add_argument("--uav", type=int, default=None, help="this drone only (default: every one)")
    c.add_argument("--wait", type=float, default=10.0,
                   help="longest wait for the drones to be reachable, s")
    c.add_argument("--operator", default="", help="who sends it (shown in the drones' logs)")
    c.set_defaults(func=command_main)


VERBS = ("start", "hold", "resume", "go_home", "abort")


def command_main(args: argparse.Namespace) -> int:
    """Publish the command once every drone it is for is alive (their daemons pass it to their
    workers); exit 1 when some of them are not reachable within ``--wait`` (sent to the rest)."""
    import zenoh

    from fleet import messages as m
    from fleet.keys import Keys, parse_uav
    from fleet.peer import zconf

    cfg = fconfig.load(args.config)
    wanted = {args.uav} if args.uav is not None else set(cfg.roster)
    if args.uav is not None:
        cfg.member(args.uav)
    keys = Keys(cfg.fleet)
    with zconf.open_session(cfg.zenoh, cfg.gcs_session(), "fleet gcs command") as s:
        pub = s.declare_publisher(keys.command(args.verb), express=True,
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + args.wait
        alive: set[int] = set()
        while True:  # the drones' liveliness, then their subscriptions, with a deadline
            for reply in s.liveliness().get(keys.alive_all(), timeout=1.0):
                if reply.ok is not None:
                    rest = str(reply.ok.key_expr).split("/alive/", 1)[-1]
                    u = parse_uav(rest.split("/", 1)[0])
                    if u is not None:
                        alive.add(u)
            if (wanted <= alive and pub.matching_status.matching) \
                    or time.monotonic() > deadline:
                break
            time.sleep(0.1)
        missing = sorted(wanted - alive)
        cmd = m.Command(verb=args.verb, stamp_s=time.time(), uav=args.uav,
                        operator=args.operator or "fleet gcs command")
        if alive & wanted:
            pub.put(m.encode(cmd))
        pub.undeclare()
    print(json.dumps({"verb": args.verb, "uav": args.uav, "sent_to": sorted(alive & wanted),
                      "unreachable": missing}))
    return 1 if missing else 0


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
