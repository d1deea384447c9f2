"""``fleet demo``: a whole simulated mission on this machine (``make demo``), then a report.

By default it is ``fleet sim mission`` (:mod:`fleet.sim.mission`) on the paper's 40 x 35 m field
with 4 seeded discs (seed 11: each drone's partition holds at least one): the simulated PX4 vehicles, one ``fleet peer`` and one ``fleet worker`` per
drone, the ground-station view, and ``runs/mission-<time>/report.json``.  It takes about 3
minutes of real time.

``--peers-only`` is the earlier, 15-second demo: it starts one ``fleet peer`` per roster drone of the fleet file (loopback endpoints, multicast
off: nothing leaves this machine), shows ``gcs watch`` for ``--seconds``, cycles the drop-zone
lease through every drone so the view has something to show, stops everything with SIGTERM and
writes ``runs/demo-<time>/report.json`` with what the ground station saw and each process's exit
code.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from fleet import config as fconfig, log

_log = log.get("fleet.demo")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run a fleet on this machine and watch it")
    p.add_argument("-c", "--config", default="deploy/local.toml")
    p.add_argument("--out", default="runs", help="folder for the report")
    p.add_argument("--field", default="deploy/field-paper.toml")
    p.add_argument("--discs", type=int, default=4)
    p.add_argument("--seed", type=int, default=11,
                   help="disc layout (11: every drone's partition holds a disc)")
    p.add_argument("--time-limit-s", type=float, default=220.0)
    p.add_argument("--no-live", action="store_true", help="log lines instead of a live table")
    p.add_argument("--peers-only", action="store_true",
                   help="only the peer daemons and the lease cycling through them (15 s)")
    p.add_argument("--seconds", type=float, default=15.0, help="--peers-only: how long")
    p.add_argument("--plain", action="store_true",
                   help="no TLS, no access control (tests only); default: fresh keys, secured")
    p.set_defaults(func=main)


def _spawn(args: list[str], log_path: Path) -> subprocess.Popen[bytes]:
    fh = open(log_path, "wb")
    return subprocess.Popen([sys.executable, "-m", "fleet.cli_main", *args], stdout=fh,
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs: dict[str, subprocess.Popen[bytes]]) -> dict[str, int]:
    for p in procs.values():
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    codes = {}
    for name, p in procs.items():
        try:
            codes[name] = p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            codes[name] = p.wait(5)
    return codes


def main(args: argparse.Namespace) -> int:
    if args.peers_only:
        return peers_only(args)
    from fleet.sim import mission

    margs = argparse.Namespace(config=args.config, field=args.field, discs=args.discs,
                               seed=args.seed, time_limit_s=args.time_limit_s, speedup="none",
                               out=args.out, no_live=args.no_live, gust_m_s2=0.0,
                               search_all=False, plain=args.plain)
    return mission.main(margs)


def peers_only(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.live import Live

    from fleet.gcs.observer import Observer
    from fleet.gcs.table import fleet_table

    from fleet.trust.run import secure_run

    run = Path(args.out) / time.strftime("demo-%Y%m%d-%H%M%S")
    run.mkdir(parents=True, exist_ok=True)
    cfg, config_path = secure_run(args.config, run, args.plain)
    args = argparse.Namespace(**{**vars(args), "config": config_path})
    procs = {f"peer{u}": _spawn(["peer", "--config", args.config, "--uav", str(u)],
                                run / f"peer{u}.log") for u in cfg.roster}
    zone = cfg.zone[0].name
    holders = {f"hold{u}": _spawn(["zone", "hold", "--config", args.config, "--uav", str(u),
                                   "--seconds", "1.5", "--cycles", "2", "--json"],
                                  run / f"hold{u}.jsonl") for u in cfg.roster}
    console = Console()
    console.print(f"[bold]fleet demo[/]: {len(cfg.uav)} peer daemons of fleet "
                  f"'{cfg.fleet}' on this machine; drone holders cycle zone '{zone}'")
    seen_alive: set[int] = set()
    t0 = time.monotonic()
    try:
        with Observer(cfg, view_query_period_s=1.0) as obs, Live(fleet_table(obs.snapshot()), console=console,
                                        refresh_per_second=4) as live:
            while time.monotonic() - t0 < args.seconds:
                snap = obs.snapshot()
                seen_alive |= {d["uav"] for d in snap["drones"] if d["status"] == "alive"}
                live.update(fleet_table(snap))
                time.sleep(0.5)
            final = obs.snapshot()
    finally:
        codes = _stop({**holders, **procs})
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


def _intervals(run: Path, roster: list[int]) -> list[tuple[float, float, int]]:
    out = []
    for u in roster:
        enter = None
        for line in (run / f"hold{u}.jsonl").read_text().splitlines():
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
