"""Fuzz a real `fleet peer` with 100,000 random and mutated payloads on every key family it
listens on and on its local socket: it stays up, every payload is accounted for in its counters
(accepted or dropped per family, the inbox's drops, the lease core's messages in), and its
resident memory after the flood is within 10 MB of before (measured here, from /proc).

Plain mode: the daemon's own checks are under test, so a session of no certificate must reach
them (on the secured fleet the access control stops it first: tests/system/test_trust.py).
Only drone 1 runs (roster 1-3): nothing but the fuzzer talks to it, so the sums are exact.
Seeded; the seed is in every failure message.
"""

from __future__ import annotations

import random
import time

import pytest
import zenoh

from fleet.wire import messages as m
from fleet.wire.zone import Ask, Clear, ReqRef, Released, encode as zencode
from fleet.keys import Keys, LocalKeys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.wire import work as sm
from fleet.peer import zconf
from tests.fleetfile import make
from tests.wait import wait_for

pytestmark = pytest.mark.system
SEED = 20261217
FLOOD = 100_000
WARMUP = 10_000
TOKENS = 200


def rss_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise AssertionError("no VmRSS")


def mutate(rng: random.Random, good: bytes) -> bytes:
    r = rng.randrange(5)
    if r == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 80)))
    if r == 1:
        return good[:rng.randint(0, max(0, len(good) - 1))]
    if r == 2:
        b = bytearray(good)
        for _ in range(rng.randint(1, 3)):
            if b:
                b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return bytes(b)
    if r == 3:
        return good + bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 20)))
    return good


def chunk(rng: random.Random) -> str:
    return "".join(rng.choice("abcdefghijklmnopqrstuvwxyz0123456789") for _ in range(
        rng.randint(1, 12)))


class Plan:
    """What to send: (kind, key, payload); kind says where the daemon accounts for it."""

    def __init__(self, rng: random.Random, k: Keys, key: bytes) -> None:
        now = time.time()
        ref = ReqRef(int(now * 1000) << 16, 2)
        self.rng, self.k = rng, k
        self.good = {
            "state": StateEncoder(2, key, now).encode(CompactState(2, 3, 22.3, 39.1, 3.0), now),
            "telemetry": m.encode(m.Telemetry(uav=2, stamp_s=now, bad_input={"x/y": 1})),
            "event": m.encode(m.Event(uav=2, stamp_s=now, kind="detection", data={"a": 1})),
            "work": sm.encode(sm.Progress(2, 0, 1, 1, (1, 2))),
            "view": m.encode(m.FleetView(uav=2, stamp_s=now)),
            "command": m.encode(m.Command(verb="hold", stamp_s=now)),
            "ask": zencode(Ask("drop", 2, 1, ref.stamp, ref, 1)),
            "note": zencode(Released("drop", 2, 1, ref.stamp + 1, ref)),
            "clear": zencode(Clear("drop", 0, 0, ref.stamp, 3)),
            "report": m.encode(m.WorkerReport(stamp_s=now, state=3, lat_deg=22.3, lon_deg=39.1)),
            "worker_event": m.encode(m.WorkerEvent(stamp_s=now, kind="pick")),
            "local_work": sm.encode(sm.Progress(1, 0, 1, 1, (3,))),
            "lease_request": m.encode(m.LeaseRequest(action="request")),
        }

    def one(self) -> tuple[str, str, bytes]:
        rng, k = self.rng, self.k
        r = rng.random()
        if r < 0.60:
            topic = rng.choice(["state", "telemetry", "event", "work", "view", chunk(rng)])
            uav = rng.choice(["1", "2", "3", "0", "9", chunk(rng)])
            good = self.good.get(topic, self.good["event"])
            return "uav", f"{k.base}/uav/{uav}/{topic}", mutate(rng, good)
        if r < 0.70:
            verb = rng.choice(["hold", "abort", "go_home", chunk(rng)])
            return "command", k.command(verb), mutate(rng, self.good["command"])
        if r < 0.78:
            zone, uav = rng.choice(["drop", chunk(rng)]), rng.choice(["1", "2", "9", chunk(rng)])
            return "note", f"{k.base}/zone/{zone}/lease/{uav}", mutate(rng, self.good["note"])
        if r < 0.81:
            return "clear", k.command("zone/clear"), mutate(rng, self.good["clear"])
        if r < 0.86:
            return "ask", k.vote("drop", 1), mutate(rng, self.good["ask"])
        if r < 0.98:
            kind = rng.choice(["report", "worker_event", "local_work", "lease_request"])
            key = {"report": LocalKeys.REPORT, "worker_event": LocalKeys.EVENT,
                   "local_work": LocalKeys.WORK_OUT,
                   "lease_request": LocalKeys.zone(rng.choice(["drop", chunk(rng)]), "request")}
            payload = mutate(rng, self.good[kind])
            if kind == "lease_request":  # no real request: its asks would be counted too
                try:
                    m.decode(payload, m.LeaseRequest)
                    payload = b"\xc1" + payload
                except Exception:
                    pass
            return "local", key[kind], payload
        # under the fleet prefix where the daemon declares nothing: zenoh routes it nowhere
        return "nowhere", f"{k.base}/{chunk(rng)}/{chunk(rng)}", mutate(rng, self.good["event"])


def accounted(v: m.FleetView) -> int:
    z = v.zone_stats
    return (sum(v.accepted.values()) + sum(v.bad_input.values()) + v.inbox_dropped
            + z.get("in", 0) + z.get("local.accepted", 0) + z.get("work.out", 0))


def test_fuzz_every_family_and_the_local_socket(tmp_path, fleet):
    cfg, path = make(tmp_path, 3, secure=False)
    k = Keys(cfg.fleet)
    daemon = fleet.start("peer1", ["peer", "--config", str(path), "--uav", "1"])
    z = zenoh.open(zconf.fleet_config(cfg.zenoh, [], cfg.uav[0].listen))
    loc = zenoh.open(zconf.local_config(cfg.local_endpoint(1), listen=False))
    rng = random.Random(SEED)
    plan = Plan(rng, k, cfg.signing_key())
    block = zenoh.CongestionControl.BLOCK
    answers: list[int] = []

    def view() -> m.FleetView | None:
        for r in loc.get(LocalKeys.VIEW, timeout=2.0):
            if r.ok is not None:
                return m.decode(r.ok.payload.to_bytes(), m.FleetView)
        return None

    def flood(n: int) -> dict[str, int]:
        sent: dict[str, int] = {}
        for _ in range(n):
            kind, key, payload = plan.one()
            sent[kind] = sent.get(kind, 0) + 1
            if kind == "ask":
                z.get(key, lambda r: answers.append(1), payload=payload, timeout=2.0,
                      target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE)
            elif kind == "local":
                loc.put(key, payload, congestion_control=block)
            else:
                z.put(key, payload, congestion_control=block)
        return sent

    try:
        wait_for(lambda: daemon.p.poll() is None and (v := view()) is not None and v, 15,
                   "daemon 1 answering on its local socket")
        # the daemon's subscribers must be known to both sessions before anything is sent
        wait_for(lambda: z.declare_publisher(k.uav(2, "event")).matching_status.matching and
                   loc.declare_publisher(LocalKeys.REPORT).matching_status.matching, 10,
                   "the daemon's subscriptions reached the fuzzer")
        base = accounted(view())

        def settle(expected: int, what: str) -> m.FleetView:
            def done():
                v = view()
                return v if v is not None and accounted(v) >= expected else None
            try:
                return wait_for(done, 60, what, every_s=0.2)
            except AssertionError:
                v = view()
                raise AssertionError(f"seed {SEED}: {what}: {accounted(v) if v else None} of "
                                     f"{expected} accounted for; view {v}") from None

        def expect(sent: dict[str, int], tokens: int) -> int:
            return sum(n for kind, n in sent.items() if kind != "nowhere") + 2 * tokens

        # warm-up: caches, decoders and allocator pools fill once
        sent = flood(WARMUP)
        total = base + expect(sent, 0)
        settle(total, "warm-up accounted for")
        rss_before = rss_kb(daemon.pid)

        toks = [z.liveliness().declare_token(f"{k.base}/alive/{rng.choice(['0', '9', chunk(rng)])}"
                                             f"/{chunk(rng)}") for _ in range(TOKENS)]
        t0 = time.monotonic()
        sent = flood(FLOOD)
        for t in toks:
            t.undeclare()
        views_asked = 50
        for _ in range(views_asked):
            z.get(k.uav(1, "view"), lambda r: answers.append(2), payload=b"junk", timeout=2.0)
        total += expect(sent, TOKENS)
        v = settle(total, "every payload of the flood accounted for")
        flood_s = time.monotonic() - t0
        rss_after = rss_kb(daemon.pid)
        wait_for(lambda: answers.count(2) == views_asked, 10, "every view query answered")
        assert daemon.p.poll() is None, f"seed {SEED}: the daemon died"
        assert accounted(v) == total, f"seed {SEED}: {accounted(v)} accounted, {total} sent"
        n_sent = sum(sent.values())
        print(f"fuzz: {n_sent} payloads + {TOKENS} tokens in {flood_s:.1f} s, families "
              f"{sent}; rss {rss_before} -> {rss_after} kB; counters {len(v.bad_input)}, "
              f"inbox dropped {v.inbox_dropped}")
        assert n_sent >= FLOOD
        assert rss_after - rss_before < 10 * 1024, (rss_before, rss_after)
        assert len(v.bad_input) <= 60, sorted(v.bad_input)  # a fixed set of counters
        assert v.members[0].status == "alive"
    finally:
        loc.close()
        z.close()
