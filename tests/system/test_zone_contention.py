"""Contention for the drop zone among real `fleet peer` daemons on loopback.

Every drone's worker is a `fleet zone hold --cycles K` process asking again right after each
release; the checker (tests/lease_check.py) reads every stream and asserts that no two
inside-intervals overlap; FCFS inversions, waits and hand-off latencies are printed.
"""

from __future__ import annotations

import time

import pytest

from tests import lease_check as lc
from tests.fleetfile import make

pytestmark = pytest.mark.system


@pytest.mark.parametrize("n,cycles", [(3, 15), (9, 4)])
def test_contention(tmp_path, fleet, n, cycles):
    cfg, path = make(tmp_path, n, lease=lc.fast_lease())
    lc.start_daemons(fleet, path, cfg)
    lc.wait_mesh(cfg, timeout_s=30)
    holds = {u: fleet.start(f"hold{u}", lc.hold_args(path, u, 0.05, cycles, timeout_s=60))
             for u in cfg.roster}
    deadline = time.monotonic() + 90
    for u, p in holds.items():
        rc = p.p.wait(max(1.0, deadline - time.monotonic()))
        assert rc == 0, f"hold {u} exited {rc}: {lc.events_of(p)[-3:]}"
    rep = lc.report([lc.stream_of(p, u) for u, p in holds.items()], label=f"N={n}")
    assert rep.entries == n * cycles
    assert rep.aborts == 0 and rep.timeouts == 0
