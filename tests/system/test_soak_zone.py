"""Soak: drop-zone lease cycles among 5 real daemons with faults injected: 300 cycles and 4
holder crashes in the suite, any size with ``FLEET_SOAK_CYCLES`` / ``FLEET_SOAK_CRASHES``
(1,000 and 10 were the suite's until it outgrew its 15 minutes; ``bench/faults.py`` is the
full-size campaign).

Each drone's worker is a :class:`tests.lease_check.HoldLoop` (short holds, asking again at
once).  Faults: every few seconds the current holder's daemon is SIGKILLed inside the zone and
restarted; when the machine allows namespaces (root, nftables), every drone is in its own and
drops 5 % of what it receives.  Reported: overlaps (must be 0), FCFS inversions, takeover
latency after a holder crash (p50, p99), hand-off latency and the longest wait.
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from tests import lease_check as lc
from tests.faults import netns
from tests.fleetfile import make

pytestmark = [pytest.mark.system, pytest.mark.slow]
N = 5
L = 1.5
CYCLES = int(os.environ.get("FLEET_SOAK_CYCLES", "300"))
CRASHES = int(os.environ.get("FLEET_SOAK_CRASHES", "4"))
CRASH_EVERY_S = 6.0
LOSS_PERCENT = 5
BUDGET_S = 60.0 + 0.15 * CYCLES + 2 * CRASH_EVERY_S * CRASHES


def current_holder(loops) -> int | None:
    for u, loop in loops.items():
        if loop.procs:
            evs = lc.events_of(loop.procs[-1])
            if evs and evs[-1]["event"] == "enter":
                return u
    return None


def test_soak(tmp_path, fleet, request):
    lab = None
    if netns.available() is None:
        netns.clean_leftovers()
        lab = netns.NetLab(netns.lab_prefix("soak"), N).open()
        request.addfinalizer(lab.close)
        from tests.faults.fleets import lab_fleet

        cfg, path = lab_fleet(tmp_path, lab, lease=lc.fast_lease(L))
    else:
        cfg, path = make(tmp_path, N, lease=lc.fast_lease(L))

    def start(u: int, name: str):
        args = ["peer", "--config", str(path), "--uav", str(u)]
        if lab is None:
            return fleet.start(name, args)
        p = lab.start(u, name, args, tmp_path)
        fleet.procs[name] = p
        return p

    daemons = {u: start(u, f"peer{u}") for u in cfg.roster}
    lc.wait_mesh(cfg, timeout_s=30)
    if lab is not None:
        lab.loss(LOSS_PERCENT)
    loops = {u: lc.HoldLoop(fleet, path, u, 0.02) for u in cfg.roster}
    crashes: list[tuple[float, int]] = []
    t0 = time.monotonic()
    restarts = 0
    try:
        next_crash = t0 + CRASH_EVERY_S
        while True:
            entries = sum(len(loop.enters()) for loop in loops.values())
            now = time.monotonic()
            if entries >= CYCLES and len(crashes) >= CRASHES:
                break
            assert now - t0 < BUDGET_S, f"only {entries} entries and {len(crashes)} crashes " \
                                        f"in {BUDGET_S} s"
            if now >= next_crash:
                u = current_holder(loops)
                if u is not None:
                    daemons[u].signal(signal.SIGKILL)
                    crashes.append((time.time(), u))
                    daemons[u].p.wait(5)
                    restarts += 1
                    daemons[u] = start(u, f"peer{u}_{restarts}")
                    next_crash = now + CRASH_EVERY_S
            time.sleep(0.05)
    finally:
        for loop in loops.values():
            loop.stop()
    elapsed = time.monotonic() - t0
    streams = [s for loop in loops.values() for s in loop.streams()]
    rep = lc.check(streams, crashes)
    summary = {"cycles": rep.entries, "seconds": round(elapsed, 1), "daemons": N,
               "loss_percent": LOSS_PERCENT if lab else 0, "holder_crashes": len(crashes),
               **rep.summary()}
    print("soak:", json.dumps(summary))
    rep.assert_ok("in the soak")
    assert rep.entries >= CYCLES
    assert len(rep.takeovers_s) >= len(crashes) - 1
