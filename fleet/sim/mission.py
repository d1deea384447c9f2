"""``fleet sim mission``: a whole simulated mission on this machine, in real time, then a report.

It starts, each as a real process in its own process group with its log in the run folder:

* ``fleet sim world`` (:mod:`fleet.sim.mission_world`): the N simulated PX4 vehicles at the
  plan's homes, the discs of a seeded layout, the grippers on ptys, the world channel;
* one ``fleet peer`` per roster drone (the fleet file's loopback endpoints);
* one ``fleet worker`` per drone, with the simulated camera and the pty gripper.

It watches the fleet with the ground station's observer (a rich Live table, or a log line every
10 s with ``--no-live``) and the simulator's truth over the world channel, and stops when every
disc is delivered and every drone has landed, when a process exits, or at ``--time-limit-s``.
Workers get SIGTERM first, then the peers, then the simulator.  ``runs/mission-<time>/
report.json`` holds the discs delivered, picks per drone, completion time, the true intervals
each drone spent over the drop zone and their overlaps (must be 0), exit codes and log paths.
Real time only: PX4's behaviour is never sped up (``--speedup none`` is the one choice).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from fleet import config as fconfig, log
from fleet.errors import ConfigError

_log = log.get("fleet.sim.mission")


def register(sub) -> None:
    p = sub.add_parser("mission", help="a whole simulated mission: sim, peers, workers, report")
    p.add_argument("-c", "--config", default="deploy/local.toml")
    p.add_argument("--field", default="deploy/field-paper.toml")
    p.add_argument("--discs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit-s", type=float, default=230.0)
    p.add_argument("--speedup", choices=["none"], default="none",
                   help="real time only: PX4's behaviour is never sped up")
    p.add_argument("--out", default="runs", help="folder for the run folder")
    p.add_argument("--no-live", action="store_true", help="log lines instead of a live table")
    p.add_argument("--search-all", action="store_true",
                   help="let the drones scan their whole partitions; by default the operator "
                        "(this command) sends go_home once every disc is delivered")
    p.add_argument("--plain", action="store_true",
                   help="no TLS and no access control (tests only); by default a plain fleet "
                        "file is flown secured with fresh keys made for this run")
    p.add_argument("--gust-m-s2", type=float, default=0.0,
                   help="gusts (spread of their acceleration); 0.4 is the vehicle simulator's "
                        "default, under which the 6 cm magnet often needs several attempts")
    p.set_defaults(func=main)


def check_agreement(cfg: fconfig.FleetConfig, field, tol_m: float = 1.0) -> None:
    """The fleet file must describe the field's drop zone and give every drone a mavlink port."""
    import pymap3d

    from fleet.sim.mission_world import mavlink_port

    x0, y0, x1, y1 = field.drop_zone.bounds
    ce, cn = (x0 + x1) / 2, (y0 + y1) / 2
    z = cfg.zone[0]
    if z.lat_deg is None or z.lon_deg is None:
        raise ConfigError("$.zone[0]", "the simulated mission needs the zone's lat_deg/lon_deg")
    e, n, _ = pymap3d.geodetic2enu(z.lat_deg, z.lon_deg, 0.0, field.origin.lat_deg,
                                   field.origin.lon_deg, 0.0)
    if math.hypot(e - ce, n - cn) > tol_m:
        raise ConfigError("$.zone[0]", f"zone {z.name!r} is {math.hypot(e - ce, n - cn):.0f} m "
                                       f"from the field's drop zone centre: fix its lat/lon")
    ports = [mavlink_port(u.mavlink, f"$.uav[{i}].mavlink") for i, u in enumerate(cfg.uav)]
    if len(set(ports)) != len(ports):
        raise ConfigError("$.uav", f"mavlink ports must differ, got {ports}")


class Procs:
    """Child processes in their own process groups, each with its log file."""

    def __init__(self, run: Path) -> None:
        self.run = run
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, str] = {}

    def spawn(self, name: str, args: list[str]) -> None:
        path = self.run / f"{name}.log"
        fh = open(path, "wb")
        self.logs[name] = str(path)
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", "fleet.cli_main", *args], stdout=fh, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
        fh.close()

    def exited(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def log_text(self, name: str) -> str:
        return Path(self.logs[name]).read_text(errors="replace")

    def stop(self, names: list[str], grace_s: float = 10.0) -> dict[str, int]:
        for n in names:
            p = self.procs[n]
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        codes = {}
        for n in names:
            p = self.procs[n]
            try:
                codes[n] = p.wait(grace_s)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                codes[n] = p.wait(5)
        return codes


def overlaps(intervals: list[tuple[int, float, float | None]], end_s: float) -> int:
    """Pairs of intervals of different drones that share any time (open ones end at end_s)."""
    iv = sorted((a, b if b is not None else end_s, u) for u, a, b in intervals)
    return sum(1 for i, (a, b, u) in enumerate(iv) for (c, d, w) in iv[i + 1:]
               if w != u and c < b)


def main(args: argparse.Namespace) -> int:
    from fleet.mission import field as mfield
    from fleet.sim.process import free_udp_block

    from fleet.trust.run import secure_run

    cfg = fconfig.load(args.config)
    field = mfield.load(args.field)
    check_agreement(cfg, field)
    run = Path(args.out) / time.strftime("mission-%Y%m%d-%H%M%S")
    run.mkdir(parents=True, exist_ok=True)
    cfg, config_path = secure_run(args.config, run, getattr(args, "plain", False))
    args = argparse.Namespace(**{**vars(args), "config": config_path})
    world_port = free_udp_block(1)
    pty_dir = str((run / "pty").resolve())
    procs = Procs(run)
    t0 = time.time()
    procs.spawn("sim", ["sim", "world", "--config", args.config, "--field", args.field,
                        "--discs", str(args.discs), "--seed", str(args.seed),
                        "--world-port", str(world_port), "--base-port-in",
                        str(free_udp_block(len(cfg.uav))), "--gripper-pty-dir", pty_dir,
                        "--gust-m-s2", str(args.gust_m_s2)])
    try:
        _wait_log(procs, "sim", "ready", 30.0)
        for u in cfg.roster:
            procs.spawn(f"peer{u}", ["peer", "--config", args.config, "--uav", str(u)])
        for k, u in enumerate(cfg.roster):
            procs.spawn(f"worker{u}", ["worker", "--config", args.config, "--uav", str(u),
                                       "--field", args.field, "--camera", "sim",
                                       "--world-port", str(world_port),
                                       "--gripper", f"{pty_dir}/gripper-{k}"])
        result = _watch(cfg, procs, world_port, args, t0)
    finally:
        order = [n for n in procs.procs if n.startswith("worker")]
        codes = procs.stop(order)
        codes |= procs.stop([n for n in procs.procs if n.startswith("peer")])
        codes |= procs.stop(["sim"])
    snap = result.get("world")
    end = time.time()
    intervals = [tuple(i) for i in (snap.zone_intervals if snap else [])]
    report = {
        "fleet": cfg.fleet, "field": args.field, "seed": args.seed, "drones": cfg.roster,
        "discs": args.discs,
        "discs_delivered": sum(d.delivered for d in snap.discs) if snap else 0,
        "picks_per_drone": {str(u): (snap.picks.get(u, 0) if snap else 0) for u in cfg.roster},
        "deliveries_per_drone": {str(u): sum(1 for v in (snap.delivered_by.values() if snap
                                                         else []) if v == u)
                                 for u in cfg.roster},
        "all_delivered_s": result.get("all_delivered_s"),
        "go_home_sent_s": result.get("go_home_first_s"),
        "completion_s": result.get("completion_s"),
        "wall_s": round(end - t0, 1),
        "stopped_because": result.get("why"),
        "final_states": result.get("states"),
        "zone_intervals": [{"uav": u, "enter_s": round(a - t0, 2),
                            "exit_s": None if b is None else round(b - t0, 2)}
                           for u, a, b in intervals],
        "zone_overlaps": overlaps(intervals, end),
        "exit_codes": codes, "logs": procs.logs, "run": str(run),
    }
    (run / "report.json").write_text(json.dumps(report, indent=2))
    ok = (report["discs_delivered"] == args.discs and report["zone_overlaps"] == 0
          and all(c == 0 for c in codes.values()))
    print(f"\nreport: {run / 'report.json'}: {report['discs_delivered']}/{args.discs} discs "
          f"delivered, completion {report['completion_s']} s, zone entries {len(intervals)}, "
          f"overlaps {report['zone_overlaps']}, exit codes "
          f"{'all 0' if all(c == 0 for c in codes.values()) else codes}", flush=True)
    return 0 if ok else 1


def _wait_log(procs: Procs, name: str, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in procs.log_text(name):
        if procs.procs[name].poll() is not None or time.monotonic() > deadline:
            raise ConfigError(name, f"did not start:\n{procs.log_text(name)[-3000:]}")
        time.sleep(0.1)


def _go_home(obs, cfg, states: dict[int, str], out: dict[str, Any], elapsed: float) -> None:
    """The operator's go_home to every drone still searching, every 3 s until all obey (a put
    sent before a daemon's session is up is lost)."""
    from fleet import messages as m
    from fleet.keys import Keys

    if all(states.get(u) in ("go_home", "landed", "abort") for u in cfg.roster):
        return
    if elapsed - out.get("go_home_sent_s", -1e9) < 3.0:
        return
    out.setdefault("go_home_first_s", round(elapsed, 1))
    out["go_home_sent_s"] = elapsed
    cmd = m.Command(verb="go_home", stamp_s=time.time(), uav=None, operator="fleet sim mission")
    obs.session.put(Keys(cfg.fleet).command("go_home"), m.encode(cmd))  # zenoh puts are thread-safe


def _watch(cfg, procs: Procs, world_port: int, args, t0: float) -> dict[str, Any]:
    from fleet.gcs.observer import Observer
    from fleet.sim.world_link import WorldClient

    out: dict[str, Any] = {"why": "time limit"}
    world = WorldClient(world_port)
    live = None
    try:
        with Observer(cfg, view_query_period_s=2.0) as obs:
            if not args.no_live:
                from rich.console import Console
                from rich.live import Live

                live = Live(console=Console(), refresh_per_second=2)
                live.start()
            next_line = 0.0
            while time.time() - t0 < args.time_limit_s:
                world.query_nowait()
                time.sleep(0.5)
                snap = world.latest_nowait()
                out["world"] = snap or out.get("world")
                view = obs.snapshot()
                states = {d["uav"]: d["state"] for d in view["drones"]}
                out["states"] = states
                delivered = sum(d.delivered for d in snap.discs) if snap else 0
                elapsed = time.time() - t0
                if snap and delivered == len(snap.discs) and out.get("all_delivered_s") is None:
                    out["all_delivered_s"] = round(elapsed, 1)
                line = (f"t {elapsed:5.0f} s  discs delivered {delivered}/{args.discs}  "
                        + "  ".join(f"uav{u} {s}" for u, s in sorted(states.items())))
                if live is not None:
                    from rich.console import Group
                    from rich.text import Text

                    from fleet.gcs.table import fleet_table
                    live.update(Group(fleet_table(view), Text(line)))
                elif elapsed >= next_line:
                    next_line = elapsed + 10.0
                    print(line, flush=True)
                if out.get("all_delivered_s") is not None and not args.search_all:
                    _go_home(obs, cfg, states, out, elapsed)
                if out.get("all_delivered_s") is not None and all(
                        states.get(u) == "landed" for u in cfg.roster):
                    out["why"], out["completion_s"] = "all delivered and landed", round(elapsed, 1)
                    break
                gone = procs.exited()
                if gone:
                    out["why"] = f"process exited: {gone}"
                    break
    finally:
        if live is not None:
            live.stop()
        world.close()
    return out
