"""The callback-side slot of the compact state stream: verified, latest per drone, every bad
frame counted under the same names as the inbox path."""

import logging

from fleet.clock import FakeClock
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.peer.latest import LatestStates

KEY = bytes(range(32))
K = Keys("t")


def slots(clock: FakeClock) -> LatestStates:
    return LatestStates(K, [1, 2, 3], KEY, logging.getLogger("test"), 2, clock.wall,
                        clock.monotonic)


def test_latest_per_drone_wins_and_is_taken_once():
    c = FakeClock(t=5.0)
    ls = slots(c)
    e1, e3 = StateEncoder(1, KEY, c.wall()), StateEncoder(3, KEY, c.wall())
    for i in range(3):
        c.advance(0.1)
        ls.offer(K.uav(1, "state"), e1.encode(CompactState(1, i, 24.0 + i, 54.0, 10.0), c.wall()))
    ls.offer(K.uav(3, "state"), e3.encode(CompactState(3, 7), c.wall()))
    got = {s.uav: (s, t) for s, t in ls.take_nowait()}
    assert got[1][0].state == 2 and got[1][0].lat_deg == 26.0 and got[1][1] == c.monotonic()
    assert got[3][0] == CompactState(3, 7)
    assert ls.take_nowait() == [] and ls.received == 4 and not ls.counts()


def test_bad_frames_are_counted_and_never_displace_the_genuine_one():
    c = FakeClock(t=1.0)
    ls = slots(c)
    enc = StateEncoder(1, KEY, c.wall())
    good = enc.encode(CompactState(1, 4), c.wall())
    ls.offer(K.uav(1, "state"), good)
    ls.offer(K.uav(1, "state"), good)  # replayed
    forged = StateEncoder(1, b"\xee" * 32, c.wall() + 5).encode(CompactState(1, 9), c.wall() + 5)
    ls.offer(K.uav(1, "state"), forged)
    ls.offer(K.uav(1, "state"), b"\x00garbage")
    ls.offer(K.uav(9, "state"), good)  # not in the roster
    ls.offer(K.uav(2, "state"), good)  # a remote sample on this drone's own key
    c.advance(0.1)  # drone 1's next signed frame, on drone 3's key:
    ls.offer(K.uav(3, "state"), enc.encode(CompactState(1, 5), c.wall()))
    assert [s for s, _ in ls.take_nowait()] == [CompactState(1, 4)]
    assert ls.counts() == {"state/replay": 1, "state/bad_signature": 1, "state/not_mavlink": 1,
                           "state/unknown_uav": 1, "state/spoofed": 1, "state/id_mismatch": 1}
