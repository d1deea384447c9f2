"""The lease under seeded faults in the in-process network: never two inside, everyone served.

Each case runs many seeds; a failure names the seed, which reruns exactly with
``fleet.consensus.simnet.run(SimConfig(seed=...))``.
"""

from __future__ import annotations

import os
import pytest

from fleet.consensus import LeaseConfig
from fleet.consensus.simnet import SimConfig, run

FAULTS = dict(loss=0.2, dup=0.1, delay_s=(0.001, 0.3), crash_every_s=3.0, partition_every_s=5.0,
              offset_s=5.0, rate_skew=0.008, hold_s=(0.1, 2.0), duration_s=45.0, quiet_s=25.0)


def check(cfg: SimConfig) -> dict:
    result = run(cfg)
    assert not result.problems(), f"seed={cfg.seed} n={cfg.n}: {result.problems()[:5]}"
    return result.summary()


# seeds of the many-seed runs: 24 in the suite (60 until the suite outgrew its 15 minutes);
# FLEET_SIMNET_SEEDS=200 for a longer search
MANY_SEEDS = int(os.environ.get("FLEET_SIMNET_SEEDS", "24"))


@pytest.mark.parametrize("n", [3, 5])
def test_no_faults_every_drone_cycles(n: int) -> None:
    for seed in range(10):
        s = check(SimConfig(n=n, seed=seed))
        assert s["entries"] > 10 * n, f"seed={seed}: {s}"
        assert s["inversions"] == 0, f"seed={seed}: {s}"


@pytest.mark.parametrize("n", [3, 5])
def test_all_faults_many_seeds(n: int) -> None:
    inversions = entries = 0
    for seed in range(MANY_SEEDS):
        s = check(SimConfig(n=n, seed=seed, **FAULTS))
        inversions += s["inversions"]
        entries += s["entries"]
    assert inversions < 0.05 * entries  # FCFS holds but for requests that race in flight


def test_nine_drones_with_faults() -> None:
    for seed in range(max(2, MANY_SEEDS // 6)):
        check(SimConfig(n=9, seed=seed, **{**FAULTS, "crash_every_s": 4.0, "duration_s": 60.0,
                                           "quiet_s": 35.0}))


def test_lease_timing_alone_is_safe_without_position_reports() -> None:
    for seed in range(40):
        check(SimConfig(n=3, seed=seed, loss=0.3, partition_every_s=3.0, crash_every_s=1.5,
                        down_s=(0.05, 0.3), hold_s=(1.0, 3.0), rate_skew=0.008, reports=False,
                        duration_s=40.0, quiet_s=15.0))


def seeds_with_overlap(**kw: object) -> list[int]:
    base = dict(n=3, loss=0.3, partition_every_s=3.0, hold_s=(1.0, 3.0), reports=False,
                duration_s=40.0, quiet_s=10.0)
    return [s for s in range(40) if run(SimConfig(seed=s, **{**base, **kw})).overlaps]


def test_the_checker_catches_voters_that_forget_their_grant() -> None:
    bad = seeds_with_overlap(crash_every_s=1.5, down_s=(0.05, 0.3), lease=LeaseConfig(recover_s=0.0))
    assert len(bad) >= 10


def test_the_checker_catches_clocks_drifting_beyond_the_margin() -> None:
    # rates 60 % apart, far beyond the 2 % the margins allow for (the drift bound on stamps,
    # which would refuse the fast drone's messages once it is 0.5 s ahead, is set out of the
    # way: this checks the checker)
    assert seeds_with_overlap(rate_skew=0.6, lease=LeaseConfig(max_ahead_s=1e9))
