"""Fleets of 3, 12, 24 and 48 real `fleet peer` daemons on this machine, in a full mesh of
peers and through zenoh routers (`fleet router`, sites of at most 12 drones, the routers
linked to each other, each passing the far sites' states at ``--remote-state-hz`` and their
telemetry at ``--remote-telemetry-hz``, 2 and 0.5 by default as in deploy/two-sites.toml; ``--all-states`` adds routers passing every state),
measured in the same run.  Prints one JSON object::

    {"mesh": {"3": {"cpu_pct", "cpu_max_pct", "rss_mb", "fanin_p50_ms", "fanin_p99_ms",
                    "acquire_p50_ms", "busiest_msgs_s", "busiest", "routers_cpu_pct", ...},
              "12": ..., "24": ..., "48": ...},
     "routers": {...}, "cpu_growth_3_to_48": {"mesh": x, "routers": y}, "target": ...}

- cpu_pct / rss_mb: each daemon's CPU (user + system, % of one core, from /proc over the
  measuring window) and resident memory, mean over the daemons (``cpu_max_pct``: the busiest);
  the routers' own figures are ``routers_cpu_pct`` and ``routers_rss_mb``;
- fanin: the compact state message's latency from its sender to a receiver, here a probe
  session joined as the ground station joins (a peer of every drone in the mesh, a client of
  the first router otherwise), from the send time in the frame's MAVLink 2 signature (same
  machine, same clock) to its arrival;
- acquire_p50_ms: drone 1's uncontended drop-zone lease, request -> enter as `fleet zone hold`
  prints them (first cycle dropped);
- busiest_msgs_s: socket read and write calls per second of the busiest process (daemon or
  router; /proc/PID/io: zenoh sends the express state messages one per call);
- cpu_growth_3_to_48: cpu_pct at the largest size over cpu_pct at 3 (target: at most 3 through
  routers); ``saturated`` (the whole machine busier than 95 % over the window, other users'
  processes included) marks a size whose per-daemon CPU is what the machine could give, not
  what the daemon wanted: ``fanin_rate_hz`` below ``fanin_expected_hz`` shows states lost,
  ``fanin_near_hz_per_drone`` and ``fanin_far_hz_per_drone`` where (a router's 2 Hz
  downsampling of a 10 Hz stream passes about 1.7 a second: a minimum interval, not a rate).

Heavy (about 90 daemons in all): run it alone; ``--sizes 3,12`` for a shorter run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import msgspec  # noqa: E402

from fleet import config  # noqa: E402
from fleet.mavlink.state import mavlink_time  # noqa: E402

FLEET = [sys.executable, "-m", "fleet.cli_main"]
SITE_SIZE = 12
TICK = os.sysconf("SC_CLK_TCK")
EPOCH_2015 = -mavlink_time(0.0) / 100_000  # mavlink_time(w) = (w - EPOCH_2015) * 1e5


def pct(xs: list[float], q: float) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    return round(s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))], 2)


def spawn(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(FLEET + args, stdout=open(log, "wb"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def fleet_file(n: int, topo: str, tmp: Path, remote_hz: float = 0.0,
               remote_tel_hz: float = 0.0) -> tuple[config.FleetConfig, Path]:
    from tests.ports import free_ports

    name = f"{topo[0]}{n}"
    if topo == "mesh":
        ports = free_ports(n)
        cfg = config.local_fleet(n, ports[0], fleet=name, sock_dir=str(tmp))
        uavs = [msgspec.structs.replace(u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
                                        connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)])
                for i, u in enumerate(cfg.uav)]
        cfg = msgspec.structs.replace(cfg, uav=uavs)
    else:
        k = math.ceil(n / SITE_SIZE)
        ports = free_ports(k)
        ep = [f"tcp/127.0.0.1:{p}" for p in ports]
        cfg = config.local_fleet(n, 1, fleet=name, sock_dir=str(tmp))
        uavs = [msgspec.structs.replace(u, listen=[], connect=[], site=f"s{i // SITE_SIZE}")
                for i, u in enumerate(cfg.uav)]
        cfg = msgspec.structs.replace(
            cfg, uav=uavs, gcs=config.Gcs(site="s0"),
            site=[config.Site(name=f"s{j}", connect=[ep[j]]) for j in range(k)],
            router=[config.Router(name=f"r{j}", listen=[ep[j]], connect=ep[:j],
                                  remote_state_hz=remote_hz,
                                  remote_telemetry_hz=remote_tel_hz) for j in range(k)])
    path = tmp / f"{name}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path


def machine_busy() -> tuple[float, float]:
    """(busy, total) jiffies of the whole machine (/proc/stat), every process included."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + v[4]
    return sum(v) - idle, sum(v)


def proc_sample(pid: int) -> tuple[float, int, float]:
    """(cpu seconds, read+write calls, rss MB) of ``pid``."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / TICK
    calls = 0
    with open(f"/proc/{pid}/io") as f:
        for line in f:
            k, v = line.split(":")
            if k in ("syscr", "syscw"):
                calls += int(v)
    rss_mb = 0.0
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss_mb = int(line.split()[1]) / 1024
    return cpu_s, calls, rss_mb


class Probe:
    """A session joined as the ground station joins; records state fan-in latencies."""

    def __init__(self, cfg: config.FleetConfig) -> None:
        from fleet.keys import Keys
        from fleet.peer import zconf

        self.lat_ms: list[float] = []
        self.per_uav: Counter[str] = Counter()  # states heard per drone (its key's uav part)
        self.on = False
        from fleet.trust.files import default_operator

        self.session = zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(),
                                          "bench probe")

        def cb(sample) -> None:
            if self.on:
                frame = sample.payload.to_bytes()
                stamp = int.from_bytes(frame[-12:-6], "little")
                self.lat_ms.append((time.time() - stamp / 100_000 - EPOCH_2015) * 1000)
                self.per_uav[str(sample.key_expr).rsplit("/", 2)[1]] += 1

        self.sub = self.session.declare_subscriber(Keys(cfg.fleet).uav_all("state"),
                                                   zconf.direct(cb))

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def acquisitions(path: Path, log: Path, cycles: int) -> list[float]:
    p = spawn(["zone", "hold", "--config", str(path), "--uav", "1", "--seconds", "0.01",
               "--cycles", str(cycles), "--timeout", "30", "--json"], log)
    try:
        p.wait(30 + 5 * cycles)
    finally:
        stop([p])
    evs = [json.loads(x) for x in log.read_text().splitlines() if x.startswith("{")]
    req, out = None, []
    for ev in evs:
        if ev.get("event") == "request":
            req = ev["t"]
        elif ev.get("event") == "enter" and req is not None:
            out.append((ev["t"] - req) * 1000)
            req = None
    return out[1:]


def wait_fleet(cfg: config.FleetConfig, timeout_s: float) -> int:
    """Until every daemon sees every drone alive (or stale: a late state on a loaded machine);
    the number of (daemon, drone) pairs still lost or unknown at the deadline (0: all seen)."""
    from tests import lease_check as lc

    deadline, missing = time.monotonic() + timeout_s, -1
    while time.monotonic() < deadline:
        if all(os.path.exists(cfg.local_endpoint(u).split("/", 1)[1]) for u in cfg.roster):
            views = lc.views(cfg, timeout_s=2.0)
            if views is not None:
                missing = sum(m.status not in ("alive", "stale")
                              for v in views.values() for m in v.members)
                if missing == 0:
                    return 0
        time.sleep(0.5)
    return missing


def expected_hz(cfg: config.FleetConfig) -> float:
    """States per second the probe should hear: every drone at the state rate, the drones of
    the other sites at their routers' ``remote_state_hz`` when that is set."""
    if not cfg.site:
        return len(cfg.roster) * cfg.rates.state_hz
    near = sum(u.site == cfg.gcs.site for u in cfg.uav)
    far_hz = cfg.router[0].remote_state_hz or cfg.rates.state_hz
    return near * cfg.rates.state_hz + (len(cfg.uav) - near) * far_hz


def site_rates(cfg: config.FleetConfig, per_uav: Counter[str], dt: float) -> dict[str, object]:
    """States a second the probe heard per drone: mean over the drones of its own site (all, in
    the mesh) and over the far sites' drones (``None`` in the mesh)."""
    near = [u.id for u in cfg.uav if not cfg.site or u.site == cfg.gcs.site]
    far = [u.id for u in cfg.uav if u.id not in near]

    def mean(ids: list[int]) -> float | None:
        return round(sum(per_uav[str(u)] for u in ids) / len(ids) / dt, 2) if ids else None

    return {"fanin_near_hz_per_drone": mean(near), "fanin_far_hz_per_drone": mean(far)}


def run_one(n: int, topo: str, tmp: Path, window_s: float, cycles: int,
            remote_hz: float = 0.0, remote_tel_hz: float = 0.0) -> dict[str, object]:
    cfg, path = fleet_file(n, topo, tmp, remote_hz, remote_tel_hz)
    routers, daemons = [], []
    probe = None
    try:
        for r in cfg.router:
            log = tmp / f"{cfg.fleet}-{r.name}.log"
            routers.append(spawn(["router", "--config", str(path), "--name", r.name], log))
            deadline = time.monotonic() + 60
            while " up (zid" not in log.read_text():
                if time.monotonic() > deadline or routers[-1].poll() is not None:
                    raise RuntimeError(f"router {r.name} did not start: {log.read_text()}")
                time.sleep(0.05)
        for u in cfg.roster:
            daemons.append(spawn(["peer", "--config", str(path), "--uav", str(u)],
                                 tmp / f"{cfg.fleet}-peer{u}.log"))
        unseen = wait_fleet(cfg, 60 + 3 * n)
        probe = Probe(cfg)
        time.sleep(2.0)  # settle: the probe's links and the first states
        before = {p.pid: proc_sample(p.pid) for p in routers + daemons}
        m0 = machine_busy()
        probe.on = True
        t0 = time.monotonic()
        time.sleep(window_s)
        probe.on = False
        dt = time.monotonic() - t0
        after = {p.pid: proc_sample(p.pid) for p in routers + daemons}
        m1 = machine_busy()
        busy_pct = 100 * (m1[0] - m0[0]) / max(1, m1[1] - m0[1])
        cpu = {pid: (after[pid][0] - before[pid][0]) / dt * 100 for pid in after}
        calls = {pid: (after[pid][1] - before[pid][1]) / dt for pid in after}
        names = {p.pid: f"router r{i}" for i, p in enumerate(routers)}
        names.update({p.pid: f"peer {u}" for u, p in zip(cfg.roster, daemons)})
        d_pids = [p.pid for p in daemons]
        r_pids = [p.pid for p in routers]
        busiest = max(calls, key=calls.get)
        acq = acquisitions(path, tmp / f"{cfg.fleet}-hold.log", cycles)
        return {
            "drones": n, "routers": len(routers),
            "cpu_pct": round(sum(cpu[p] for p in d_pids) / n, 2),
            "cpu_max_pct": round(max(cpu[p] for p in d_pids), 2),
            "rss_mb": round(sum(after[p][2] for p in d_pids) / n, 1),
            "fanin_p50_ms": pct(probe.lat_ms, 0.5), "fanin_p99_ms": pct(probe.lat_ms, 0.99),
            "fanin_samples": len(probe.lat_ms),
            "fanin_rate_hz": round(len(probe.lat_ms) / dt, 1),
            "fanin_expected_hz": expected_hz(cfg),
            **site_rates(cfg, probe.per_uav, dt),
            "remote_state_hz": remote_hz if topo == "routers" else None,
            "remote_telemetry_hz": remote_tel_hz if topo == "routers" else None,
            "acquire_p50_ms": pct(acq, 0.5), "acquire_samples": len(acq),
            "busiest_msgs_s": round(calls[busiest]), "busiest": names[busiest],
            "routers_cpu_pct": round(sum(cpu[p] for p in r_pids) / len(r_pids), 2)
            if r_pids else None,
            "routers_rss_mb": round(sum(after[p][2] for p in r_pids) / len(r_pids), 1)
            if r_pids else None,
            "window_s": round(dt, 2),
            "unseen_at_start": unseen,  # (daemon, drone) pairs not yet seen: 0 = a full view
            "fleet_cpu_pct": round(sum(cpu.values()), 1),  # all its processes, % of one core
            "machine_busy_pct": round(busy_pct, 1),  # every process of the machine, all cores
            # the machine had no CPU to spare: the per-daemon figures are what it could give
            "saturated": busy_pct > 95.0,
        }
    finally:
        if probe is not None:
            probe.close()
        stop(daemons)
        stop(routers)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="3,12,24,48")
    ap.add_argument("--window-s", type=float, default=10.0)
    ap.add_argument("--cycles", type=int, default=12)
    ap.add_argument("--remote-state-hz", type=float, default=2.0,
                    help="the routers' remote_state_hz (the far sites' states; 0: all)")
    ap.add_argument("--remote-telemetry-hz", type=float, default=0.5,
                    help="the routers' remote_telemetry_hz (the far sites' telemetry; 0: all)")
    ap.add_argument("--all-states", action="store_true",
                    help="also through routers passing every state (routers_all_states)")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    topos = {"mesh": ("mesh", 0.0, 0.0),
             "routers": ("routers", args.remote_state_hz, args.remote_telemetry_hz)}
    if args.all_states:
        topos["routers_all_states"] = ("routers", 0.0, 0.0)
    out: dict[str, dict[str, object]] = {t: {} for t in topos}
    with tempfile.TemporaryDirectory(prefix="fleet-scale-") as d:
        for n in sizes:  # every shape in turn at each size: all meet the same load
            for name, (topo, hz, tel_hz) in topos.items():
                out[name][str(n)] = run_one(n, topo, Path(d), args.window_s, args.cycles, hz,
                                            tel_hz)
                print(f"{name} {n}: {json.dumps(out[name][str(n)])}", file=sys.stderr,
                      flush=True)
    lo, hi = str(sizes[0]), str(sizes[-1])
    out[f"cpu_growth_{lo}_to_{hi}"] = {
        t: round(out[t][hi]["cpu_pct"] / max(out[t][lo]["cpu_pct"], 1e-6), 2) for t in topos}
    out["target"] = {"routers_cpu_growth_max": 3.0, "load_avg_1m": os.getloadavg()[0],
                     "cpus": os.cpu_count(), "remote_state_hz": args.remote_state_hz,
                     "remote_telemetry_hz": args.remote_telemetry_hz}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
