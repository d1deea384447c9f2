"""``fleet gcs watch|snapshot|command``: watch the fleet from a laptop and send the operator's
commands (``start``, ``hold``, ``resume``, ``go_home``, ``abort``); never needed for the
mission to run (a worker started without ``--wait-start`` needs no command at all)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from fleet import config as fconfig
from fleet import sites
from fleet.gcs import map_cli
from fleet.gcs.watching import watch_options
from fleet.stopping import on_stop_signals
from fleet.worker.operator import VERBS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("gcs", help="ground station: watch, snapshot, command, record, replay, "
                                   "plot, bridge, serve (the live map)")
    gsub = p.add_subparsers(dest="gcs_command", metavar="COMMAND", required=True)
    w = gsub.add_parser("watch", help="live table of every roster drone")
    w.add_argument("-c", "--config", required=True)
    w.add_argument("--seconds", type=float, default=None, help="stop after this long")
    w.add_argument("--refresh-hz", type=float, default=4.0)
    w.add_argument("--alerts", type=int, default=8, help="how many of the latest alerts to show")
    watch_options(w)
    w.set_defaults(func=watch_main)
    s = gsub.add_parser("snapshot", help="print the fleet once and exit")
    s.add_argument("-c", "--config", required=True)
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--wait", type=float, default=3.0, help="longest wait for the fleet, s")
    watch_options(s)
    s.set_defaults(func=snapshot_main)
    c = gsub.add_parser("command", help="send an operator command; print who answered")
    c.add_argument("verb", choices=[v.replace("_", "-") for v in VERBS])
    c.add_argument("-c", "--config", required=True)
    to = c.add_mutually_exclusive_group(required=True)
    to.add_argument("--uav", type=int, action="append", help="a drone (repeat for several)")
    to.add_argument("--all", action="store_true", help="every roster drone")
    c.add_argument("--deadline", type=float, default=3.0,
                   help="seconds to wait for every addressed drone's answer")
    c.add_argument("--repeat", type=int, default=1,
                   help="put the command this many times at once (lossy links; applied once)")
    c.add_argument("--operator", default=os.environ.get("USER", ""))
    c.add_argument("--cmd-id", default=None,
                   help="reuse a command's id (resend one that went unanswered: the daemons "
                        "apply an id once and answer it again)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=command_main)
    _register_recording(gsub)
    map_cli.register(gsub)


def command_main(args: argparse.Namespace) -> int:
    """Exit 0: every addressed drone answered and none refused; 3: one refused; 1: one did not
    answer by the deadline (named on stderr)."""

    from fleet.gcs.command import close_bounded, command
    from fleet.peer import zconf

    cfg = fconfig.load(args.config)
    for u in args.uav or []:
        cfg.member(u)  # a clear error for a drone outside the roster
    verb = args.verb.replace("-", "_")
    from fleet.trust.files import default_operator

    session = zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(),
                                 "fleet gcs command")
    try:
        out = command(session, cfg.fleet, verb, None if args.all else args.uav, cfg.roster,
                      args.deadline, args.operator, args.repeat, args.cmd_id)
    finally:
        close_bounded(session)
    if args.json:
        print(json.dumps(out.to_json()))
    else:
        print(f"{args.verb}: " + "; ".join(out.lines()))
    if out.silent:
        print(f"fleet: no answer to {args.verb} from drone(s) "
              f"{', '.join(map(str, out.silent))} within {args.deadline:g} s", file=sys.stderr)
    return out.exit_code()


def snapshot_main(args: argparse.Namespace) -> int:
    """Prints within ``--wait`` (plus the session's start) whatever a drone does: a hung one is
    shown stale or lost, and the session's close is not waited for past 0.5 s."""
    from fleet.gcs.observer import Observer
    from fleet.gcs.watching import watching

    cfg, fleet = watching(fconfig.load(args.config), args.fleet, args.connect)
    obs = Observer(cfg, fleet=fleet).start()
    try:
        deadline = time.monotonic() + args.wait
        while time.monotonic() < deadline and not obs.settled():
            obs.check()
            time.sleep(0.05)
        obs.check()
        snap = obs.snapshot()
    finally:
        obs.close(timeout_s=0.5)
    if args.json:
        print(json.dumps(snap), flush=True)
    else:
        from rich.console import Console

        from fleet.gcs.table import alerts_table, fleet_table

        Console().print(fleet_table(snap))
        if snap["alerts"]:
            Console().print(alerts_table(snap))
    return 0


def watch_main(args: argparse.Namespace) -> int:
    """Ends non-zero (naming the thread) if the observer's thread dies."""
    from rich.console import Group
    from rich.live import Live

    from fleet.gcs.feed import pictures
    from fleet.gcs.observer import Observer
    from fleet.gcs.table import alerts_table, fleet_table
    from fleet.gcs.watching import watching
    from fleet.peer import zconf

    cfg, fleet = watching(fconfig.load(args.config), args.fleet, args.connect)
    zconf.use_runtime_env(sites.gcs_links(cfg))  # its links (see runtime_env)
    stop = on_stop_signals("gcs")
    end = None if args.seconds is None else time.monotonic() + args.seconds
    period = 1.0 / max(0.5, args.refresh_hz)

    def view(snap):
        return Group(fleet_table(snap), alerts_table(snap, args.alerts))

    obs = Observer(cfg, fleet=fleet).start()
    try:
        with Live(view(obs.snapshot()), refresh_per_second=8, screen=False, transient=False,
                  redirect_stderr=False) as live:
            for snap in pictures(obs, period, stop):
                live.update(view(snap))
                if end is not None and time.monotonic() >= end:
                    break
    finally:
        obs.close(timeout_s=1.0)
    sys.stdout.flush()
    return 0


def _lazy(module: str):
    """``module.main``, imported only when the command runs (``fleet gcs --help`` and the
    quick commands stay quick: mcap, matplotlib and foxglove cost seconds on a busy board)."""
    def run(args: argparse.Namespace) -> int:
        import importlib

        return importlib.import_module(module).main(args)

    return run


def _register_recording(gsub) -> None:
    """record (:mod:`fleet.gcs.record`), replay, plot and bridge."""
    r = gsub.add_parser("record", help="record everything the fleet says into an MCAP file")
    r.add_argument("-c", "--config", required=True)
    r.add_argument("--out", required=True, help="FILE.mcap")
    r.add_argument("--seconds", type=float, default=None, help="stop after this long")
    r.add_argument("--flush-s", type=float, default=1.0, help="finish a chunk this often")
    r.add_argument("--field", default=None,
                   help="field file to keep in the recording (for `fleet gcs plot`)")
    watch_options(r)
    r.set_defaults(func=_lazy("fleet.gcs.record"))
    r = gsub.add_parser("replay", help="republish a recording with its timing under its own id")
    r.add_argument("recording", metavar="FILE.mcap")
    r.add_argument("-c", "--config", required=True,
                   help="fleet file: zenoh endpoints to reach watchers and the signing key")
    r.add_argument("--as-fleet", default=None, help="fleet id to replay under (default: "
                                                   "<recorded fleet>-replay; a secured fleet: "
                                                   "<fleet>-replay, the only one it opens)")
    r.add_argument("--speed", type=float, default=1.0)
    r.add_argument("-l", "--listen", action="append", default=[],
                   help="zenoh endpoint to listen on (for watchers to connect to)")
    r.add_argument("--wait-s", type=float, default=0.0,
                   help="wait up to this long for a subscriber to the replay before starting")
    r.set_defaults(func=_lazy("fleet.gcs.replay"))
    p = gsub.add_parser("plot", help="figures of a recorded mission (PNG)")
    p.add_argument("recording", metavar="FILE.mcap")
    p.add_argument("--out", required=True, help="folder for the figures")
    p.add_argument("--field", default=None, help="field file (default: the recording's)")
    p.set_defaults(func=_lazy("fleet.gcs.plot"))
    b = gsub.add_parser("bridge", help="serve the live fleet to Foxglove (WebSocket)")
    b.add_argument("-c", "--config", required=True)
    b.add_argument("--host", default="127.0.0.1", help="address to serve on (default: "
                                                     "this machine only)")
    b.add_argument("--port", type=int, default=8765, help="0: any free port")
    b.add_argument("--seconds", type=float, default=None, help="stop after this long")
    b.set_defaults(func=_lazy("fleet.gcs.bridge"))
