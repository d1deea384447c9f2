"""A fault campaign (issue 15): real daemons and workers cycling the zone under a seeded nemesis.

``Campaign(workdir, n, mode, seed)`` starts ``n`` `fleet peer` daemons, each in its own network
namespace (``mode="lab"``: TCP over a bridge, faults with nftables and ``tc tbf``) or on
loopback behind the seeded UDP shim (``mode="shim"``: delay, reordering, duplication), and one
worker per drone (:class:`tests.lease_check.HoldLoop`: `fleet zone hold` asking again and again,
holding a seeded random 20-100 ms).  :meth:`Campaign.run` plays fault windows drawn by
:func:`plan` from the seed (rounds of every kind in a shuffled order; targets, durations and
every other draw come from the window's own seed, so the schedule is the seed's) until enough
cycles are done, and :meth:`Campaign.close` returns the history (:mod:`tests.faults.history`).
Each window is healed before the next; after a restart the next window waits for the mesh.
"""

from __future__ import annotations

import random
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from tests import lease_check as lc
from tests.faults import fleets, history, netns
from tests.faults.shim import Faults
from tests.procs import Fleet
from tests.wait import wait_for

LAB_KINDS = ("none", "kill_daemon", "kill_holder_daemon", "kill_worker", "kill_holder_worker",
             "stop_holder", "partition_1", "partition_2_3", "one_way", "flap", "loss_1",
             "loss_10", "loss_20", "bandwidth", "clock_offset", "clock_step")
SHIM_KINDS = ("none", "delay", "reorder", "duplicate", "kill_holder_daemon")
SHIM_FAULTS = {"delay": Faults(delay_ms=40.0), "duplicate": Faults(dup=0.25, dup_ms=5.0),
               "reorder": Faults(delay_ms=10.0, reorder=0.15, reorder_ms=40.0)}
BANDWIDTH_KBIT = 64
HOLD_S = (0.02, 0.1)
# a fault aimed at the holder waits this long for one (after a partition or a clock step the
# fleet may take a few leases to cycle again; 2 s once found none in a whole 90-cycle run)
HOLDER_WAIT_S = 6.0


@dataclass(frozen=True)
class Window:
    kind: str
    duration_s: float
    sub_seed: int  # every draw inside the window (targets, flaps, offsets) comes from this


def kinds_for(mode: str, n: int) -> tuple[str, ...]:
    if mode == "shim":
        return SHIM_KINDS
    return tuple(k for k in LAB_KINDS if k != "partition_2_3" or n >= 5)


def plan(seed: int, kinds: tuple[str, ...], window_s: tuple[float, float]):
    """Rounds of every kind once, each round shuffled; infinite, reproducible from ``seed``."""
    rng = random.Random(seed)
    while True:
        order = list(kinds)
        rng.shuffle(order)
        for k in order:
            yield Window(k, round(rng.uniform(*window_s), 3), rng.randrange(2 ** 31))


class Campaign:
    def __init__(self, workdir: Path, n: int, mode: str, seed: int, lease_s: float = 1.5,
                 window_s: tuple[float, float] = (2.0, 4.0), gap_s: float = 0.5,
                 log=print) -> None:
        self.dir, self.n, self.mode, self.seed = Path(workdir), n, mode, seed
        self.lease_s, self.window_s, self.gap_s, self.log = lease_s, window_s, gap_s, log
        self.kinds = kinds_for(mode, n)
        self.records: list[dict] = []
        self.fleet = Fleet(self.dir)
        self.lab = self.shim = None
        self.drop: set[tuple[int, int]] = set()
        self.daemons: dict[int, object] = {}
        self.loops: dict[int, lc.HoldLoop] = {}
        self.restarts = 0
        self.windows = 0

    # -- set-up and tear-down -------------------------------------------------------------------
    def open(self) -> "Campaign":
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        return self

    def _open(self) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        lease = lc.fast_lease(self.lease_s)
        if self.mode == "lab":
            why = netns.available()
            if why is not None:
                raise RuntimeError(f"the lab campaign needs network namespaces: {why}")
            netns.clean_leftovers()
            self.lab = netns.NetLab(netns.lab_prefix(f"c{self.n}"), self.n).open()
            self.cfg, self.path = fleets.lab_fleet(self.dir, self.lab, fleet=f"c{self.n}",
                                                   lease=lease)
        else:
            self.cfg, self.path, self.shim = fleets.shim_fleet(
                self.dir, self.n, fleet=f"s{self.n}", lease=lease, seed=self.seed)
            self.shim.start()
        for u in self.cfg.roster:
            self._clock(u, 0.0)
            self.daemons[u] = self._start_daemon(u)
        lc.wait_mesh(self.cfg, timeout_s=30)
        for u in self.cfg.roster:
            extra = ["--seconds-max", str(HOLD_S[1]), "--seed", str(self.seed * 1000 + u)]
            self.loops[u] = lc.HoldLoop(self.fleet, self.path, u, HOLD_S[0], extra=extra)

    def close(self) -> list[dict]:
        """Stop everything, remove the lab, and return the history."""
        for loop in self.loops.values():
            loop.stop()
        for u, loop in self.loops.items():
            for p in loop.procs:
                self.records += history.worker_records(u, p)
        for p in self.daemons.values():
            p.signal(signal.SIGCONT)
        self.fleet.stop_all()
        if self.lab is not None:
            self.lab.close()
        if self.shim is not None:
            self.shim.close()
        return sorted(self.records, key=lambda r: r["t"])

    def __enter__(self) -> "Campaign":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the run ------------------------------------------------------------------------------
    def entries(self) -> int:
        return sum(len(loop.enters()) for loop in self.loops.values())

    def run(self, cycles: int, max_s: float, min_rounds: int = 1) -> None:
        """Play windows until ``cycles`` entries and ``min_rounds`` rounds of every kind, or
        ``max_s`` seconds (the last window is finished)."""
        t0 = time.monotonic()
        for w in plan(self.seed, self.kinds, self.window_s):
            done_rounds = self.windows // len(self.kinds)
            if self.entries() >= cycles and done_rounds >= min_rounds:
                break
            if time.monotonic() - t0 > max_s:
                self.log(f"campaign n={self.n} {self.mode}: time budget {max_s} s used up")
                break
            self._window(w)
            self.windows += 1

    def note(self, ev: str, **fields: object) -> None:
        self.records.append({"t": time.time(), "ev": ev, **fields})

    def _window(self, w: Window) -> None:
        rng = random.Random(w.sub_seed)
        start = time.time()
        end_mono = time.monotonic() + w.duration_s
        restarted = getattr(self, f"_f_{w.kind.split('_')[0]}")(w, rng, end_mono)
        _sleep_until(end_mono)
        end = time.time()
        self._heal()
        self.records.append({"t": start, "ev": "fault", "kind": w.kind, "start": start,
                             "end": end, "sub_seed": w.sub_seed, "duration_s": w.duration_s})
        if restarted:
            try:
                lc.wait_mesh(self.cfg, timeout_s=20)
            except AssertionError as exc:
                self.note("mesh_timeout", detail=str(exc)[:300])
        time.sleep(self.gap_s)  # a quiet gap between windows (a schedule, not a wait)

    # -- faults (each returns whether it restarted a daemon) ----------------------------------
    def _f_none(self, w, rng, end) -> bool:
        return False

    def _f_kill(self, w: Window, rng: random.Random, end: float) -> bool:
        holder = "holder" in w.kind
        u = self._wait_holder(HOLDER_WAIT_S) if holder else rng.choice(sorted(self.cfg.roster))
        if u is None:
            self.note("no_holder", kind=w.kind)
            return False
        if "worker" in w.kind:
            p = self.loops[u].procs[-1]
            self.note("kill", what="worker", uav=u, proc=p.name, holder=holder, kind=w.kind)
            p.signal(signal.SIGKILL)
            return False
        self.note("kill", what="daemon", uav=u, proc=self.daemons[u].name, holder=holder,
                  kind=w.kind)
        self.daemons[u].signal(signal.SIGKILL)
        self.daemons[u].p.wait(5)
        if not holder:  # down for a while; a holder's daemon comes back at once
            _sleep_until(min(end, time.monotonic() + rng.uniform(0.3, 1.5)))
        self.daemons[u] = self._start_daemon(u)
        self.note("restart", uav=u, proc=self.daemons[u].name)
        return True

    def _f_stop(self, w: Window, rng: random.Random, end: float) -> bool:
        u = self._wait_holder(HOLDER_WAIT_S)
        if u is None:
            self.note("no_holder", kind=w.kind)
            return False
        self.note("stop", uav=u, holder=True, kind=w.kind)
        self.daemons[u].signal(signal.SIGSTOP)
        _sleep_until(max(end, time.monotonic() + rng.uniform(1.2, 2.0) * self.lease_s))
        self.daemons[u].signal(signal.SIGCONT)
        self.note("cont", uav=u)
        return False

    def _f_partition(self, w: Window, rng: random.Random, end: float) -> bool:
        roster = sorted(self.cfg.roster)
        side = rng.sample(roster, 1 if w.kind == "partition_1" else 2)
        self._cut(side, [u for u in roster if u not in side])
        return False

    def _f_one(self, w: Window, rng: random.Random, end: float) -> bool:  # one_way
        roster = sorted(self.cfg.roster)
        u = rng.choice(roster)
        others = [v for v in roster if v != u]
        if rng.random() < 0.5:  # deaf: u hears nobody, everybody hears u
            self.lab.drop_from(u, others)
            self.drop |= {(u, v) for v in others}
        else:  # mute: nobody hears u, u hears everybody
            for v in others:
                self.lab.drop_from(v, [u])
            self.drop |= {(v, u) for v in others}
        self._net()
        return False

    def _f_flap(self, w: Window, rng: random.Random, end: float) -> bool:
        roster = sorted(self.cfg.roster)
        u = rng.choice(roster)
        for _ in range(100):
            if time.monotonic() >= end:
                break
            self._cut([u], [v for v in roster if v != u])
            _sleep_until(min(end, time.monotonic() + rng.uniform(0.5, 2.0)))
            self._heal()
            _sleep_until(min(end, time.monotonic() + rng.uniform(0.5, 2.0)))
        return False

    def _f_loss(self, w: Window, rng: random.Random, end: float) -> bool:
        percent = int(w.kind.split("_")[1])
        self.lab.loss(percent)
        self.note("loss", percent=percent)
        return False

    def _f_bandwidth(self, w: Window, rng: random.Random, end: float) -> bool:
        self.lab.limit_rate(BANDWIDTH_KBIT)
        self.note("bandwidth", kbit=BANDWIDTH_KBIT)
        return False

    def _f_clock(self, w: Window, rng: random.Random, end: float) -> bool:
        roster = sorted(self.cfg.roster)
        if w.kind == "clock_offset":
            for u in roster:
                self._clock(u, round(rng.uniform(-5.0, 5.0), 3))
            return False
        u, offset = rng.choice(roster), 0.0
        for _ in range(100):  # clock_step: one drone's wall clock jumps back and forth
            if time.monotonic() >= end:
                break
            offset = round(offset + rng.choice((-1, 1)) * rng.uniform(1.0, 10.0), 3)
            self._clock(u, offset)
            _sleep_until(min(end, time.monotonic() + rng.uniform(0.3, 1.0)))
        return False

    def _f_delay(self, w, rng, end) -> bool:
        return self._shim(w)

    def _f_reorder(self, w, rng, end) -> bool:
        return self._shim(w)

    def _f_duplicate(self, w, rng, end) -> bool:
        return self._shim(w)

    def _shim(self, w: Window) -> bool:
        self.shim.faults = SHIM_FAULTS[w.kind]
        self.note("shim", faults=repr(self.shim.faults))
        return False

    # -- helpers ------------------------------------------------------------------------------
    def _start_daemon(self, u: int):
        self.restarts += 1
        name = f"peer{u}_{self.restarts}"
        args = ["peer", "--config", str(self.path), "--uav", str(u),
                "--wall-offset-file", str(self.dir / f"clock{u}")]
        if self.lab is None:
            return self.fleet.start(name, args)
        p = self.lab.start(u, name, args, self.dir)
        self.fleet.procs[name] = p
        return p

    def _clock(self, u: int, offset_s: float) -> None:
        (self.dir / f"clock{u}").write_text(f"{offset_s}\n")
        self.note("clock", uav=u, offset_s=offset_s)

    def _cut(self, side: list[int], rest: list[int]) -> None:
        self.lab.partition(side, rest)
        self.drop |= {(i, j) for i in side for j in rest} | {(j, i) for i in side for j in rest}
        self._net()

    def _net(self) -> None:
        self.note("net", drop=sorted([i, j] for i, j in self.drop))

    def _heal(self) -> None:
        if self.lab is not None:
            for i in sorted(self.cfg.roster):  # one drone at a time, each recorded at once:
                self.lab.heal([i])  # a flush can take a second on a loaded machine
                if any(a == i for a, _ in self.drop):
                    self.drop = {(a, b) for a, b in self.drop if a != i}
                    self._net()
            self.lab.unlimit_rate()
        if self.shim is not None and self.shim.faults != Faults():
            self.shim.faults = Faults()
            self.note("shim", faults=repr(Faults()))
        for u, p in self.daemons.items():
            p.signal(signal.SIGCONT)
        for u in self.cfg.roster:
            path = self.dir / f"clock{u}"
            if path.read_text().strip() not in ("0.0", "0"):
                self._clock(u, 0.0)
        if self.drop:
            self.drop.clear()
            self._net()

    def _wait_holder(self, timeout_s: float) -> int | None:
        def holder() -> int | None:
            return next((u for u, loop in self.loops.items()
                         if loop.procs and _last_event(loop.procs[-1]) == "enter"), None)
        try:
            return wait_for(holder, timeout_s, "a holder", every_s=0.005)
        except AssertionError:  # none entered: the caller counts it
            return None


def _last_event(proc) -> str | None:
    """The kind of the last JSON event a hold process printed (read from its log's tail)."""
    try:
        with open(proc.log_path, "rb") as f:
            f.seek(0, 2)
            f.seek(max(0, f.tell() - 400))
            tail = f.read().decode(errors="replace")
    except OSError:
        return None
    for line in reversed(tail.splitlines()):
        if line.startswith('{"event": "'):
            return line[11:].split('"', 1)[0]
    return None


def _sleep_until(mono_s: float) -> None:
    left = mono_s - time.monotonic()
    if left > 0:
        time.sleep(left)
