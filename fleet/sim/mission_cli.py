"""``fleet sim mission``: a whole simulated mission on this machine, in real time, then a report.

It starts, each as a real process in its own process group with its log in the run folder
(:mod:`fleet.sim.procs`: none outlives the launcher, even a SIGKILLed one):

* ``fleet sim world`` (:mod:`fleet.sim.mission_world`): the N simulated PX4 vehicles at the
  plan's homes, the discs of a seeded layout, the wind (seeded gusts), the grippers on ptys, the
  world channel, and the truth file for the report (:mod:`fleet.sim.truth`);
* one ``fleet peer`` per roster drone (the fleet file's loopback endpoints);
* one ``fleet sim camera`` per drone (:mod:`fleet.sim.camera_server`): its camera, rendered
  from the vehicle's true pose, served on a Unix socket in the run folder;
* one ``fleet worker`` per drone, with that camera (``--camera sim:SOCKET``) and the pty
  gripper.

The fleet decides when it is done: nobody sends go_home.  The drones search their areas,
sharing the work, and go home when it is done; with ``--discs-known N`` the workers go home as
soon as the fleet's own reported deliveries reach N.  The launcher watches with the ground
station's observer (a rich Live table, or a line every 10 s with ``--no-live``) and stops when
every drone has landed (a drone whose worker or daemon process is gone counts once it is on the
ground), at ``--time-limit-s``, on SIGTERM/SIGINT/SIGHUP, or when a process exits (unless
``--survive-losses``: fault tests kill processes on purpose).  Workers get SIGTERM first, then
the cameras, the peers, the recorder, then the simulator.  The run folder gets ``report.json``
(:mod:`fleet.sim.report`), ``field.png`` and ``picks.png`` (:mod:`fleet.sim.pictures`),
``mission.mcap`` (the ground station's recording, :mod:`fleet.gcs.record`), ``live.json`` (the
states, every loop) and ``pids.json``.  Real time only: PX4's behaviour is never sped up.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from fleet import config as fconfig, log
from fleet.errors import ConfigError
from fleet.sim import truth as struth
from fleet.sim.procs import Procs, Stopped, StopSignals

_log = log.get("fleet.sim.mission")
MAP_PORT = 8780


def register(sub) -> None:
    p = sub.add_parser("mission", help="a whole simulated mission: sim, peers, workers, report")
    add_arguments(p)
    p.set_defaults(func=main)


def add_arguments(p) -> None:
    """The mission's options (``fleet demo`` offers the same)."""
    p.add_argument("-c", "--config", default="deploy/local.toml")
    p.add_argument("--field", default="deploy/field-paper.toml")
    p.add_argument("--discs", type=int, default=6, help="discs the simulator lays out")
    p.add_argument("--discs-known", type=int, default=0,
                   help="tell the fleet how many discs to expect (0: unknown, search it all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit-s", type=float, default=600.0)
    p.add_argument("--speedup", choices=["none"], default="none",
                   help="real time only: PX4's behaviour is never sped up")
    p.add_argument("--out", default="runs", help="folder for the run folder")
    p.add_argument("--no-live", action="store_true", help="log lines instead of a live table")
    p.add_argument("--wind-m-s", type=float, default=3.0, help="mean wind (0: calm)")
    p.add_argument("--wind-gust-m-s", type=float, default=1.0, help="spread of the gusts' speed")
    p.add_argument("--wind-from-deg", type=float, default=None,
                   help="where the wind blows from (default: from the seed)")
    p.add_argument("--gust-m-s2", type=float, default=0.0,
                   help="an extra unmodelled gust acceleration (spread)")
    p.add_argument("--map-port", type=int, default=MAP_PORT,
                   help="serve the live map (`fleet gcs serve`) on 127.0.0.1 at this port (taken: "
                        "a free one; 0: no map)")
    p.add_argument("--plain", action="store_true",
                   help="no TLS and no access control (tests only); by default a plain fleet "
                        "file is flown secured with fresh keys made for this run")
    p.add_argument("--survive-losses", action="store_true",
                   help="a process that exits does not end the mission (fault tests)")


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


def _world_args(args, cfg, world_port: int, pty_dir: str, truth: Path) -> list[str]:
    from fleet.sim.process import free_udp_block

    out = ["sim", "world", "--config", args.config, "--field", args.field,
           "--discs", str(args.discs), "--seed", str(args.seed), "--world-port", str(world_port),
           "--base-port-in", str(free_udp_block(len(cfg.uav))), "--gripper-pty-dir", pty_dir,
           "--gust-m-s2", str(args.gust_m_s2), "--wind-m-s", str(args.wind_m_s),
           "--wind-gust-m-s", str(args.wind_gust_m_s), "--truth-file", str(truth)]
    if args.wind_from_deg is not None:
        out += ["--wind-from-deg", str(args.wind_from_deg)]
    return out


def main(args: argparse.Namespace) -> int:
    from fleet.mission import field as mfield
    from fleet.trust.run import secure_run
    from fleet.sim.process import free_udp_block

    cfg = fconfig.load(args.config)
    field = mfield.load(args.field)
    check_agreement(cfg, field)
    run = Path(args.out) / time.strftime("mission-%Y%m%d-%H%M%S")
    run.mkdir(parents=True, exist_ok=True)
    cfg, config_path = secure_run(args.config, run, args.plain)
    args = argparse.Namespace(**{**vars(args), "config": config_path})
    world_port = free_udp_block(1)
    pty_dir = str((run / "pty").resolve())
    truth_path = run / "truth.json"
    procs = Procs(run)
    cam_dir = None
    t0 = time.time()
    result: dict[str, Any] = {"why": "not started"}
    with StopSignals() as sigs:
        try:
            procs.spawn("sim", _world_args(args, cfg, world_port, pty_dir, truth_path))
            _wait_log(procs, "sim", "ready", 30.0)
            procs.spawn("recorder", ["gcs", "record", "--config", args.config, "--field",
                                     args.field, "--out", str(run / "mission.mcap")])
            for u in cfg.roster:
                procs.spawn(f"peer{u}", ["peer", "--config", args.config, "--uav", str(u)])
            if args.map_port:
                port = _map_port(args.map_port)
                procs.spawn("map", ["gcs", "serve", "--config", args.config, "--field",
                                    args.field, "--port", str(port)])
                print(f"live map: http://127.0.0.1:{port}/", flush=True)
            cam_dir = Path(tempfile.mkdtemp(prefix="fleet-cam-"))  # short: a socket path <= 107
            for u in cfg.roster:
                procs.spawn(f"camera{u}", ["sim", "camera", "--uav", str(u), "--world-port",
                                           str(world_port), "--socket", str(cam_dir / f"{u}.sock"),
                                           "--seed", str(args.seed)])
            for k, u in enumerate(cfg.roster):
                procs.spawn(f"worker{u}", ["worker", "--config", args.config, "--uav", str(u),
                                           "--field", args.field,
                                           "--camera", f"sim:{cam_dir / f'{u}.sock'}",
                                           "--gripper", f"{pty_dir}/gripper-{k}",
                                           "--discs-known", str(args.discs_known)])
            result = _watch(cfg, procs, truth_path, args, t0, run)
        except Stopped as stop:
            result["why"], result["signum"] = f"signal {stop}", stop.signum
        finally:
            sigs.quiet()  # a second Ctrl-C must not cut the ordered stop short
            gone_before = procs.exited()
            codes = procs.stop_all_in_order()
            if cam_dir is not None:
                shutil.rmtree(cam_dir, ignore_errors=True)
    return _finish(cfg, args, run, procs, result, codes, gone_before, t0, field)


def _finish(cfg, args, run: Path, procs: Procs, result, codes, gone_before, t0, field) -> int:
    from fleet.mission import plan as mplan
    from fleet.sim import pictures, report as sreport

    truth = struth.read(run / "truth.json")
    rep = sreport.build(truth, result.get("events", []), cfg.roster, t0,
                        result.get("landed_s"), result.get("landed", []))
    rep |= {"fleet": cfg.fleet, "field": args.field, "seed": args.seed, "roster": cfg.roster,
            "discs": args.discs, "discs_known": args.discs_known, "wind_m_s": args.wind_m_s,
            "wind_gust_m_s": args.wind_gust_m_s, "stopped_because": result.get("why"),
            "wall_s": round(time.time() - t0, 1), "final_states": result.get("states"),
            "exit_codes": codes, "lost": gone_before, "logs": procs.logs, "run": str(run),
            "recording": {"path": str(run / "mission.mcap"), "exit_code": codes.get("recorder")}}
    rep |= _compat(truth, cfg.roster, t0, rep)
    pics = {}
    if truth is not None:
        plan = mplan.build_plan(field, len(cfg.roster))
        pics["field"] = str(pictures.field_picture(plan, truth, run / "field.png"))
        pics["picks"] = str(pictures.picks_picture(truth, t0, run / "picks.png"))
    rep["pictures"] = pics
    (run / "report.json").write_text(json.dumps(rep, indent=2))
    clean = all(c == 0 for n, c in codes.items() if n not in gone_before)
    ok = (rep["delivered"] == args.discs and rep["max_in_drop_zone"] == 1 and clean
          and result.get("why") == "all landed")
    print(f"\nreport: {run / 'report.json'}: {rep['delivered']}/{args.discs} discs delivered, "
          f"mission {rep['mission_time_s']} s, landed {rep['landed']}, max in drop zone "
          f"{rep['max_in_drop_zone']}, min separation {rep['min_separation_m']} m, stopped: "
          f"{rep['stopped_because']}, exit codes {'all 0' if clean else codes}", flush=True)
    if "signum" in result:
        return 128 + result["signum"]
    return 0 if ok else 1


def _compat(truth: dict | None, roster: list[int], t0: float, rep: dict) -> dict:
    """The keys the report had before (per-drone picks and deliveries, zone intervals)."""
    truth = truth or {}
    iv = [tuple(i) for i in truth.get("zone_intervals", [])]
    end = truth.get("stamp_s") or time.time()
    by = truth.get("delivered_by", {})
    return {"discs_delivered": rep["delivered"], "completion_s": rep["mission_time_s"],
            "picks_per_drone": {str(u): sum(1 for g in truth.get("grasps", []) if g[1] == u)
                                for u in roster},
            "deliveries_per_drone": {str(u): sum(1 for v in by.values() if v == u)
                                     for u in roster},
            "zone_intervals": [{"uav": u, "enter_s": round(a - t0, 2),
                                "exit_s": None if b is None else round(b - t0, 2)}
                               for u, a, b in iv],
            "zone_overlaps": overlaps(iv, end)}


def _map_port(wanted: int) -> int:
    """``wanted`` when it is free on 127.0.0.1, else a free port."""
    import socket

    for port in (wanted, 0):
        with socket.socket() as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return sock.getsockname()[1]
    raise ConfigError("--map-port", "no free port on 127.0.0.1 for the live map")


def _wait_log(procs: Procs, name: str, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in procs.log_text(name):
        if procs.procs[name].poll() is not None or time.monotonic() > deadline:
            raise ConfigError(name, f"did not start:\n{procs.log_text(name)[-3000:]}")
        time.sleep(0.1)


def _drone_done(u: int, states: dict, gone: dict, truth: dict | None, flew: set) -> bool:
    """Landed by its own account, or (its worker or daemon gone) on the ground after flying."""
    if states.get(u) == "landed":
        return True
    if not ({f"worker{u}", f"peer{u}"} & set(gone)) or truth is None:
        return False
    pose = truth.get("poses", {}).get(str(u))
    return pose is not None and u in flew and pose[2] < 0.1


def _watch(cfg, procs: Procs, truth_path: Path, args, t0: float, run: Path) -> dict[str, Any]:
    from fleet.gcs.observer import Observer

    out: dict[str, Any] = {"why": "time limit", "events": [], "landed": []}
    flew: set[int] = set()
    live = None
    try:
        with Observer(cfg, view_query_period_s=2.0, keep_events=100_000) as obs:
            if not args.no_live:
                from rich.console import Console
                from rich.live import Live

                live = Live(console=Console(), refresh_per_second=2)
                live.start()
            next_line = 0.0
            while time.time() - t0 < args.time_limit_s:
                time.sleep(0.5)
                truth = struth.read(truth_path)
                view = obs.snapshot()
                out["events"] = obs.events_copy()
                states = {d["uav"]: d["state"] for d in view["drones"]}
                out["states"] = states
                for u, p in ((truth or {}).get("poses") or {}).items():
                    if p[2] > 1.0:
                        flew.add(int(u))
                delivered = sum(d["delivered"] for d in (truth or {}).get("discs", []))
                elapsed = time.time() - t0
                _write_live(run, elapsed, view, delivered)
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
                gone = procs.exited()
                out["landed"] = [u for u in cfg.roster if states.get(u) == "landed"]
                if all(_drone_done(u, states, gone, truth, flew) for u in cfg.roster):
                    out["why"], out["landed_s"] = "all landed", elapsed
                    break
                if gone and not args.survive_losses:
                    out["why"] = f"process exited: {gone}"
                    break
    finally:
        if live is not None:
            live.stop()
    return out


def _write_live(run: Path, elapsed: float, view: dict, delivered: int) -> None:
    """``live.json``: the fleet's states as the observer sees them (for tests and operators)."""
    live = {"t_s": round(elapsed, 1), "delivered_truth": delivered,
            "drones": {str(d["uav"]): {"state": d["state"], "status": d["status"],
                                       "worker_alive": d["worker_alive"]} for d in view["drones"]}}
    tmp = run / "live.json.tmp"
    tmp.write_text(json.dumps(live))
    tmp.replace(run / "live.json")


def overlaps(intervals: list[tuple[int, float, float | None]], end_s: float) -> int:
    """Pairs of intervals of different drones that share any time (open ones end at end_s)."""
    iv = sorted((a, b if b is not None else end_s, u) for u, a, b in intervals)
    return sum(1 for i, (a, b, u) in enumerate(iv) for (c, d, w) in iv[i + 1:]
               if w != u and c < b)


