"""How much the recorder (`fleet gcs record`, a real process) keeps up with, beside what a fleet
of 3 and of 24 drones says.

A publisher in this process plays the fleet: N drones' signed compact states at the fleet's
state rate and their telemetry at its telemetry rate, on their own keys, from one zenoh peer
that the recorder connects to.  For each fleet size it measures the recorder's CPU (% of one
core) and memory while it records that traffic; then it offers traffic of 24 drones sped up
(every step doubles the rate) until the recorder drops a message or falls behind, and reports
the highest rate it kept up with.  Prints one JSON object:

{"fleet": {"3": {"offered_msg_s", "recorded_msg_s", "dropped", "cpu_pct", "rss_mb"}, "24": ...},
 "capacity_msg_s": ..., "ratio_capacity_vs_24_drones": ..., "steps": [...]}

``--quick`` runs each step for 2 s instead of 5.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def fleet_file(tmp: Path, n: int, port: int) -> Path:
    import msgspec

    from fleet import config

    cfg = config.local_fleet(n, port, fleet="bench", sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(u, listen=[f"tcp/127.0.0.1:{port}"] if i == 0 else [],
                                    connect=[]) for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs)
    path = tmp / f"bench-{n}.toml"
    path.write_text(config.dumps(cfg))
    return path


def proc_usage(pid: int) -> tuple[float, float]:
    """(CPU seconds, RSS MB) of a process."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu_s = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    with open(f"/proc/{pid}/status") as f:
        rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
    return cpu_s, rss / 1024


def step(path: Path, cfg, n: int, speed: float, seconds: float, tmp: Path) -> dict:
    import zenoh

    from fleet.wire import messages as m
    from fleet.keys import Keys
    from fleet.mavlink.state import CompactState, StateEncoder
    from fleet.peer import zconf

    out = tmp / f"rec-{n}-{speed:g}.mcap"
    session = zenoh.open(zconf.fleet_config(cfg.zenoh, cfg.uav[0].listen, []))
    rec = subprocess.Popen([sys.executable, "-m", "fleet.cli_main", "--log-level", "WARNING",
                            "gcs", "record", "--config", str(path), "--out", str(out)],
                           stdout=subprocess.PIPE, text=True, cwd=ROOT,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
    keys = Keys(cfg.fleet)
    try:
        probe = session.declare_publisher(keys.uav(1, "telemetry"))
        deadline = time.monotonic() + 20
        while not probe.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        probe.undeclare()
        time.sleep(0.3)
        encs = {u: StateEncoder(u, cfg.signing_key(), time.time()) for u in range(1, n + 1)}
        pubs = {u: (session.declare_publisher(keys.uav(u, "state")),
                    session.declare_publisher(keys.uav(u, "telemetry"))) for u in encs}
        state_dt = 1.0 / (cfg.rates.state_hz * speed)
        tel_every = max(1, round(cfg.rates.state_hz / cfg.rates.telemetry_hz))
        cpu0, _ = proc_usage(rec.pid)
        t0 = time.monotonic()
        sent, k, rss = 0, 0, 0.0
        while time.monotonic() - t0 < seconds:
            for u, (sp, tp) in pubs.items():
                sp.put(encs[u].encode(CompactState(u, 3, 22.3 + u * 1e-4, 39.1, 13.0),
                                      time.time()))
                sent += 1
                if k % tel_every == 0:
                    tp.put(m.encode(m.Telemetry(uav=u, stamp_s=time.time(), state=3)))
                    sent += 1
            k += 1
            delay = t0 + k * state_dt - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        elapsed = time.monotonic() - t0
        cpu1, rss = proc_usage(rec.pid)
        time.sleep(1.0)  # what is queued is written within this (else: it fell behind)
        rec.send_signal(signal.SIGTERM)
        stats = json.loads(rec.communicate(timeout=60)[0].strip().splitlines()[-1])
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
        session.close()
        out.unlink(missing_ok=True)
    written = stats["written"] - stats["channels"].get("/alive", 0)
    written -= sum(v for t, v in stats["channels"].items() if t.endswith("/location"))
    return {"drones": n, "speed": speed, "offered_msg_s": round(sent / elapsed, 1),
            "recorded_msg_s": round(written / elapsed, 1), "offered": sent, "recorded": written,
            "dropped": stats["dropped"], "cpu_pct": round(100 * (cpu1 - cpu0) / elapsed, 1),
            "rss_mb": round(rss, 1)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    from fleet import config
    from tests.ports import free_port

    seconds = 2.0 if args.quick else 5.0
    result: dict = {"fleet": {}, "steps": []}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for n in (3, 24):
            path = fleet_file(tmp, n, free_port())
            s = step(path, config.load(path), n, 1.0, seconds, tmp)
            result["fleet"][str(n)] = s
        path = fleet_file(tmp, 24, free_port())
        cfg = config.load(path)
        capacity = 0.0
        for speed in (2, 4, 8, 16, 32, 64):
            s = step(path, cfg, 24, float(speed), seconds, tmp)
            result["steps"].append(s)
            kept = s["dropped"] == 0 and s["recorded"] >= s["offered"]
            if not kept:
                break
            capacity = s["recorded_msg_s"]
            if s["offered_msg_s"] < 0.8 * 24 * speed * (cfg.rates.state_hz +
                                                        cfg.rates.telemetry_hz):
                break  # the publisher itself cannot offer more here
    result["capacity_msg_s"] = capacity
    fleet24 = result["fleet"]["24"]["offered_msg_s"]
    result["ratio_capacity_vs_24_drones"] = round(capacity / fleet24, 2) if fleet24 else None
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
