"""Delay, reordering and duplication between real daemons, through our seeded UDP shim
(tests/faults/shim.py; `tc netem` is not available).  The daemons' zenoh links are UDP
unicast, every one of them through the shim; the checker asserts no overlap.  The seed is in
every failure message; set FLEET_SHIM_SEED to replay a run."""

from __future__ import annotations

import os
import time

import pytest

from tests import lease_check as lc
from tests.faults.fleets import shim_fleet
from tests.faults.shim import Faults

pytestmark = pytest.mark.system
SEED = int(os.environ.get("FLEET_SHIM_SEED", "20261213"))
# delay alone (0-40 ms) is a window of tests/faults/test_campaign.py::test_campaign_shim, checked
# there by the history checker; here the faults the campaign only applies one at a time
CASES = {
    "reorder+dup": Faults(delay_ms=15.0, reorder=0.15, reorder_ms=40.0, dup=0.15),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_shim_faults(tmp_path, fleet, case):
    faults = CASES[case]
    cfg, path, shim = shim_fleet(tmp_path, 3, lease=lc.fast_lease(), seed=SEED)
    with shim:
        try:
            lc.start_daemons(fleet, path, cfg)
            lc.wait_mesh(cfg, timeout_s=20)
            # faults from here on: zenoh's UDP handshake does not survive reordering (a
            # half-open transport, a token seen one way and data the other), links that are
            # up do
            shim.faults = faults
            holds = {u: fleet.start(f"hold{u}", lc.hold_args(path, u, 0.05, 5, timeout_s=60))
                     for u in cfg.roster}
            deadline = time.monotonic() + 60
            for u, p in holds.items():
                rc = p.p.wait(max(1.0, deadline - time.monotonic()))
                assert rc == 0, f"{shim.describe()}: hold {u} exited {rc}: {lc.events_of(p)[-3:]}"
        except AssertionError as exc:
            raise AssertionError(f"{exc} [{shim.describe()}]") from None
        rep = lc.report([lc.stream_of(p, u) for u, p in holds.items()],
                        label=f"{case}, {shim.describe()}")
        print(shim.describe())
        assert rep.entries == 15
        assert shim.stats["out"] > 100
        if faults.dup:
            assert shim.stats["duplicated"] > 0 and shim.stats["held_back"] > 0
