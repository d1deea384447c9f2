"""The interval checker for real processes: reads `fleet zone hold --json` streams.

Every stream is the stdout of one `fleet zone hold` process acting for one drone: JSON objects,
one a line, ``request``/``enter``/``exit``/``abort``/``timeout`` with ``t = time.time()`` of this
machine (all processes of a test run on the same machine, so the times are comparable, whatever
``--wall-offset-s`` the daemons were given).  An interval is ``[enter, exit | abort]``; a stream
that ends inside (its process was killed) stays open until ``killed_t`` or, when the caller does
not know, forever, so it overlaps everything after it: the checker errs on the side of a failure.

The event-level bookkeeping is :class:`fleet.consensus.simcheck.Checker` (the simulator's
checker), fed in time order; this module adds the parsing and the figures a process run has and
the simulator does not: hand-off latency, takeover latency after a crash, the longest wait.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from fleet.consensus.simcheck import Checker
from tests.wait import wait_for

INF = math.inf


@dataclass
class Stream:
    uav: int
    lines: list[str]
    killed_t: float | None = None  # when the hold process itself was killed (open interval end)
    name: str = ""

    def events(self) -> list[dict]:
        out = []
        for line in self.lines:
            line = line.strip()
            if not line.startswith("{"):
                continue
            try:
                ev = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(ev, dict) and "event" in ev:
                out.append(ev)
        return out


@dataclass
class Report:
    intervals: list[tuple[float, float, int]] = field(default_factory=list)
    overlaps: list[str] = field(default_factory=list)
    inversions: int = 0
    entries: int = 0
    aborts: int = 0
    timeouts: int = 0
    waits_s: list[float] = field(default_factory=list)
    handoffs_s: list[float] = field(default_factory=list)
    takeovers_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, object]:
        return {
            "entries": self.entries, "overlaps": len(self.overlaps), "inversions": self.inversions,
            "aborts": self.aborts, "timeouts": self.timeouts,
            "wait_p50_s": pct(self.waits_s, 50), "wait_max_s": pct(self.waits_s, 100),
            "handoff_p50_ms": ms(pct(self.handoffs_s, 50)),
            "handoff_p99_ms": ms(pct(self.handoffs_s, 99)),
            "takeover_p50_s": pct(self.takeovers_s, 50),
            "takeover_p99_s": pct(self.takeovers_s, 99),
            "takeovers": len(self.takeovers_s),
        }

    def assert_ok(self, context: str = "") -> None:
        assert not self.overlaps, (f"{len(self.overlaps)} overlapping inside-intervals {context}:"
                                   f"\n" + "\n".join(self.overlaps[:20]))


def pct(xs: list[float], p: float) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    k = min(len(s) - 1, max(0, math.ceil(p / 100 * len(s)) - 1))
    return round(s[k], 4)


def ms(x: float | None) -> float | None:
    return None if x is None else round(x * 1000, 1)


def check(streams: list[Stream], crashes: list[tuple[float, int]] = ()) -> Report:
    """Check every stream together.  ``crashes``: (machine time, uav) of each holder crash the
    test injected; the takeover latency is from the crash to the next other drone's enter."""
    rep = Report()
    timeline: list[tuple[float, int, str, int, dict]] = []  # (t, order, kind, uav, event)
    order = {"exit": 0, "abort": 0, "end": 0, "timeout": 1, "request": 2, "enter": 3}
    for s in streams:
        inside = False
        waiting = False
        for ev in s.events():
            kind, t = ev["event"], float(ev.get("t", 0.0))
            if kind == "request":
                waiting = True
            elif kind == "enter":
                inside, waiting = True, False
            elif kind in ("exit", "abort"):
                rep.aborts += kind == "abort"
                if not inside:  # gave up while waiting: a withdrawal, not an exit
                    waiting = False
                    timeline.append((t, order["timeout"], "gone", s.uav, ev))
                    continue
                inside = False
            elif kind == "timeout":
                waiting = False
                rep.timeouts += 1
            else:
                continue
            timeline.append((t, order[kind], kind, s.uav, ev))
        if inside:  # killed inside: open until its kill time (or forever)
            end = s.killed_t if s.killed_t is not None else INF
            timeline.append((end, order["end"], "end", s.uav, {}))
        elif waiting:
            end = s.killed_t if s.killed_t is not None else INF
            timeline.append((end, order["timeout"], "gone", s.uav, {}))
    timeline.sort(key=lambda e: (e[0], e[1]))

    chk = Checker(n=len({s.uav for s in streams}), lease_s=1.0)
    enters: list[tuple[float, int]] = []
    last_exit: tuple[float, int] | None = None
    for t, _, kind, uav, ev in timeline:
        if kind == "request":
            chk.request(uav, t, None)
        elif kind == "enter":
            if last_exit is not None and last_exit[1] != uav and not chk.inside:
                rep.handoffs_s.append(t - last_exit[0])
            last_exit = None
            chk.enter(uav, t, int(ev.get("epoch", 0)), None, minority=False, faulty=False)
            enters.append((t, uav))
        elif kind in ("exit", "abort", "end"):
            chk.exit(uav, t, INF)
            # a hand-off counts only when somebody was already waiting at the exit
            last_exit = (t, uav) if chk.pending and kind == "exit" else None
        elif kind in ("timeout", "gone"):
            chk.crash(uav)
    rep.overlaps = list(chk.overlaps)
    rep.inversions = chk.real_time_inversions
    rep.entries = chk.entries
    rep.waits_s = list(chk.waits)
    rep.intervals = sorted(chk.intervals)
    for crash_t, crashed in crashes:
        nxt = next((t for t, u in enters if t > crash_t and u != crashed), None)
        if nxt is not None:
            rep.takeovers_s.append(nxt - crash_t)
    return rep


def streams_from_procs(procs: list[tuple[int, str]]) -> list[Stream]:
    """(uav, stdout text) pairs -> streams."""
    return [Stream(uav, text.splitlines()) for uav, text in procs]


# -- running `fleet zone hold` processes ----------------------------------------------------------

def hold_args(path, uav: int, seconds: float, cycles: int = 1, timeout_s: float | None = None
              ) -> list[str]:
    args = ["zone", "hold", "--config", str(path), "--uav", str(uav), "--seconds", str(seconds),
            "--cycles", str(cycles), "--json"]
    if timeout_s is not None:
        args += ["--timeout", str(timeout_s)]
    return args


def events_of(proc) -> list[dict]:
    """The JSON events a `tests.procs.Proc` running `fleet zone hold --json` printed so far."""
    try:
        text = proc.log_path.read_text(errors="replace")
    except OSError:
        return []
    return Stream(0, text.splitlines()).events()


def stream_of(proc, uav: int, killed_t: float | None = None) -> Stream:
    s = Stream(uav, proc.log_path.read_text(errors="replace").splitlines(), killed_t, proc.name)
    return s


def wait_event(proc, kind: str, timeout_s: float, after: float = 0.0, what: str = "") -> dict:
    """Block until ``proc`` printed an event ``kind`` with ``t > after``; bounded."""
    def seen() -> dict | None:
        return next((ev for ev in events_of(proc)
                     if ev["event"] == kind and ev.get("t", 0) > after), None)
    try:
        return wait_for(seen, timeout_s, f"{proc.name} to print {kind!r} {what}", every_s=0.01)
    except AssertionError as e:
        raise AssertionError(f"{e}; it printed {events_of(proc)[-5:]}") from None


def report(streams: list[Stream], crashes=(), label: str = "") -> Report:
    """Check, print the summary (pytest -s shows it; it is in the failure output anyway), and
    assert that no two inside-intervals overlap."""
    rep = check(streams, crashes)
    print(f"lease check {label}: {json.dumps(rep.summary())}")
    rep.assert_ok(label)
    return rep


def start_daemons(fleet, path, cfg, extra: dict[int, list[str]] | None = None,
                  starter=None) -> dict[int, object]:
    """One `fleet peer` per roster drone (``starter(uav, name, args)`` to start it elsewhere,
    for example in a namespace)."""
    procs = {}
    for u in cfg.roster:
        args = ["peer", "--config", str(path), "--uav", str(u), *(extra or {}).get(u, [])]
        procs[u] = starter(u, f"peer{u}", args) if starter else fleet.start(f"peer{u}", args)
    return procs


def views(cfg, uavs=None, timeout_s: float = 1.0) -> dict[int, object] | None:
    """Each daemon's FleetView over its local socket; None if one does not answer in time."""
    from fleet.errors import LinkError
    from fleet.peer.local import LocalClient

    out = {}
    for u in uavs or cfg.roster:
        try:
            with LocalClient(cfg.local_endpoint(u), declare_alive=False) as c:
                out[u] = c.wait_view(timeout_s)
        except LinkError:
            return None
    return out


def wait_mesh(cfg, timeout_s: float = 20.0, uavs=None) -> None:
    """Until every daemon (of ``uavs``) sees every one of ``uavs`` alive."""
    import os

    uavs = list(uavs or cfg.roster)
    socks = [cfg.local_endpoint(u).split("/", 1)[1] for u in uavs]
    last = None

    def together() -> bool:
        nonlocal last
        if not all(os.path.exists(s) for s in socks):
            return False
        last = views(cfg, uavs)
        return last is not None and all(
            all(mv.status == "alive" for mv in v.members if mv.uav in uavs) for v in last.values())
    try:
        wait_for(together, timeout_s, f"daemons {uavs} to see each other", every_s=0.1)
    except AssertionError as e:
        raise AssertionError(f"{e}: {last}") from None


def zone_stats(cfg, uavs=None) -> dict[int, dict[str, int]]:
    v = views(cfg, uavs, timeout_s=2.0) or {}
    return {u: dict(fv.zone_stats) for u, fv in v.items()}


def fast_lease(duration_s: float = 1.5):
    """Short lease timing for tests (the core needs exit lead 0.5 < enter margin < good time)."""
    from fleet import config

    return config.Lease(duration_s=duration_s, enter_margin_s=0.7, renew_before_s=1.0)


class HoldLoop:
    """A drone's worker that wants the zone again and again: `fleet zone hold --cycles K`
    processes started one after the other (a new one when the last ended, whatever its exit
    code) until :meth:`stop`.  ``streams()`` gives every process's stream."""

    def __init__(self, fleet, path, uav: int, seconds: float, cycles: int = 1000,
                 timeout_s: float = 60.0, extra: list[str] = ()) -> None:
        import threading

        self.fleet, self.path, self.uav = fleet, path, uav
        self.seconds, self.cycles, self.timeout_s = seconds, cycles, timeout_s
        self.extra = list(extra)  # more `fleet zone hold` arguments (random hold times, seed)
        self.procs: list = []
        self.codes: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"hold{uav}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            k += 1
            p = self.fleet.start(f"hold{self.uav}_{k}", hold_args(
                self.path, self.uav, self.seconds, self.cycles, self.timeout_s) + self.extra)
            self.procs.append(p)
            while p.p.poll() is None and not self._stop.is_set():
                self._stop.wait(0.05)
            if p.p.poll() is not None:
                self.codes.append(p.p.returncode)

    def stop(self, timeout_s: float = 10.0) -> None:
        import signal as _signal

        self._stop.set()
        self._thread.join(timeout_s)
        for p in self.procs:
            p.signal(_signal.SIGTERM)  # a holder exits (prints exit, releases), a waiter stops
        for p in self.procs:
            try:
                p.p.wait(timeout_s)
            except Exception:
                p.signal(_signal.SIGKILL)

    def streams(self) -> list[Stream]:
        return [stream_of(p, self.uav) for p in self.procs]

    def enters(self, after: float = 0.0, before: float = INF) -> list[float]:
        return [ev["t"] for p in self.procs for ev in events_of(p)
                if ev["event"] == "enter" and after < ev["t"] < before]
