"""``fleet peer --config FILE --uav ID``: run one drone's peer daemon until SIGINT/SIGTERM."""

from __future__ import annotations

import argparse

import msgspec

from fleet import config as fconfig
from fleet import sites
from fleet.stopping import on_stop_signals


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("peer", help="run a drone's peer daemon")
    p.add_argument("-c", "--config", required=True, help="fleet file (TOML)")
    p.add_argument("--uav", type=int, required=True, help="this drone's id in the roster")
    p.add_argument("-l", "--listen", action="append", default=None,
                   help="zenoh endpoint to listen on (replaces the fleet file's)")
    p.add_argument("-e", "--connect", action="append", default=None,
                   help="zenoh endpoint to connect to (replaces the fleet file's)")
    p.add_argument("--wall-offset-s", type=float, default=0.0,
                   help="skew this daemon's wall clock (fault tests: clock offsets)")
    p.add_argument("--wall-offset-file", default=None,
                   help="read the wall clock's offset (s) from this file while running "
                        "(fault campaigns: clock steps)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet.clock import SteppedClock, SystemClock
    from fleet.peer.daemon import Daemon
    from fleet.peer.work import WorkRelay
    from fleet.peer.zone import zone_services

    cfg = fconfig.load(args.config)
    member = cfg.member(args.uav)
    if args.listen is not None or args.connect is not None:
        member = msgspec.structs.replace(
            member, listen=args.listen if args.listen is not None else member.listen,
            connect=args.connect if args.connect is not None else member.connect)
        cfg = msgspec.structs.replace(
            cfg, uav=[member if u.id == member.id else u for u in cfg.uav])
    from fleet.peer import zconf

    zconf.use_runtime_env(sites.uav_links(cfg, args.uav))  # its links (see runtime_env)
    clock = (SteppedClock(args.wall_offset_file, args.wall_offset_s) if args.wall_offset_file
             else SystemClock(args.wall_offset_s))
    daemon = Daemon(cfg, args.uav, clock=clock,
                    services=zone_services(cfg, args.uav) + [WorkRelay(args.uav, cfg.fleet)])
    on_stop_signals(f"peer {args.uav}", action=daemon.stop)
    daemon.open()
    try:
        return daemon.run()
    finally:
        daemon.close()
