"""The fast simulator's full-stack preset (fleet.fastsim.calibration) against what the full stack
measured: pick times by descents, success per descent, the time to search altitude.  Seeded and
bounded (a few simulated missions on the paper's field)."""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest

from fleet.fastsim import calibration
from fleet.fastsim.strategy import Sim
from fleet.mission.field import load
from fleet.mission.plan import build_plan

ROOT = Path(__file__).resolve().parents[2]
PLAN = build_plan(load(ROOT / "deploy/field-paper.toml"), 3)
# two of session 6's full-stack layouts (bench/mission_sim.py, seeds 0 and 2)
LAYOUTS = [[(12.74, 8.25), (-2.94, -7.71), (0.42, -3.04), (10.5, -6.29), (-0.87, 2.67), (15.1, 0.15)],
           [(16.87, 14.33), (-16.41, -13.28), (12.41, 7.55), (6.28, -6.14), (3.92, 3.42), (-2.57, -3.41)]]
M = calibration.MEASURED


def _sim(layout, seed: int, **kw) -> Sim:
    return Sim(PLAN, "shared", seed, layout=layout, params=calibration.full_stack(), layered=True,
               start_s=calibration.START_UP_S, **kw)


@pytest.fixture(scope="module")
def picks():
    steps, held, descents = [], 0, 0
    for k, layout in enumerate(LAYOUTS):
        for seed in (10 * k, 10 * k + 1):
            r = _sim(layout, seed).run()
            assert r.all_delivered, f"layout {k}, seed {seed}: {r.delivered} of {r.discs} delivered"
            steps += r.pick_steps
            held += len(r.pick_steps)
            descents += r.descents
    return steps, held, descents


def test_a_pick_that_holds_at_the_first_descent_takes_as_long_as_in_the_full_stack(picks):
    steps, _, _ = picks
    first = [s for s, k in steps if k == 1]
    assert len(first) >= 12, f"only {len(first)} first-descent picks: {steps}"
    lo, hi = min(M["pick_first_descent_s"]), max(M["pick_first_descent_s"])
    med = statistics.median(first)
    assert lo <= med <= hi, f"median {med:.1f} s outside the full stack's {lo}-{hi} s: {sorted(first)}"


def test_a_failed_descent_costs_what_it_costs_in_the_full_stack(picks):
    # strict xfail until session 11 (here 6-7 s, the full stack 10.3 s); since a pick from a
    # higher layer crosses at its own altitude before it descends, 8.6 s here over four picks
    # that needed a second descent: a small sample, close to the 3 s allowed
    steps, _, _ = picks
    first = statistics.median(s for s, k in steps if k == 1)
    extra = [(s - first) / (k - 1) for s, k in steps if k > 1]
    measured = statistics.median(M["pick_one_failure_s"]) - statistics.median(M["pick_first_descent_s"])
    assert extra, f"no pick needed a second descent in {steps}"
    assert abs(statistics.median(extra) - measured) <= 3.0, \
        f"a failed descent adds {statistics.median(extra):.1f} s here, {measured:.1f} s in the full stack"


def test_success_per_descent_is_the_full_stacks(picks):
    # over the picks that held, as the full stack's figure (none of its 30 picks was given up;
    # here a pick is given up when a peer took the disc from under the drone, a strategy matter)
    steps, held, _ = picks
    descents = sum(k for _, k in steps)
    got = held / descents
    assert abs(got - M["pick_success_per_descent"]) <= 0.1, f"{held} held in {descents} descents"


def test_the_drones_reach_search_altitude_when_the_full_stacks_do():
    lo, hi = min(M["to_search_alt_s"]), max(M["to_search_alt_s"])
    early = _sim(LAYOUTS[0], 0, max_time_s=lo - 1.0)
    early.run()
    assert all(a.state.mode == "takeoff" for a in early.agents), \
        f"at {lo - 1.0} s: {[a.state.mode for a in early.agents]}"
    late = _sim(LAYOUTS[0], 0, max_time_s=hi + 1.0)
    late.run()
    assert all(a.state.mode != "takeoff" for a in late.agents), \
        f"at {hi + 1.0} s: {[a.state.mode for a in late.agents]}"
