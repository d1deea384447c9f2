"""Flood every fleet key family with malformed payloads while a real fleet runs: every daemon
stays up, every drop is counted under the right family, and the view of the well-behaved
drones does not change."""

from __future__ import annotations

import random
import time
from collections import Counter

import msgspec
import pytest
import zenoh

from fleet import config
from fleet.wire import messages as m
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.peer import zconf
from fleet.peer.local import LocalClient
from tests.fleetfile import make
from tests.procs import snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system

SEED = 20261213
PER_FAMILY = 2000


def payloads(rng: random.Random, keys: Keys, good_frame: bytes, key: bytes):
    """(key, payload, counter) triples; counter is `family/kind` or `family/*` (any kind)."""
    out = []
    for i in range(PER_FAMILY):
        uav = rng.choice([1, 2, 3])
        junk = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 60)))
        r = i % 5
        if r == 0:
            out.append((keys.uav(uav, "state"), b"\x00" + junk, "state/not_mavlink"))
        elif r == 1:
            out.append((keys.uav(uav, "state"), good_frame[: rng.randint(1, len(good_frame) - 1)],
                        "state/not_mavlink"))
        elif r == 2:
            bad = bytearray(good_frame)
            bad[10 + rng.randrange(14)] ^= 0x5A
            out.append((keys.uav(1, "state"), bytes(bad), "state/bad_crc"))
        elif r == 3:
            forged = StateEncoder(1, b"\xee" * 32, time.time()).encode(CompactState(1, 7), time.time())
            out.append((keys.uav(1, "state"), forged, "state/bad_signature"))
        else:
            out.append((keys.uav(1, "state"), good_frame, "state/replay"))
        out.append((keys.uav(uav, "telemetry"), junk, "telemetry/*"))
        out.append((keys.uav(uav, "event"), m.encode(m.Telemetry(uav=uav, stamp_s=0.0)),
                    "event/wrong_schema"))
        out.append((keys.command("abort"), junk + b"\xc1", "command/*"))
        out.append((keys.uav(rng.choice([0, 9, 77]), "state"), junk, "state/unknown_uav"))
    # Signed frames of drone 2 on drone 3's key.  Stamped 50 s ahead (the test's drift bound is
    # 60 s) so that the real drone 2's frames never make them look like replays (a refused frame
    # does not move its stream on).
    later = time.time() + 50
    enc = StateEncoder(2, key, later)
    for _ in range(50):
        out.append((keys.uav(3, "state"), enc.encode(CompactState(2, 3), later),
                    "state/id_mismatch"))
    rng.shuffle(out)
    return out


def family_totals(counts: dict[str, int]) -> Counter:
    c: Counter = Counter()
    for k, v in counts.items():
        c[k.split("/")[0]] += v
    return c


@pytest.mark.parametrize("batch_from", [None, 0], ids=["as_they_come", "queued"])
def test_flood_of_malformed_payloads(tmp_path, fleet, batch_from):
    # plain mode: a session of no certificate must reach the daemons for their own checks to
    # be tested (on the secured fleet the access control stops it first: tests/system/test_trust)
    # batch_from 0: the daemons take the peers' samples from zenoh's FIFO (held back when full)
    cfg, path = make(tmp_path, 3, secure=False, **({} if batch_from is None else
                                                   {"rates": config.Rates(batch_from=0)}))
    cfg = msgspec.structs.replace(cfg, security=msgspec.structs.replace(
        cfg.security, max_drift_ms=60000))
    path.write_text(config.dumps(cfg))
    keys = Keys(cfg.fleet)
    for u in cfg.roster:
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    wait_for(lambda: set(statuses(snapshot(path)).values()) == {"alive"}, 10, "fleet alive")
    captured: list[bytes] = []
    z = zenoh.open(zconf.fleet_config(cfg.zenoh, [], [u.listen[0] for u in cfg.uav]))
    sub = z.declare_subscriber(keys.uav(1, "state"), lambda s: captured.append(s.payload.to_bytes()))
    with LocalClient(cfg.local_endpoint(1)) as worker:
        report = m.WorkerReport(stamp_s=time.time(), state=m.MissionState.SEARCH, lat_deg=24.4,
                                lon_deg=54.6, alt_m=3.0, battery_pct=80.0)

        def searching():
            worker.put_report(report)
            d = snapshot(path, 1.0)["drones"][0]
            return d["state"] == "search" and captured

        wait_for(searching, 10, "drone 1 searching")
        good = captured[-1]
        sent = payloads(random.Random(SEED), keys, good, cfg.signing_key())
        assert len(sent) >= 10_000
        t0 = time.monotonic()
        for key, payload, _ in sent:
            z.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            worker.put_report(report) if len(captured) % 50 == 0 else None
        flood_s = time.monotonic() - t0

        def exact_for(me: int) -> Counter:
            """Payloads on daemon `me`'s own keys count as spoofed there, whatever they hold."""
            own = keys.uav(me, "")
            return Counter(f"{c.split('/')[0]}/spoofed" if k.startswith(own) else c
                           for k, _, c in sent
                           if k.startswith(own) or not c.endswith("/*"))
        expected_family = family_totals(Counter(c for _, _, c in sent))

        def views():
            got = {}
            for reply in z.get(keys.uav_all("view"), timeout=2.0, target=zenoh.QueryTarget.ALL,
                               consolidation=zenoh.ConsolidationMode.NONE):
                if reply.ok is not None:
                    v = m.decode(reply.ok.payload.to_bytes(), m.FleetView)
                    got[v.uav] = v
            return got

        def counted():
            vs = views()
            return len(vs) == 3 and all(family_totals(v.bad_input) == expected_family
                                        for v in vs.values()) and vs

        try:
            final = wait_for(counted, 60, "every daemon to count every bad payload", 0.5)
        except AssertionError:
            raise AssertionError(f"expected {expected_family}, got "
                                 f"{ {u: dict(v.bad_input) for u, v in views().items()} }")
        for v in final.values():
            for kind, n in exact_for(v.uav).items():
                assert v.bad_input.get(kind) == n, (v.uav, kind, v.bad_input)
            assert v.inbox_dropped == 0
        worker.put_report(report)
        snap = snapshot(path)
    sub.undeclare()
    z.close()
    assert statuses(snap) == {1: "alive", 2: "alive", 3: "alive"}
    d1 = snap["drones"][0]
    assert d1["state"] == "search" and d1["lat_deg"] == pytest.approx(24.4)
    for name, p in fleet.procs.items():
        assert p.p.poll() is None, f"{name} died:\n{p.log()}"
    print(f"flood: {len(sent)} payloads in {flood_s:.2f} s")
