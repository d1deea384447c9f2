"""Crashes around the drop zone, with real `fleet peer` daemons and `fleet zone hold` workers.

- SIGKILL of the holder's daemon inside the zone: the worker aborts at once (its daemon is
  gone), the zone stays closed until the voters' promises to it have run out, then the next
  waiter enters;
- SIGKILL of a requester's daemon and of another requester's worker mid-request: nobody waits
  on them (no deadlock), and a restarted daemon serves again after its recovery wait;
- SIGSTOP of the holder's daemon for longer than its lease, then SIGCONT: its worker fenced
  itself before the lease ended, others took over, and the resumed daemon claims nothing;
  its old notes, replayed, are counted as stale by every voter and change nothing.

Every run is checked for overlapping inside-intervals (tests/lease_check.py).
"""

from __future__ import annotations

import signal
import time

import pytest

from fleet.wire.zone import Held, Released, decode
from tests import lease_check as lc
from tests.fleetfile import make
from tests.wait import wait_for

pytestmark = pytest.mark.system
L = 1.5


def queued(cfg, uavs, wanted) -> bool:
    v = lc.views(cfg, uavs)
    return v is not None and any(set(wanted) <= set(z.queue) | ({z.holder} - {None})
                                 for fv in v.values() for z in fv.zones)


def setup(tmp_path, fleet, n=3):
    cfg, path = make(tmp_path, n, lease=lc.fast_lease(L))
    daemons = lc.start_daemons(fleet, path, cfg)
    lc.wait_mesh(cfg)
    return cfg, path, daemons


def test_holder_daemon_killed_inside(tmp_path, fleet):
    cfg, path, daemons = setup(tmp_path, fleet)
    h1 = fleet.start("hold1", lc.hold_args(path, 1, 30))
    lc.wait_event(h1, "enter", 15)
    waiters = {u: fleet.start(f"hold{u}", lc.hold_args(path, u, 0.2, timeout_s=20))
               for u in (2, 3)}
    wait_for(lambda: queued(cfg, [2, 3], [2, 3]), 5, "2 and 3 queued")
    t_kill = time.time()
    daemons[1].signal(signal.SIGKILL)
    abort = lc.wait_event(h1, "abort", 3)
    first = min((lc.wait_event(p, "enter", L + 5) for p in waiters.values()),
                key=lambda e: e["t"])
    for u, p in waiters.items():
        assert p.p.wait(20) == 0, lc.events_of(p)
    rep = lc.report([lc.stream_of(h1, 1)] + [lc.stream_of(p, u) for u, p in waiters.items()],
                    crashes=[(t_kill, 1)], label="holder daemon SIGKILL")
    takeover = first["t"] - t_kill
    print(f"worker aborted {abort['t'] - t_kill:.3f} s after the kill ({abort['reason']}); "
          f"next holder entered after {takeover:.3f} s")
    assert abort["t"] - t_kill < L, "the worker must fence itself before its lease can end"
    # the promises to the dead holder were renewed shortly before the kill: the zone stays
    # closed for most of a lease (a hand-off without a crash takes tens of milliseconds)
    assert takeover > 0.5 and takeover < L + 3.0
    assert rep.entries == 3


def test_requester_killed_mid_request(tmp_path, fleet):
    cfg, path, daemons = setup(tmp_path, fleet)
    h1 = fleet.start("hold1", lc.hold_args(path, 1, 4.0))  # long enough for slow starts
    lc.wait_event(h1, "enter", 15)
    h2 = fleet.start("hold2", lc.hold_args(path, 2, 0.2, timeout_s=20))
    h3 = fleet.start("hold3", lc.hold_args(path, 3, 0.2, timeout_s=20))
    wait_for(lambda: queued(cfg, [1, 3], [2, 3]), 5, "2 and 3 queued")
    # still inside: nothing after its enter but renewals' new fences
    assert [e["event"] for e in lc.events_of(h1) if e["event"] != "fence"][-1] == "enter", \
        "drone 1 must still hold at the kills"
    daemons[2].signal(signal.SIGKILL)  # a requester's daemon dies while it waits
    h3.signal(signal.SIGKILL)  # another requester's worker dies while it waits
    t_kill = time.time()
    assert lc.wait_event(h2, "abort", 3)["reason"].startswith("daemon lost")
    assert h1.p.wait(15) == 0
    # no deadlock: fresh requests from the survivors are served, one after the other
    h3b = fleet.start("hold3b", lc.hold_args(path, 3, 0.2, timeout_s=20))
    h1b = fleet.start("hold1b", lc.hold_args(path, 1, 0.2, timeout_s=20))
    assert h3b.p.wait(25) == 0 and h1b.p.wait(25) == 0
    # the dead daemon comes back: after its recovery wait it votes and is served again
    daemons[2] = fleet.start("peer2b", ["peer", "--config", str(path), "--uav", "2"])
    lc.wait_mesh(cfg)
    h2b = fleet.start("hold2b", lc.hold_args(path, 2, 0.2, timeout_s=20))
    assert h2b.p.wait(25) == 0, lc.events_of(h2b)
    rep = lc.report([lc.stream_of(h1, 1), lc.stream_of(h2, 2), lc.stream_of(h3, 3, t_kill),
                     lc.stream_of(h3b, 3), lc.stream_of(h1b, 1), lc.stream_of(h2b, 2)],
                    label="requester SIGKILL")
    assert rep.entries == 4


class NoteSpy:
    """A zenoh session with drone 1's certificate that records drone 1's lease notes and can
    replay them later (a stale message from an old lease, as a resumed or delayed drone, or a
    holder of drone 1's key, would send it: the access control lets it through, the epochs
    must not)."""

    def __init__(self, cfg) -> None:
        from fleet.trust.zsec import Role
        from tests.trust_sessions import member

        self.notes: list[tuple[str, bytes, object]] = []
        self.s = member(cfg, Role.uav(1))
        # lease/1 (Released, Yielded) and held/1 (Held, for observers)
        self.sub = self.s.declare_subscriber(f"fleet/{cfg.fleet}/zone/*/*/1", self._on)

    def _on(self, sample) -> None:
        payload = sample.payload.to_bytes()
        self.notes.append((str(sample.key_expr), payload, decode(payload)))

    def last(self, kind: type):
        return next((n for n in reversed(self.notes) if isinstance(n[2], kind)), None)

    def replay(self, note) -> None:
        self.s.put(note[0], note[1])

    def close(self) -> None:
        self.sub.undeclare()
        self.s.close()


def test_holder_daemon_stopped_longer_than_lease(tmp_path, fleet, request):
    cfg, path, daemons = setup(tmp_path, fleet)
    spy = NoteSpy(cfg)
    request.addfinalizer(spy.close)
    h0 = fleet.start("hold1a", lc.hold_args(path, 1, 0.05))  # one short lease first: its notes
    assert h0.p.wait(20) == 0, lc.events_of(h0)
    old_release = wait_for(lambda: spy.last(Released), 5, "drone 1's first Released")
    h1 = fleet.start("hold1", lc.hold_args(path, 1, 30))
    ent = lc.wait_event(h1, "enter", 15)
    waiters = {u: fleet.start(f"hold{u}", lc.hold_args(path, u, 0.1, cycles=4, timeout_s=20))
               for u in (2, 3)}
    wait_for(lambda: queued(cfg, [2, 3], [2, 3]), 5, "2 and 3 queued")
    t_stop = time.time()
    daemons[1].signal(signal.SIGSTOP)
    try:
        abort = lc.wait_event(h1, "abort", L + 1)
        took = min((lc.wait_event(p, "enter", L + 5, after=t_stop) for p in waiters.values()),
                   key=lambda e: e["t"])
        # stay stopped for two leases in all (a fault's length, not a wait for a condition)
        time.sleep(max(0.0, t_stop + 2 * L - time.time()))
    finally:
        daemons[1].signal(signal.SIGCONT)
    t_cont = time.time()
    for u, p in waiters.items():
        assert p.p.wait(30) == 0, lc.events_of(p)
    lc.wait_mesh(cfg)
    # stale messages: drone 1's Released of its first lease and Held of the lost one, replayed
    before = lc.zone_stats(cfg)
    spy.replay(old_release)
    stale_held = spy.last(Held)
    spy.replay(stale_held)

    def counted():
        now = lc.zone_stats(cfg)
        key = "replay"  # the core's one replay check (older than drone 1's last note), before
        # the voter's own epoch check would see it
        return all(now.get(u, {}).get(key, 0) > before[u].get(key, 0) for u in cfg.roster) and now

    after = wait_for(counted, 5, "every drone counting the replayed Released as a replay")
    v = lc.views(cfg)
    assert v is not None
    h_after = fleet.start("hold2b", lc.hold_args(path, 2, 0.05, cycles=2, timeout_s=20))
    assert h_after.p.wait(20) == 0, lc.events_of(h_after)
    rep = lc.report([lc.stream_of(h0, 1), lc.stream_of(h1, 1), lc.stream_of(h_after, 2)]
                    + [lc.stream_of(p, u) for u, p in waiters.items()],
                    label="holder daemon SIGSTOP")
    print(f"worker aborted {abort['t'] - t_stop:.3f} s after SIGSTOP ({abort['reason']}); "
          f"{took['uav']} entered {took['t'] - t_stop:.3f} s after; resumed after "
          f"{t_cont - t_stop:.2f} s; stale Released epoch {old_release[2].epoch}, stale Held "
          f"epoch {stale_held[2].epoch}")
    print("counters before the replay:", before)
    print("counters after the replay: ", after)
    assert abort["t"] - t_stop < L, "the worker must fence itself before its lease can end"
    assert abort["t"] < took["t"]
    # the resumed daemon dropped its claim (it saw the lease run out, or its worker gone) ...
    assert (after[1].get("requester.lost", 0) + after[1].get("requester.abandoned", 0)) >= 1
    assert all(z.mine == "idle" for z in v[1].zones), v[1].zones
    # ... and no voter promises anything to its old request, even after the replays
    assert all(z.holder != 1 or z.epoch > ent["epoch"] for fv in v.values() for z in fv.zones)
    assert rep.entries == 2 + 8 + 2
