"""A fault campaign for the drop-zone lease (issue 15), printing JSON.

    bench/faults.py [--cycles N] [--seed S] [--out DIR]
    bench/faults.py --check DIR      # the checker again over DIR's histories, same JSON

Runs :class:`tests.faults.campaign.Campaign` at N = 3 and N = 5: each drone's daemon in its own
network namespace under the lab nemesis (kills, stops, partitions, one-way cuts, flaps, loss,
a bandwidth limit, clock offsets and steps), then on loopback behind the seeded UDP shim (delay,
reordering, duplication).  ``--cycles`` is the total of lease cycles over the four runs (60 %
lab, 40 % shim, half each at N = 3 and 5).  Every history goes to ``DIR/history-<run>.jsonl``
and through :func:`tests.faults.history.check`; the JSON has the figures of each run and of all
together.  Needs root (namespaces, nftables, tc).  Exit code 1 on any overlap or minority entry.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.faults import history  # noqa: E402
from tests.faults.campaign import Campaign  # noqa: E402

LEASE_S = 1.5


def checked(workdir: Path, n: int, mode: str, records: list[dict], seconds: float,
            windows: int) -> tuple[list[float], list[float], dict]:
    res = history.check(records, n, LEASE_S)
    for p in res.problems()[:5]:
        print(p, file=sys.stderr)
    out = {"n": n, "mode": mode, "seconds": round(seconds, 1), "windows": windows,
           "history": str(workdir / "history.jsonl"), **history.summary(res)}
    return (res.takeovers.get("kill_holder_daemon", []),
            res.compound.get("kill_holder_daemon", []), out)


def recheck(workdir: Path, n: int, mode: str) -> tuple[list[float], list[float], dict]:
    """A run's history read back and checked (its length: first to last record)."""
    records = history.read(workdir / "history.jsonl")
    ts = [r["t"] for r in records]
    return checked(workdir, n, mode, records, max(ts) - min(ts) if ts else 0.0,
                   sum(r["ev"] == "fault" for r in records))


def run_one(workdir: Path, n: int, mode: str, seed: int, cycles: int, max_s: float,
            window_s=(2.0, 4.0)) -> tuple[list[float], list[float], dict]:
    t0 = time.monotonic()
    with Campaign(workdir, n, mode, seed, LEASE_S, window_s=window_s,
                  log=lambda s: print(s, file=sys.stderr)) as c:
        c.run(cycles, max_s)
        windows = c.windows
    records = c.records  # filled by close()
    history.write(workdir / "history.jsonl", records)
    return checked(workdir, n, mode, records, time.monotonic() - t0, windows)


def _on_sigterm(*_: object) -> None:
    """SIGTERM (a timeout, the operator) unwinds like Ctrl-C, so every campaign cleans up; a
    second one (``timeout`` forwards its own) must not interrupt that cleanup."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=10_000, help="lease cycles in total")
    ap.add_argument("--seed", type=int, default=None, help="the schedule's seed (default 1; "
                    "with --check, the seed the run had, for the report)")
    ap.add_argument("--out", default=None, help="folder for the histories (default: a temp one)")
    ap.add_argument("--max-s", type=float, default=None,
                    help="time budget per run (default: 2 s per cycle, at least 120 s)")
    ap.add_argument("--runs", default="lab3,lab5,shim3,shim5",
                    help="which runs, comma-separated (lab3, lab5, shim3, shim5)")
    ap.add_argument("--check", default=None, metavar="DIR",
                    help="run nothing: check DIR/<run>/history.jsonl of an earlier run again")
    args = ap.parse_args(argv)
    seed = 1 if args.seed is None else args.seed
    signal.signal(signal.SIGTERM, _on_sigterm)
    out_dir = Path(args.check or args.out or tempfile.mkdtemp(prefix="fleet-faults-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    out_dir.chmod(0o700)  # the daemons' local sockets live under it: a folder of ours alone
    share = {"lab3": 0.3, "lab5": 0.3, "shim3": 0.2, "shim5": 0.2}
    runs = [r for r in args.runs.split(",") if r]
    total = sum(share[r] for r in runs)
    results, crash, compound = [], [], []
    for k, name in enumerate(runs):
        mode, n = name[:-1], int(name[-1])
        cycles = max(1, round(args.cycles * share[name] / total))
        max_s = args.max_s or max(120.0, 2.0 * cycles)
        if args.check:
            if not (out_dir / name / "history.jsonl").exists():
                continue
            tk, tc, res = recheck(out_dir / name, n, mode)
        else:
            tk, tc, res = run_one(out_dir / name, n, mode, seed + k, cycles, max_s)
        print(json.dumps(res), file=sys.stderr)
        results.append(res)
        crash += tk
        compound += tc
    merged: dict[str, dict] = {}
    for r in results:
        for kind, d in r["by_fault"].items():
            m = merged.setdefault(kind, {"cycles": 0, "seconds": 0.0})
            m["cycles"] += d["cycles"]
            m["seconds"] += d["seconds"]
    for m in merged.values():
        m["entries_per_min"] = round(60 * m["cycles"] / m["seconds"], 1) if m["seconds"] else None
        m["seconds"] = round(m["seconds"], 1)
    report = {
        "seed": seed if not args.check or args.seed is not None else None,
        "checked_again": args.check is not None, "lease_s": LEASE_S, "bound_s": LEASE_S + 0.1,
        "cycles": sum(r["cycles"] for r in results), "cycles_asked": args.cycles,
        "overlaps": sum(r["overlaps"] for r in results),
        "minority_entries": sum(r["minority_entries"] for r in results),
        "fcfs_inversions_pct": round(sum(r["fcfs_inversions_pct"] * r["cycles"] for r in results)
                                     / max(1, sum(r["cycles"] for r in results)), 2),
        "takeover_p50_s": history.pct(crash, 50), "takeover_p99_s": history.pct(crash, 99),
        "takeovers": len(crash),
        # holder kills while another drone's clock kept it out too (a double fault: the
        # takeover waits for the restarted holder's voter); not in the p50/p99 above
        "takeover_compound": {"n": len(compound), "p50_s": history.pct(compound, 50),
                              "max_s": history.pct(compound, 100)},
        "by_fault": dict(sorted(merged.items())), "runs": results,
    }
    print(json.dumps(report, indent=1))
    return 1 if report["overlaps"] or report["minority_entries"] else 0


if __name__ == "__main__":
    sys.exit(main())
