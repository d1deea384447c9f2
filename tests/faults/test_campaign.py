"""The fault campaign (issue 15), shortened: every fault kind once, a few hundred lease cycles.

- ``test_campaign_lab``: 3 daemons in namespaces, the lab nemesis (kills and restarts of
  daemons and workers, holders included; SIGSTOP past the lease; 1 | 2 and one-way partitions;
  a flapping link; 1, 10, 20 % loss; a ``tc tbf`` bandwidth limit; clock offsets and steps);
- ``test_campaign_shim``: 3 daemons behind the seeded UDP shim (delay, reordering, duplication
  and a holder crash);
- ``test_checker_catches_a_forgetful_voter``: the same checker on a real run of a deliberately
  broken lease (restarted voters vote at once, forgetting their promises; a test-only switch in
  the environment) finds the overlap.

The full campaign is ``bench/faults.py`` (docs/faults.md, "Campaign").
"""

from __future__ import annotations

import json
import signal

import pytest

from fleet import config
from fleet.peer.zone import UNSAFE_FORGETFUL_VOTER_ENV
from tests import lease_check as lc
from tests.faults import history
from tests.faults.campaign import Campaign, kinds_for
from tests.fleetfile import make

pytestmark = [pytest.mark.faults, pytest.mark.system]
SEED = 15
L = 1.5


def run_campaign(tmp_path, mode: str, cycles: int) -> tuple[history.Result, dict]:
    with Campaign(tmp_path / mode, 3, mode, SEED, L, window_s=(1.2, 2.0), gap_s=0.3) as c:
        c.run(cycles, max_s=90.0, min_rounds=1)
    records = c.records
    history.write(tmp_path / f"{mode}.jsonl", records)
    res = history.check(records, 3, L)
    summary = history.summary(res)
    print(f"campaign {mode} seed={SEED}: {json.dumps(summary)}")
    assert not res.problems(), "\n".join(res.problems()[:5])
    assert set(summary["by_fault"]) == set(kinds_for(mode, 3)), summary["by_fault"].keys()
    return res, summary


def test_campaign_lab(tmp_path, netlab):  # netlab: skips without root, cleans leftovers
    res, summary = run_campaign(tmp_path, "lab", 90)  # bench/faults.py runs thousands
    assert res.entries >= 90
    compound = sum(v["n"] for v in summary["takeover_compound"].values())
    assert summary["takeovers"] + compound >= 1  # a holder's daemon was killed, and taken over


def test_campaign_shim(tmp_path):
    res, summary = run_campaign(tmp_path, "shim", 60)
    assert res.entries >= 60


def test_checker_catches_a_forgetful_voter(tmp_path, fleet, monkeypatch):
    """Drone 1 holds the zone (a 40 s lease: no renewal in the test); drones 2 and 3's daemons
    are killed and restarted.  Their voters, broken to forget on restart, grant drone 2 while 1
    is inside; then drone 1 is told to leave (SIGTERM: it exits and releases)."""
    monkeypatch.setenv(UNSAFE_FORGETFUL_VOTER_ENV, "1")
    lease = config.Lease(duration_s=40.0, enter_margin_s=0.7, renew_before_s=1.0)
    cfg, path = make(tmp_path, 3, lease=lease)
    daemons = lc.start_daemons(fleet, path, cfg)
    lc.wait_mesh(cfg, timeout_s=20)
    h1 = fleet.start("hold1", lc.hold_args(path, 1, 35.0))
    lc.wait_event(h1, "enter", 15, what="(drone 1 first)")
    for u in (2, 3):
        daemons[u].signal(signal.SIGKILL)
        daemons[u].p.wait(5)
    for u in (2, 3):
        fleet.start(f"peer{u}b", ["peer", "--config", str(path), "--uav", str(u)])
    lc.wait_mesh(cfg, timeout_s=20)
    h2 = fleet.start("hold2", lc.hold_args(path, 2, 0.2, timeout_s=15))
    lc.wait_event(h2, "exit", 20, what="(drone 2, granted by forgetful voters)")
    h1.signal(signal.SIGTERM)
    lc.wait_event(h1, "exit", 10, what="(drone 1 told to leave)")
    assert "UNSAFE" in fleet.procs["peer2b"].log()
    records = history.worker_records(1, h1) + history.worker_records(2, h2)
    res = history.check(records, 3, 40.0)
    print("\n".join(res.overlaps))
    assert len(res.overlaps) == 1, (res.overlaps, records, fleet.dump_logs())
    assert "uav 1 inside" in res.overlaps[0] and "uav 2 from" in res.overlaps[0]
    assert "enter" in res.overlaps[0].split("events around it:")[1]  # the events are printed
