"""``fleet demo``: a whole simulated mission on this machine (``make demo``), then a report.

By default it is ``fleet sim mission`` (:mod:`fleet.sim.mission_cli`, the same options) with the
paper's test: 3 drones, 6 seeded discs on the paper's 40 x 35 m field, in a 3 m/s wind with
gusts: the simulated PX4 vehicles, one ``fleet peer`` and one ``fleet worker`` per drone, the
ground-station view, and ``runs/mission-<time>/`` with ``report.json`` and pictures.

``--peers-only`` is the earlier, 15-second demo: it starts one ``fleet peer`` per roster drone of the fleet file (loopback endpoints, multicast
off: nothing leaves this machine), shows ``gcs watch`` for ``--seconds``, cycles the drop-zone
lease through every drone so the view has something to show, stops everything with SIGTERM and
writes ``runs/demo-<time>/report.json`` with what the ground station saw and each process's exit
code.  Both stop every process they started on SIGTERM, SIGINT and SIGHUP, and leave nothing
running when killed (:mod:`fleet.sim.procs`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fleet import log
from fleet.sim.procs import Procs, Stopped, StopSignals

_log = log.get("fleet.demo")


def register(sub: argparse._SubParsersAction) -> None:
    from fleet.sim import mission_cli as mission

    p = sub.add_parser("demo", help="run a fleet on this machine and watch it")
    mission.add_arguments(p)
    p.add_argument("--peers-only", action="store_true",
                   help="only the peer daemons and the lease cycling through them (15 s)")
    p.add_argument("--seconds", type=float, default=15.0, help="--peers-only: how long")
    # --plain comes with the mission's arguments (fleet.sim.mission_cli.add_arguments)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.peers_only:
        return peers_only(args)
    from fleet.sim import mission_cli as mission

    return mission.main(args)


def peers_only(args: argparse.Namespace) -> int:
    from rich.console import Console

    from fleet.trust.run import secure_run

    run = Path(args.out) / time.strftime("demo-%Y%m%d-%H%M%S")
    run.mkdir(parents=True, exist_ok=True)
    cfg, config_path = secure_run(args.config, run, args.plain)
    args = argparse.Namespace(**{**vars(args), "config": config_path})
    procs = Procs(run)
    zone = cfg.zone[0].name
    console = Console()
    console.print(f"[bold]fleet demo[/]: {len(cfg.uav)} peer daemons of fleet "
                  f"'{cfg.fleet}' on this machine; drone holders cycle zone '{zone}'")
    seen_alive: set[int] = set()
    final: dict = {}
    with StopSignals() as sigs:
        try:
            _peers_only_run(args, cfg, procs, console, seen_alive, final)
        except Stopped as stop:
            console.print(f"stopped by {stop}")
        finally:
            sigs.quiet()
            codes = procs.stop([n for n in procs.procs if n.startswith("hold")])
            codes |= procs.stop_all_in_order()
    final = final.get("view", {})
    intervals = _intervals(run, cfg.roster)
    overlaps = sum(1 for a, b in zip(intervals, intervals[1:]) if b[0] < a[1])
    report = {
        "fleet": cfg.fleet, "seconds": args.seconds, "drones": cfg.roster,
        "seen_alive": sorted(seen_alive), "final_view": final,
        "zone_intervals": [{"uav": u, "enter_t": a, "exit_t": b} for a, b, u in intervals],
        "zone_overlaps": overlaps, "exit_codes": codes,
    }
    (run / "report.json").write_text(json.dumps(report, indent=2))
    ok = (seen_alive == set(cfg.roster) and overlaps == 0
          and all(c == 0 for n, c in codes.items() if n.startswith("peer")))
    console.print()
    console.print(f"report: {run / 'report.json'}  (all alive: {seen_alive == set(cfg.roster)}, "
                  f"zone entries: {len(intervals)}, overlaps: {overlaps})")
    return 0 if ok else 1


def _peers_only_run(args, cfg, procs: Procs, console, seen_alive: set[int], final: dict) -> None:
    from rich.live import Live

    from fleet.gcs.observer import Observer
    from fleet.gcs.table import fleet_table

    for u in cfg.roster:
        procs.spawn(f"peer{u}", ["peer", "--config", args.config, "--uav", str(u)])
    for u in cfg.roster:
        procs.spawn(f"hold{u}", ["zone", "hold", "--config", args.config, "--uav", str(u),
                                 "--seconds", "1.5", "--cycles", "2", "--json"])
    t0 = time.monotonic()
    with Observer(cfg, view_query_period_s=1.0) as obs, \
            Live(fleet_table(obs.snapshot()), console=console, refresh_per_second=4) as live:
        while time.monotonic() - t0 < args.seconds:
            snap = obs.snapshot()
            seen_alive |= {d["uav"] for d in snap["drones"] if d["status"] == "alive"}
            live.update(fleet_table(snap))
            time.sleep(0.5)
        final["view"] = obs.snapshot()


def _intervals(run: Path, roster: list[int]) -> list[tuple[float, float, int]]:
    out = []
    for u in roster:
        enter = None
        for line in (run / f"hold{u}.log").read_text().splitlines():
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if rec["event"] == "enter":
                enter = rec["t"]
            elif rec["event"] in ("exit", "abort") and enter is not None:
                out.append((enter, rec["t"], u))
                enter = None
    return sorted(out)
