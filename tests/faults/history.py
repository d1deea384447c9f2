"""The fault campaign's history and its checker (issue 15; docs/faults.md, "Campaign").

A history is a list of records, one JSON object a line, each with ``t`` (``time.time()`` of this
machine: every namespace shares its clock, whatever wall offset a daemon was given) and ``ev``:

- worker events from ``fleet zone hold --json``: ``request``, ``enter`` (``epoch``, ``fence_t``:
  the lease's fence as the daemon granted it), ``fence`` (a renewal moved it), ``exit``,
  ``abort``, ``timeout``; each with ``uav`` and ``proc`` (the hold process);
- nemesis events: ``fault`` (``kind``, ``start``, ``end``: one window), ``net`` (``drop``: the
  directed pairs ``[i, j]``, "i drops what comes from j", in force from ``t`` on), ``kill``
  (``what`` daemon|worker, ``uav``, ``proc``, ``holder``), ``stop``/``cont``, ``restart``,
  ``clock`` (``uav``, ``offset_s``), ``clear`` (an operator override).

:func:`check` turns it into inside-intervals and reports: overlaps (printed with the events
around them), entries by a drone cut off from a majority for more than 1.2 leases, FCFS
inversions (an enter while a drone that asked earlier still waits), entries per minute under
each fault kind, and the takeover after each holder kill (apart: a *compound* takeover, one
where another drone's clock kept it out of the lease too, see :func:`clock_out`).  A drone that leaves by ``exit`` is
out at that moment; one that aborts, is killed inside or whose stream ends inside is taken to
be out only at its fence (the latest it may physically stay), a stricter check than the abort.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

INF = math.inf


def worker_records(uav: int, proc) -> list[dict]:
    """The history records of one `fleet zone hold --json` process (a ``tests.procs.Proc``)."""
    from tests.lease_check import events_of

    out = []
    for ev in events_of(proc):
        kind = ev.pop("event")
        out.append({**ev, "ev": kind, "uav": uav, "proc": proc.name})
    return out


def write(path: Path, records: list[dict]) -> None:
    with open(path, "w") as f:
        for r in sorted(records, key=lambda r: r["t"]):
            f.write(json.dumps(r) + "\n")


def read(path: Path) -> list[dict]:
    out = []
    for line in Path(path).read_text().splitlines():
        line = line.strip()
        if line.startswith("{"):
            out.append(json.loads(line))
    return out


@dataclass
class Interval:
    start: float
    end: float
    uav: int
    proc: str
    epoch: int
    how: str  # exit | abort | killed | open


@dataclass
class Result:
    intervals: list[Interval] = field(default_factory=list)
    overlaps: list[str] = field(default_factory=list)
    minority: list[str] = field(default_factory=list)
    entries: int = 0
    inversions: int = 0
    takeovers: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    # holder kills while too few other voters could vote (a clock out of bounds): kind -> times
    compound: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    by_fault: dict[str, dict] = field(default_factory=dict)

    def problems(self) -> list[str]:
        return self.overlaps + self.minority


def pct(xs: list[float], p: float) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    return round(s[min(len(s) - 1, max(0, math.ceil(p / 100 * len(s)) - 1))], 4)


def intervals(records: list[dict]) -> list[Interval]:
    """Inside-intervals per hold process (see the module docstring for when one ends)."""
    by_proc: dict[str, list[dict]] = defaultdict(list)
    kills: dict[str, float] = {}
    for r in records:
        if r["ev"] == "kill" and r.get("what") == "worker":
            kills[r["proc"]] = r["t"]
        elif "proc" in r and r["ev"] in ("request", "enter", "fence", "exit", "abort",
                                          "timeout"):
            by_proc[r["proc"]].append(r)
    out = []
    for proc, evs in by_proc.items():
        evs.sort(key=lambda r: r["t"])
        cur: dict | None = None
        fence = -INF
        for r in evs:
            if r["ev"] == "enter":
                cur, fence = r, r.get("fence_t", INF)
            elif r["ev"] == "fence" and cur is not None:
                fence = max(fence, r.get("fence_t", INF))
            elif r["ev"] in ("exit", "abort") and cur is not None:
                end = r["t"] if r["ev"] == "exit" else max(r["t"], fence)
                out.append(Interval(cur["t"], end, cur["uav"], proc, cur.get("epoch", 0), r["ev"]))
                cur = None
        if cur is not None:
            killed = kills.get(proc)
            end = max(killed, fence) if killed is not None else INF
            out.append(Interval(cur["t"], end, cur["uav"], proc, cur.get("epoch", 0),
                                "killed" if killed is not None else "open"))
    return sorted(out, key=lambda i: i.start)


def around(records: list[dict], t0: float, t1: float, limit: int = 40) -> str:
    lines = [f"  {r['t']:.3f} {r['ev']} " + json.dumps({k: v for k, v in r.items()
                                                       if k not in ('t', 'ev')})
             for r in records if t0 <= r["t"] <= t1 and r["ev"] != "fault"]
    return "\n".join(lines[:limit])


def _overlaps(ivs: list[Interval], records: list[dict]) -> list[str]:
    out = []
    for k, a in enumerate(ivs):
        for b in ivs[k + 1:]:
            if b.start >= a.end:
                break
            if b.uav != a.uav:
                out.append(f"OVERLAP: uav {a.uav} inside [{a.start:.3f}, {a.end:.3f}] "
                           f"({a.how}, epoch {a.epoch}, {a.proc}) and uav {b.uav} from "
                           f"{b.start:.3f} (epoch {b.epoch}, {b.proc}); events around it:\n"
                           + around(records, b.start - 2.0, b.start + 0.5))
    return out


def _cut_since(records: list[dict], n: int) -> list[tuple[float, dict[int, float | None]]]:
    """After each ``net`` record: for each drone, since when it has been in a connected set
    smaller than a quorum (None when it is in a majority)."""
    q = n // 2 + 1
    since: dict[int, float | None] = {u: None for u in range(1, n + 1)}
    out = []
    for r in records:
        if r["ev"] != "net":
            continue
        drop = {(i, j) for i, j in r["drop"]}
        for u in range(1, n + 1):
            side = 1 + sum(1 for v in range(1, n + 1)
                           if v != u and (u, v) not in drop and (v, u) not in drop)
            if side >= q:
                since[u] = None
            elif since[u] is None:
                since[u] = r["t"]
        out.append((r["t"], dict(since)))
    return out


def clock_out(records: list[dict], max_ahead_s: float = 0.5):
    """``out(uav, t)``: whether drone ``uav``'s clock keeps it out of the lease at ``t`` (the
    machine clock).  Its lease messages carry its hybrid logical clock, which never goes back:
    the most its wall clock read since its daemon started.  When that is more than
    ``max_ahead_s`` ahead of the others' clocks, they refuse its asks and votes as from the
    future (``LeaseConfig.max_ahead_s``); when its wall clock is that far behind, it refuses
    theirs.  So a drone whose clock was stepped forward stays out after the step is undone,
    until real time catches up with the furthest its clock went (a clock_step window of the
    campaign leaves one out for up to tens of seconds)."""
    offsets: dict[int, list[tuple[float, float]]] = defaultdict(list)
    starts: dict[int, list[float]] = defaultdict(list)
    for r in sorted(records, key=lambda r: r["t"]):
        if r["ev"] == "clock":
            offsets[r["uav"]].append((r["t"], r["offset_s"]))
        elif r["ev"] == "restart":
            starts[r["uav"]].append(r["t"])

    def out(uav: int, t: float) -> bool:
        changes = [(c, o) for c, o in offsets.get(uav, []) if c <= t]
        off = changes[-1][1] if changes else 0.0
        if off < -max_ahead_s:
            return True
        start = max((s for s in starts.get(uav, []) if s <= t), default=-INF)
        furthest, prev = t + off, None
        for c, o in changes:  # the clock read most just before each change (or at start)
            if prev is not None and c > start:
                furthest = max(furthest, c + prev)
            prev = o
        if start > -INF:
            before = [o for c, o in changes if c <= start]
            furthest = max(furthest, start + (before[-1] if before else 0.0))
        return furthest - t > max_ahead_s

    return out


def check(records: list[dict], n: int, lease_s: float) -> Result:
    records = sorted(records, key=lambda r: r["t"])
    res = Result(intervals=intervals(records))
    res.overlaps = _overlaps(res.intervals, records)
    res.entries = len(res.intervals)
    cuts = _cut_since(records, n)
    # FCFS: an enter while another drone that asked earlier (real time) still waits
    waiting: dict[int, float] = {}
    enters: list[tuple[float, int]] = []
    inverted: list[float] = []
    for r in records:
        ev = r["ev"]
        if ev == "kill":  # a killed worker (or one whose daemon died) waits no more
            waiting.pop(r["uav"], None)
            continue
        if "proc" not in r:
            continue
        if ev == "request":
            waiting[r["uav"]] = r["t"]
        elif ev == "enter":
            mine = waiting.pop(r["uav"], r["t"])
            if any(t < mine for u, t in waiting.items() if u != r["uav"]):
                res.inversions += 1
                inverted.append(r["t"])
            enters.append((r["t"], r["uav"]))
            state = next((s for t, s in reversed(cuts) if t <= r["t"]), {})
            s = state.get(r["uav"])
            if s is not None and r["t"] - s > 1.2 * lease_s:
                res.minority.append(f"MINORITY ENTRY: uav {r['uav']} entered at {r['t']:.3f}, "
                                    f"cut off from a majority since {s:.3f}")
        elif ev in ("exit", "abort", "timeout"):
            waiting.pop(r["uav"], None)
    out = clock_out(records)
    quorum = n // 2 + 1
    for r in records:
        if r["ev"] in ("kill", "stop") and r.get("holder"):
            kind = r.get("kind", r["ev"])
            nxt = next((t for t, u in enters if t > r["t"] and u != r["uav"]), None)
            if nxt is not None:
                # at the promises' expiry, the voters other than the (recovering) holder's
                edge = r["t"] + lease_s
                voters = sum(not out(u, edge) for u in range(1, n + 1)
                             if u != r["uav"] or r.get("what") == "worker")  # its daemon lives
                (res.takeovers if voters >= quorum else res.compound)[kind].append(nxt - r["t"])
    for r in records:
        if r["ev"] != "fault":
            continue
        d = res.by_fault.setdefault(r["kind"], {"windows": 0, "seconds": 0.0, "cycles": 0,
                                                "inversions": 0})
        d["windows"] += 1
        d["seconds"] += r["end"] - r["start"]
        d["cycles"] += sum(1 for t, _ in enters if r["start"] <= t < r["end"])
        d["inversions"] += sum(1 for t in inverted if r["start"] <= t < r["end"])
    for d in res.by_fault.values():
        d["entries_per_min"] = round(60.0 * d["cycles"] / d["seconds"], 1) if d["seconds"] else None
        inv = d.pop("inversions")
        d["fcfs_inversions_pct"] = round(100.0 * inv / d["cycles"], 1) if d["cycles"] else None
        d["seconds"] = round(d["seconds"], 1)
    return res


def summary(res: Result) -> dict:
    crash = res.takeovers.get("kill_holder_daemon", [])
    return {
        "cycles": res.entries, "overlaps": len(res.overlaps),
        "minority_entries": len(res.minority),
        "fcfs_inversions_pct": round(100.0 * res.inversions / res.entries, 2) if res.entries
        else None,
        "takeover_p50_s": pct(crash, 50), "takeover_p99_s": pct(crash, 99),
        "takeovers": len(crash),
        "takeover_by_fault": {k: {"n": len(v), "p50_s": pct(v, 50), "p99_s": pct(v, 99),
                                  "max_s": pct(v, 100)} for k, v in sorted(res.takeovers.items())},
        # kills with too few other voters able to vote at the expiry (a clock out of bounds):
        # the takeover waits for the restarted holder's voter to recover, a double fault
        "takeover_compound": {k: {"n": len(v), "p50_s": pct(v, 50), "max_s": pct(v, 100)}
                              for k, v in sorted(res.compound.items())},
        "by_fault": dict(sorted(res.by_fault.items())),
    }
