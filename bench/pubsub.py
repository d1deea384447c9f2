"""Latency of the compact state message between two processes, ours against bare zenoh and a
bare UDP socket, plus a daemon's CPU and memory in a 3-drone fleet at 10 Hz.

Prints one JSON object:
{"ours": {"p50_us", "p99_us", "n"}, "secured": {...}, "zenoh": {...}, "udp": {...},
 "ratio_vs_zenoh": ..., "ratio_secured_vs_plain": ...,
 "daemon": {"cpu_pct", "rss_mb", "state_hz"}, "daemon_secured": {...}}

"secured" is "ours" on the secured fleet (mutual TLS, the roster's access control, per-drone
signing keys), interleaved with the others in the same run; "ours" runs in plain mode.

One-way latency uses CLOCK_MONOTONIC, which every process on a Linux machine shares.  "ours" is
the full path: StateEncoder + the daemon's publisher in the sender, and zenoh callback -> key
check -> signature check and decode -> the latest-state slot the fleet view reads, in a real
Daemon (running its owner loop) in the receiver.
"zenoh" sends the same frame with the same publisher options and timestamps it in the
subscriber callback.  "udp" sends it over a loopback datagram socket.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

N_MSGS = 2000  # per path
RATE_HZ = 300.0  # all paths together, paced with sleeps (a spinning sender would starve the
# receivers on 2 cores); each frame has landed long before the next is sent


def pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fleet_file(tmp: Path, n: int, secure: bool = False) -> Path:
    """A loopback fleet file; ``secure``: fresh keys, mutual TLS, the roster's access control
    (what a real fleet runs), else plain mode."""
    import msgspec

    from fleet import config
    from fleet.trust.run import make_keys

    ports = [free_port() for _ in range(n)]
    cfg = config.local_fleet(n, ports[0], fleet="bench", sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
                                    connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)])
            for i, u in enumerate(cfg.uav)]
    tmp.mkdir(parents=True, exist_ok=True, mode=0o700)
    cfg = msgspec.structs.replace(cfg, uav=uavs)
    if secure:
        cfg = config.secured(cfg, str(make_keys(tmp / "keys", cfg, ["bench"])), ["bench"])
    path = tmp / "bench.toml"
    path.write_text(config.dumps(cfg))
    return path


# -- receivers (run as subprocesses) ----------------------------------------------------------
def until_stdin_closed(seconds: float) -> threading.Event:
    """Set when the sender closes our stdin (all sent), or after ``seconds`` at the latest:
    a receiver's window does not depend on how long the others took to start."""
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
    timer = threading.Timer(seconds, done.set)
    timer.daemon = True  # must not keep the receiver alive once it has printed
    timer.start()
    return done


def recv_ours(path: str, seconds: float) -> list[tuple[int, float]]:
    from fleet import config
    from fleet.peer.daemon import Daemon

    got: list[tuple[int, float]] = []
    d = Daemon(config.load(path), 2)

    def stored(frame: bytes, s, t_mono: float) -> None:  # verified, decoded, kept for the view
        if s.uav == 1:
            got.append((frame[4], time.monotonic()))

    d.latest.stored = stored  # type: ignore[method-assign]
    d.open()
    done = until_stdin_closed(seconds)
    threading.Thread(target=lambda: (done.wait(), d.stop()), daemon=True).start()
    print("ready", flush=True)
    d.run()
    d.close()
    return got


def recv_zenoh(path: str, seconds: float) -> list[tuple[int, float]]:
    import zenoh

    from fleet import config
    from fleet.peer import zconf

    cfg = config.load(path)
    got: list[tuple[int, float]] = []
    s = zenoh.open(zconf.fleet_config(cfg.zenoh, cfg.uav[1].listen, cfg.uav[1].connect))
    # a direct callback, as the daemon's own (zconf.direct): the same zenoh path for both
    sub = s.declare_subscriber("bare/state", zconf.direct(
        lambda smp: got.append((smp.payload.to_bytes()[4], time.monotonic()))))
    done = until_stdin_closed(seconds)
    print("ready", flush=True)
    done.wait()
    sub.undeclare()
    s.close()
    return got


def recv_udp(port: int, seconds: float) -> list[tuple[int, float]]:
    got: list[tuple[int, float]] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        s.settimeout(0.2)
        done = until_stdin_closed(seconds)
        print("ready", flush=True)
        while not done.is_set():
            try:
                data = s.recv(2048)
            except TimeoutError:
                continue
            got.append((data[4], time.monotonic()))
    return got


# -- senders (in this process) ------------------------------------------------------------------
def start_receiver(args: list[str]) -> subprocess.Popen[str]:
    p = subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE,
                         stdin=subprocess.PIPE, text=True)
    assert p.stdout is not None
    line = p.stdout.readline()
    if line.strip() != "ready":
        raise RuntimeError(f"receiver did not start: {line!r}")
    return p


def match(sent: list[tuple[int, float]], got: list[tuple[int, float]]) -> list[float]:
    """Pair the i-th sent and received frame by MAVLink sequence number, in order."""
    lat, j = [], 0
    for seq, t_rx in got:
        while j < len(sent) and sent[j][0] != seq:
            j += 1
        if j == len(sent):
            break
        lat.append((t_rx - sent[j][1]) * 1e6)
        j += 1
    return lat


KINDS = ("udp", "zenoh", "ours", "secured")


def measure(tmp: Path) -> dict[str, list[float]]:
    """All three paths in one interleaved run: the sender takes turns (udp, zenoh, ours, udp,
    ...), so a noisy neighbour on this shared machine slows each path alike.  Every path has its
    own receiver process and its own pair of zenoh sessions (separate fleet files)."""
    import zenoh

    from fleet import config
    from fleet.mavlink.state import CompactState
    from fleet.peer import zconf
    from fleet.peer.daemon import Daemon

    seconds = 600.0  # at most: each receiver stops when its stdin is closed (all sent)
    paths = {k: fleet_file(tmp / k, 2, secure=k == "secured") for k in ("zenoh", "ours",
                                                                        "secured")}
    port = free_port()
    rx = {
        "udp": start_receiver(["--recv", "udp", "--port", str(port), "--seconds", str(seconds)]),
        "zenoh": start_receiver(["--recv", "zenoh", "--config", str(paths["zenoh"]),
                                 "--seconds", str(seconds)]),
        "ours": start_receiver(["--recv", "ours", "--config", str(paths["ours"]),
                                "--seconds", str(seconds)]),
        "secured": start_receiver(["--recv", "ours", "--config", str(paths["secured"]),
                                   "--seconds", str(seconds)]),
    }
    zcfg, ocfg = config.load(paths["zenoh"]), config.load(paths["ours"])
    frame = _frame(zcfg)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s = zenoh.open(zconf.fleet_config(zcfg.zenoh, zcfg.uav[0].listen, zcfg.uav[0].connect))
    pub = s.declare_publisher("bare/state", congestion_control=zenoh.CongestionControl.DROP,
                              priority=zenoh.Priority.DATA_HIGH, express=True)
    d = Daemon(ocfg, 1)
    d.open()
    enc, dpub, clock = d._encoder, d._state_pub, d.clock
    ds = Daemon(config.load(paths["secured"]), 1)
    ds.open()
    seq = [0]

    def bare_frame() -> bytes:
        seq[0] = (seq[0] + 1) & 0xFF
        return frame[:4] + bytes([seq[0]]) + frame[5:]

    def send_udp() -> int:
        tx.sendto(f := bare_frame(), ("127.0.0.1", port))
        return f[4]

    def send_zenoh() -> int:
        pub.put(f := bare_frame())
        return f[4]

    def send_ours() -> int:
        f = enc.encode(CompactState(1, 0), clock.wall())
        dpub.put(f)
        return f[4]

    def send_secured() -> int:
        f = ds._encoder.encode(CompactState(1, 0), ds.clock.wall())
        ds._state_pub.put(f)
        return f[4]

    sends = {"udp": send_udp, "zenoh": send_zenoh, "ours": send_ours, "secured": send_secured}
    time.sleep(1.0)  # links up
    sent: dict[str, list[tuple[int, float]]] = {k: [] for k in KINDS}
    period = 1.0 / RATE_HZ
    t_next = time.monotonic()
    for i in range(len(KINDS) * N_MSGS):
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        kind = KINDS[i % len(KINDS)]
        t0 = time.monotonic()
        sent[kind].append((sends[kind](), t0))
        t_next += period
    d.close()
    ds.close()
    pub.undeclare()
    s.close()
    tx.close()
    out: dict[str, list[float]] = {}
    time.sleep(1.0)  # the last frames land
    for p in rx.values():
        assert p.stdin is not None
        p.stdin.close()
    for kind, p in rx.items():
        assert p.stdout is not None
        text = p.stdout.read()
        p.wait(60)
        lat = match(sent[kind], [tuple(x) for x in json.loads(text)])  # type: ignore[misc]
        if len(lat) < 0.9 * N_MSGS:
            raise RuntimeError(f"{kind}: only {len(lat)} of {N_MSGS} frames matched")
        out[kind] = lat
    return out


def _frame(cfg) -> bytes:
    from fleet.mavlink.state import CompactState, StateEncoder

    return StateEncoder(1, cfg.signing_key(), time.time()).encode(CompactState(1, 0), time.time())


def daemon_cost(path: Path, seconds: float = 10.0) -> dict[str, float]:
    from fleet import config

    cfg = config.load(path)
    procs = [subprocess.Popen([sys.executable, "-m", "fleet.cli_main", "peer", "--config",
                               str(path), "--uav", str(u)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, cwd=ROOT) for u in cfg.roster]
    try:
        time.sleep(3.0)  # start-up and imports are not the steady state
        tick = os.sysconf("SC_CLK_TCK")

        def cpu(pid: int) -> float:
            f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(f[11]) + int(f[12])) / tick

        c0 = {p.pid: cpu(p.pid) for p in procs}
        t0 = time.monotonic()
        time.sleep(seconds)
        dt = time.monotonic() - t0
        cpu_pct = max((cpu(p.pid) - c0[p.pid]) / dt * 100 for p in procs)
        rss = max(int(next(line.split()[1] for line in
                           Path(f"/proc/{p.pid}/status").read_text().splitlines()
                           if line.startswith("VmRSS"))) / 1024 for p in procs)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(10)
    return {"cpu_pct": round(cpu_pct, 2), "rss_mb": round(rss, 1),
            "state_hz": cfg.rates.state_hz, "drones": len(procs)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--recv", choices=["ours", "zenoh", "udp"])
    ap.add_argument("--config")
    ap.add_argument("--port", type=int)
    ap.add_argument("--seconds", type=float, default=10)
    a = ap.parse_args()
    if a.recv == "ours":
        print(json.dumps(recv_ours(a.config, a.seconds)))
        return 0
    if a.recv == "zenoh":
        print(json.dumps(recv_zenoh(a.config, a.seconds)))
        return 0
    if a.recv == "udp":
        print(json.dumps(recv_udp(a.port, a.seconds)))
        return 0
    from fleet import log

    log.setup(level="WARNING")
    with tempfile.TemporaryDirectory() as tmp:
        result: dict = {}
        for kind, lat in measure(Path(tmp)).items():
            result[kind] = {"p50_us": round(pct(lat, 0.5), 1), "p99_us": round(pct(lat, 0.99), 1),
                            "n": len(lat)}
        result["ratio_vs_zenoh"] = round(result["ours"]["p50_us"] / result["zenoh"]["p50_us"], 3)
        result["ratio_p99_vs_zenoh"] = round(
            result["ours"]["p99_us"] / result["zenoh"]["p99_us"], 3)
        result["ratio_secured_vs_plain"] = round(
            result["secured"]["p50_us"] / result["ours"]["p50_us"], 3)
        result["ratio_p99_secured_vs_plain"] = round(
            result["secured"]["p99_us"] / result["ours"]["p99_us"], 3)
        result["daemon"] = daemon_cost(fleet_file(Path(tmp) / "cost", 3))
        result["daemon_secured"] = daemon_cost(fleet_file(Path(tmp) / "cost_s", 3, secure=True))
    result["targets"] = {"ratio_vs_zenoh_max": 1.3, "cpu_pct_max": 5.0, "rss_mb_max": 80.0,
                         "ratio_secured_vs_plain_max": 1.15}
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
