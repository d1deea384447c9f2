"""Strategy benchmark: riscuer (the paper) vs scan-first vs shared vs the oracle, fast simulator.

Prints JSON only.  For each case and strategy, over ``--layouts`` seeded disc layouts (the same
layouts for every strategy): completion time median/p90 (all live drones landed), discs
delivered (mean), the share of runs that delivered every disc, each median over the oracle's
(``over_oracle``: the lower bound of :mod:`fleet.mission.oracle`, every disc known at the start),
and the speed-up of ``shared`` over ``riscuer`` and ``scan-first`` (ratios of medians; the
baselines are measured in the same run).  ``c.both_delivered``: the medians of ``shared`` and
``scan-first`` over the layouts where both delivered every disc.
Cases: (a) 3 uavs, 6 discs, 90 x 60 m; (b) 3 uavs, 6 discs, the paper's ~40 x 35 m field;
(c) case (a) with one uav lost at a random time (uniform 20-300 s, a random uav).
``zone_overlap_s`` (two drones in the zone) and ``in_zone_without_lease_s`` must be 0.
``--gps-drift-m``: every drone flies and locates discs on an estimate off by a wandering bias.

    .venv/bin/python bench/mission.py [--layouts 100] [--workers 2] [--gps-drift-m 0.7]
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import time
from multiprocessing import Pool
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fleet.mission.field import load  # noqa: E402
from fleet.mission.plan import build_plan  # noqa: E402
from fleet.fastsim.simkin import SimParams  # noqa: E402
from fleet.fastsim.strategy import STRATEGIES, Sim  # noqa: E402

CASES = {
    "a": {"field": "deploy/field-90x60.toml", "uavs": 3, "discs": 6, "lose": False},
    "b": {"field": "deploy/field-paper.toml", "uavs": 3, "discs": 6, "lose": False},
    "c": {"field": "deploy/field-90x60.toml", "uavs": 3, "discs": 6, "lose": True},
}
_plans: dict[str, object] = {}


def _plan(case: str):
    if case not in _plans:
        c = CASES[case]
        _plans[case] = build_plan(load(ROOT / c["field"]), c["uavs"])
    return _plans[case]


def run_one(job: tuple[str, str, int, float]) -> tuple:
    case, strategy, seed, drift_m = job
    c = CASES[case]
    lose_at = lose_uav = None
    if c["lose"]:
        r = random.Random(seed * 31 + 7)
        lose_at, lose_uav = r.uniform(20.0, 300.0), r.randint(1, c["uavs"])
    t0 = time.perf_counter()
    res = Sim(_plan(case), strategy, seed, n_discs=c["discs"], lose_at_s=lose_at,
              lose_uav=lose_uav, params=SimParams(est_bias_sigma_m=drift_m)).run()
    wall = time.perf_counter() - t0
    return (case, strategy, seed, res.time_s, res.delivered, res.all_delivered and res.completed,
            res.zone_overlap_s, wall, res.ungranted_s)


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    k = (len(xs) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layouts", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gps-drift-m", type=float, default=0.0,
                    help="each drone's position estimate off by a wandering bias of this sigma per "
                         "axis, as fleet sim mission's flag (default 0: every drone knows where it is)")
    args = ap.parse_args()
    jobs = [(case, s, seed, args.gps_drift_m) for case in CASES for s in STRATEGIES
            for seed in range(args.layouts)]
    t0 = time.perf_counter()
    if args.workers > 1:
        with Pool(args.workers) as pool:
            rows = pool.map(run_one, jobs, chunksize=20)
    else:
        rows = [run_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    out: dict[str, object] = {}
    sim_s = sum(r[3] for r in rows)
    for case in CASES:
        block: dict[str, object] = {}
        for s in STRATEGIES:
            rs = [r for r in rows if r[0] == case and r[1] == s]
            ts = [r[3] for r in rs]
            block[s] = {"median_s": round(statistics.median(ts), 1), "p90_s": round(pct(ts, 0.9), 1),
                        "delivered_mean": round(statistics.mean(r[4] for r in rs), 3),
                        "all_delivered_rate": round(sum(r[5] for r in rs) / len(rs), 3),
                        "zone_overlap_s": round(sum(r[6] for r in rs), 2),
                        "in_zone_without_lease_s": round(sum(r[8] for r in rs), 2), "runs": len(rs)}
        bound = block["oracle"]["median_s"]
        for s in STRATEGIES:
            block[s]["over_oracle"] = round(block[s]["median_s"] / bound, 3)
        base, ours = block["riscuer"]["median_s"], block["shared"]["median_s"]
        block["speedup_shared_vs_riscuer"] = round(base / ours, 3)
        block["faster_pct_shared_vs_riscuer"] = round(100 * (1 - ours / base), 1)
        block["faster_pct_shared_vs_scan_first"] = round(
            100 * (1 - ours / block["scan-first"]["median_s"]), 1)
        block["setup"] = CASES[case]
        out[case] = block
    both = [seed for seed in range(args.layouts)
            if all(r[5] for r in rows if r[0] == "c" and r[2] == seed and r[1] in ("shared", "scan-first"))]
    pair = {s: [r[3] for r in rows if r[0] == "c" and r[1] == s and r[2] in both]
            for s in ("shared", "scan-first")}
    out["c"]["both_delivered"] = {"runs": len(both), **{
        s: round(statistics.median(ts), 1) if ts else None for s, ts in pair.items()}}
    bd = out["c"]["both_delivered"]
    out["targets"] = {
        "a_shared_faster_than_riscuer_by_25pct": out["a"]["faster_pct_shared_vs_riscuer"] >= 25.0,
        "a_shared_faster_than_scan_first": out["a"]["faster_pct_shared_vs_scan_first"] > 0,
        "b_shared_faster_than_scan_first": out["b"]["faster_pct_shared_vs_scan_first"] > 0,
        "c_shared_all_delivered_95pct": out["c"]["shared"]["all_delivered_rate"] >= 0.95,
        "c_both_delivered_shared_no_slower": bool(bd["runs"]) and bd["shared"] <= bd["scan-first"]}
    out["runs"] = len(rows)
    out["wall_s"] = round(wall, 1)
    out["virtual_over_wall"] = round(sim_s / max(sum(r[7] for r in rows), 1e-9), 0)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
