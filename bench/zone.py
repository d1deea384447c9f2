"""The drop-zone lease with N = 3, 5, 9, 24 real `fleet peer` daemons on loopback, against a
bare zenoh get to N bare queryables measured in the same run.

Prints one JSON object, for each N::

    {"3": {"acquire_p50_ms", "acquire_p99_ms", "acquire_cli_p50_ms", "acquire_daemon_p50_ms",
           "contended_p50_ms", "contended_p99_ms",
           "handoff_p50_ms", "bare_get_p50_ms", "bare_get_p99_ms", "ratio",
           "messages_per_acquire", "target_messages", "contenders", ...}, "5": ..., ...}

- acquire: what a worker sees on drone 1's local interface (an in-process LocalClient: request
  put -> arrival of the "entered" update), taking turns with the bare get below so that both
  meet the same load on this shared machine; ``ratio`` = acquire_p50 / bare_get_p50 (target:
  at most 2 at N = 3);
- acquire_cli: `fleet zone hold --cycles K` for drone 1 alone, request -> enter (its own JSON
  times), first cycle dropped as warm-up; ``ratio_cli`` (a separate phase, so its load may
  differ from the bare get's);
- acquire_daemon: the protocol's part of the CLI's acquisitions, measured by drone 1's daemon
  from receiving the request to the lease being held (``daemon_acquire_ms`` of each "enter");
  ``ratio_daemon``;
- contended: ``contenders`` drones hold in turn (short holds, asking again at once); request ->
  enter, and hand-off from one holder's exit to the next holder's enter;
- messages per acquisition, in the uncontended phase: asks (each a query to N-1 remote
  voters, from the daemons' ``requester.asks`` counters), remote votes (voter answers minus
  the asker's own) and lease announcements (a spy session on ``fleet/<f>/zone/*/lease/*``,
  the daemons' own subscription, counts each put once; each reaches N-1 daemons);
- bare get: this process hosts queryable 1 and gets ``bench/q/*`` (QueryTarget.ALL,
  ConsolidationMode.NONE, the lease's QoS) from N-1 other processes each with one queryable,
  like a requester asking its N voters; the bare queryables run during the acquire phase only.

Daemons start with a short stagger; measuring starts once every daemon sees every other and
their voters are past the recovery wait.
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

SIZES = [3, 5, 9, 24]
UNCONTENDED_CYCLES = 25
CONTENDERS = 6
CONTENDED_CYCLES = 5
FLEET = [sys.executable, "-m", "fleet.cli_main"]


def pct(xs: list[float], q: float) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    return round(s[min(len(s) - 1, int(q * len(s)))], 2)


def spawn(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=open(log, "wb"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def events(log: Path) -> list[dict]:
    out = []
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("{"):
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return out


def zone_stats(cfg) -> dict[str, int]:
    from tests import lease_check as lc

    total: dict[str, int] = {}
    for stats in lc.zone_stats(cfg).values():
        for k, v in stats.items():
            total[k] = total.get(k, 0) + v
    return total


def hold(path: Path, uav: int, seconds: float, cycles: int, log: Path) -> subprocess.Popen:
    return spawn(FLEET + ["zone", "hold", "--config", str(path), "--uav", str(uav), "--seconds",
                          str(seconds), "--cycles", str(cycles), "--timeout", "60", "--json"], log)


def lease_phase(n: int, tmp: Path) -> dict[str, object]:
    import zenoh

    from fleet.peer import zconf
    from tests import lease_check as lc
    from tests.fleetfile import make

    cfg, path = make(tmp, n, fleet=f"b{n}")
    daemons = []
    spy = None
    try:
        for u in cfg.roster:
            daemons.append(spawn(FLEET + ["peer", "--config", str(path), "--uav", str(u)],
                                 tmp / f"peer{u}.log"))
            time.sleep(0.05 if n <= 9 else 0.15)
        t_up = time.monotonic()
        lc.wait_mesh(cfg, timeout_s=60)
        # voters answer "recovering" for one lease after their start
        time.sleep(max(0.0, t_up + cfg.lease.duration_s + 0.2 - time.monotonic()))
        connect = [ep for u in cfg.uav for ep in u.listen]
        spy = zenoh.open(zconf.fleet_config(cfg.zenoh, [], connect))
        puts = [0]

        def on_sample(_s: zenoh.Sample) -> None:
            puts[0] += 1

        # what every daemon subscribes to (Released, Yielded); Held goes to held/<uav>, which
        # only observers subscribe to, so it is no fleet traffic when none is watching
        sub = spy.declare_subscriber(f"fleet/{cfg.fleet}/zone/*/lease/*", on_sample)
        time.sleep(0.5)

        before, puts0 = zone_stats(cfg), puts[0]
        log = tmp / "uncontended.log"
        p = hold(path, 1, 0.01, UNCONTENDED_CYCLES, log)
        p.wait(120)
        time.sleep(0.3)  # let the last release reach the spy (a settling time, nothing waited on)
        after, puts1 = zone_stats(cfg), puts[0]
        evs = events(log)
        req = {e["cycle"]: e["t"] for e in evs if e["event"] == "request"}
        acq = [(e["t"] - req[e["cycle"]]) * 1000 for e in evs
               if e["event"] == "enter" and e["cycle"] > 1]
        acq_daemon = [e["daemon_acquire_ms"] for e in evs
                      if e["event"] == "enter" and e["cycle"] > 1 and "daemon_acquire_ms" in e]
        cycles = sum(1 for e in evs if e["event"] == "enter")
        asks = after.get("requester.asks", 0) - before.get("requester.asks", 0)
        answers = sum(after.get(k, 0) - before.get(k, 0) for k in ("voter.granted",
                                                                    "voter.refused"))
        msgs = asks * (n - 1) + (answers - asks) + (puts1 - puts0) * (n - 1)

        bare = BareFleet(n, tmp)
        try:
            local, bare_rtt = local_acquire(cfg, bare)
        finally:
            bare.close()

        k = min(CONTENDERS, n)
        logs = [tmp / f"contended{u}.log" for u in range(1, k + 1)]
        procs = [hold(path, u, 0.02, CONTENDED_CYCLES, logs[u - 1]) for u in range(1, k + 1)]
        for q in procs:
            q.wait(180)
        streams = [lc.Stream(u, logs[u - 1].read_text(errors="replace").splitlines())
                   for u in range(1, k + 1)]
        rep = lc.check(streams)
        sub.undeclare()
        return {
            "acquire_p50_ms": pct(local, 0.5), "acquire_p99_ms": pct(local, 0.99),
            "acquire_cli_p50_ms": pct(acq, 0.5), "acquire_cli_p99_ms": pct(acq, 0.99),
            "acquire_daemon_p50_ms": pct(acq_daemon, 0.5),
            "acquire_daemon_p99_ms": pct(acq_daemon, 0.99),
            "contended_p50_ms": pct([w * 1000 for w in rep.waits_s], 0.5),
            "contended_p99_ms": pct([w * 1000 for w in rep.waits_s], 0.99),
            "handoff_p50_ms": pct([h * 1000 for h in rep.handoffs_s], 0.5),
            "handoff_p99_ms": pct([h * 1000 for h in rep.handoffs_s], 0.99),
            "bare_get_p50_ms": pct(bare_rtt, 0.5), "bare_get_p99_ms": pct(bare_rtt, 0.99),
            "messages_per_acquire": round(msgs / max(1, cycles), 1),
            "target_messages": 3 * (n - 1),
            "asks_per_acquire": round(asks / max(1, cycles), 2),
            "contenders": k, "contended_entries": rep.entries, "overlaps": len(rep.overlaps),
        }
    finally:
        if spy is not None:
            spy.close()
        stop(daemons)


def local_acquire(cfg, bare: "BareFleet", cycles: int = 30) -> tuple[list[float], list[float]]:
    """Acquisition seen by an in-process worker on drone 1's local interface (request put ->
    arrival of the "entered" update), taking turns with a bare get to the bare queryables, so
    that both see the same load on this shared machine.  Returns (acquire_ms, bare_get_ms)."""
    from fleet.peer.local import LocalClient

    zone = cfg.zone[0].name
    out, rtts = [], []
    with LocalClient(cfg.local_endpoint(1)) as c:
        c.wait_daemon(10)
        for _ in range(cycles):
            rtt = bare.get_ms()
            if rtt is not None:
                rtts.append(rtt)
            c.lease_updates_nowait(zone)
            t0 = time.monotonic()
            c.request_lease(zone)
            got = None
            while got is None and time.monotonic() - t0 < 5:
                for t_rx, upd in c.wait_lease_updates(zone, 1.0):
                    if upd.holding and got is None:
                        got = t_rx
            if got is not None:
                out.append((got - t0) * 1000)
            c.release_lease(zone)
            deadline = time.monotonic() + 2
            while time.monotonic() < deadline:  # until the daemon confirms the release
                if any(u.phase == "idle" for _, u in c.wait_lease_updates(zone, 0.5)):
                    break
            time.sleep(0.005)
    return out[1:], rtts[1:]


def bare_queryable(port: int, connect: list[int], index: int) -> int:
    import zenoh

    from fleet.config import ZenohOptions
    from fleet.peer import zconf

    s = zenoh.open(zconf.fleet_config(ZenohOptions(), [f"tcp/127.0.0.1:{port}"],
                                      [f"tcp/127.0.0.1:{p}" for p in connect]))
    q = s.declare_queryable(f"bench/q/{index}", zconf.direct(lambda query: query.reply(
        f"bench/q/{index}", b"ok", express=True)))
    print("ready", flush=True)
    signal.sigwait({signal.SIGTERM, signal.SIGINT})
    q.undeclare()
    s.close()
    return 0


class BareFleet:
    """N bare queryables (this process hosts number 1, N-1 other processes one each) and a bare
    get to all of them, with the lease's QoS, like a requester asking its N voters."""

    def __init__(self, n: int, tmp: Path) -> None:
        import zenoh

        from fleet.config import ZenohOptions
        from fleet.peer import zconf
        from tests.fleetfile import free_ports

        self.n = n
        ports = free_ports(n)
        self.procs = [spawn([sys.executable, __file__, "--bare-queryable", str(ports[i - 1]),
                             "--index", str(i), "--connect",
                             ",".join(str(p) for p in ports[:i - 1])], tmp / f"bare{i}.log")
                      for i in range(2, n + 1)]
        self.s = zenoh.open(zconf.fleet_config(ZenohOptions(), [f"tcp/127.0.0.1:{ports[0]}"],
                                               []))
        self.q = self.s.declare_queryable("bench/q/1", zconf.direct(lambda query: query.reply(
            "bench/q/1", b"ok", express=True)))
        deadline = time.monotonic() + 60
        while self.get_ms(timeout_s=1.0) is None:  # until one get reaches all N
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"bare queryables: not all {n} answer")
            time.sleep(0.1)

    def get_ms(self, timeout_s: float = 2.0) -> float | None:
        """One get to all N; its round trip in ms, or None if not all N answered."""
        import zenoh

        from fleet.peer import zconf

        t0 = time.monotonic()
        got = sum(1 for r in self.s.get("bench/q/*", target=zenoh.QueryTarget.ALL,
                                        consolidation=zenoh.ConsolidationMode.NONE,
                                        timeout=timeout_s, **zconf.URGENT) if r.ok is not None)
        return (time.monotonic() - t0) * 1000 if got == self.n else None

    def close(self) -> None:
        self.q.undeclare()
        self.s.close()
        stop(self.procs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--bare-queryable", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--index", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--connect", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.bare_queryable is not None:
        return bare_queryable(args.bare_queryable,
                              [int(p) for p in args.connect.split(",") if p], args.index)
    out: dict[str, dict[str, object]] = {}
    t0 = time.monotonic()
    for n in [int(x) for x in args.sizes.split(",")]:
        with tempfile.TemporaryDirectory(prefix=f"zone-bench-{n}-") as d:
            tmp = Path(d)
            row = lease_phase(n, tmp)
        b = row["bare_get_p50_ms"]
        for key, fig in (("ratio", "acquire_p50_ms"), ("ratio_cli", "acquire_cli_p50_ms"),
                         ("ratio_daemon", "acquire_daemon_p50_ms")):
            a = row[fig]
            row[key] = round(a / b, 2) if a and b else None
        out[str(n)] = row
        print(f"N={n} done after {time.monotonic() - t0:.0f} s", file=sys.stderr)
    out["seconds"] = round(time.monotonic() - t0, 1)  # type: ignore[assignment]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
