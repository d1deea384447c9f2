"""Clock offsets of several seconds between drones (`fleet peer --wall-offset-s`): the lease
only measures durations on each drone's own monotonic clock, so nothing overlaps; the wall
offsets only skew the HLC order of requests, which the inversion count shows."""

from __future__ import annotations

import time

import pytest

from tests import lease_check as lc
from tests.fleetfile import make

pytestmark = pytest.mark.system
OFFSETS_S = {1: -4.0, 2: 0.0, 3: 5.5}


def test_clock_offsets(tmp_path, fleet):
    # the fleet's drift bound must cover its clocks' offsets (9.5 s apart here): with the
    # default 500 ms, messages stamped by the drone 5.5 s ahead are refused as from the future
    cfg, path = make(tmp_path, 3, lease=lc.fast_lease(), max_drift_ms=12000)
    lc.start_daemons(fleet, path, cfg,
                     extra={u: ["--wall-offset-s", str(off)] for u, off in OFFSETS_S.items()})
    lc.wait_mesh(cfg)
    holds = {u: fleet.start(f"hold{u}", lc.hold_args(path, u, 0.05, 12, timeout_s=60))
             for u in cfg.roster}
    deadline = time.monotonic() + 60
    for u, p in holds.items():
        assert p.p.wait(max(1.0, deadline - time.monotonic())) == 0, lc.events_of(p)[-3:]
    rep = lc.report([lc.stream_of(p, u) for u, p in holds.items()],
                    label=f"wall offsets {OFFSETS_S}")
    assert rep.entries == 36
