"""The drop-zone lease with each drone in its own network namespace, faults injected with
nftables on the receiving side (tests/faults/netns.py).

- 1 | 2 partition: the single drone never enters while cut off, the pair keeps working, and
  after healing everyone is served again and nothing overlaps;
- random receive-side loss of 10 % and 20 % on every drone.

The workers (`fleet zone hold`) run in the root namespace: they talk to their daemon over its
local Unix socket only, so they are on the drone whatever the fleet network does.
"""

from __future__ import annotations

import time

import pytest

from tests import lease_check as lc
from tests.faults import fleets
from tests.wait import wait_for

pytestmark = [pytest.mark.faults, pytest.mark.system]
L = 1.5


def lab_daemons(tmp_path, fleet, netlab, n=3):
    return fleets.lab_daemons(tmp_path, fleet, netlab, n, lease=lc.fast_lease(L))


def test_partition_one_two(tmp_path, fleet, netlab):
    lab, cfg, path = lab_daemons(tmp_path, fleet, netlab)
    loops = {u: lc.HoldLoop(fleet, path, u, 0.1) for u in cfg.roster}
    try:
        wait_for(lambda: all(loop.enters() for loop in loops.values()), 20,
                   "every drone served before the partition")
        t_cut = time.time()
        lab.partition([1], [2, 3])
        # the pair keeps working: several entries by 2 and 3 once 1's old votes are void
        wait_for(lambda: len(loops[2].enters(t_cut + L)) + len(loops[3].enters(t_cut + L))
                   >= 4, 25, "the pair served during the partition")
        wait_for(lambda: time.time() > t_cut + 4 * L, 10, "the partition lasts 4 leases")
        drops = [lab.dropped(u) for u in cfg.roster]
        t_heal = time.time()
        lab.heal()
        wait_for(lambda: all(loop.enters(t_heal) for loop in loops.values()), 30,
                   "every drone served again after healing")
    finally:
        for loop in loops.values():
            loop.stop()
    streams = [s for loop in loops.values() for s in loop.streams()]
    rep = lc.report(streams, label="1 | 2 partition")
    minority = loops[1].enters(t_cut, t_heal)
    pair = len(loops[2].enters(t_cut, t_heal)) + len(loops[3].enters(t_cut, t_heal))
    print(f"during the partition ({t_heal - t_cut:.1f} s): drone 1 entered {len(minority)} "
          f"times, the pair {pair} times; nft drops {drops}")
    assert all(d > 0 for d in drops)
    assert not minority, f"the single drone entered while cut off at {minority} (cut {t_cut})"
    last_1 = max((b for a, b, u in rep.intervals if u == 1 and a < t_cut), default=0.0)
    assert last_1 < t_cut + L, "drone 1 stayed inside longer than its lease after the cut"


@pytest.mark.parametrize("percent", [10, 20])
def test_random_loss(tmp_path, fleet, netlab, percent):
    lab, cfg, path = lab_daemons(tmp_path, fleet, netlab)
    lab.loss(percent)
    loops = {u: lc.HoldLoop(fleet, path, u, 0.05) for u in cfg.roster}
    try:
        wait_for(lambda: all(len(loop.enters()) >= 8 for loop in loops.values()), 45,
                   f"every drone served 8 times under {percent} % loss")
    finally:
        for loop in loops.values():
            loop.stop()
    drops = [lab.dropped(u) for u in cfg.roster]
    rep = lc.report([s for loop in loops.values() for s in loop.streams()],
                    label=f"{percent} % loss")
    print(f"{percent} % receive-side loss: nft dropped {drops} packets")
    assert all(d > 0 for d in drops)
    assert rep.entries >= 24
