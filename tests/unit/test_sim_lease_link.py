"""The fast simulator's lease (the real lease core on a delayed bus) and its daemon link."""

from __future__ import annotations

import random

from fleet.fastsim.lease_net import CoreLease, zone_inside
from fleet.fastsim.simworker import Fleet, SimLink
from fleet.worker.sharing import LOST_CONFIRM_S


def wait_granted(lease: CoreLease, uav: int, t: float, until: float) -> float:
    while t < until:
        if lease.status(uav, t).state == "granted":
            return t
        t += 0.05
    raise AssertionError(f"uav {uav} not granted by {until} s")


def test_the_real_core_grants_first_come_first_served_one_at_a_time():
    inside = {1: False, 2: False, 3: False}
    lease = CoreLease([1, 2, 3], random.Random(1), lambda u: inside[u])
    t = 5.0  # past the voters' recovery after a start
    lease.request(2, t)
    lease.request(1, t + 0.3)
    t2 = wait_granted(lease, 2, t, t + 3.0)
    assert lease.status(1, t2).state != "granted" and lease.holder == 2
    inside[2] = True
    for k in range(200):  # 10 s in the zone: the daemon renews on its own
        now = t2 + 0.05 * k
        assert lease.status(2, now).state == "granted", f"uav 2 lost the lease at {now:.2f} s"
        assert lease.status(1, now).state != "granted", f"two holders at {now:.2f} s"
    inside[2] = False
    out = t2 + 10.0
    lease.release(2, out)
    t1 = wait_granted(lease, 1, out, out + 3.0)
    assert lease.status(2, t1).state == "none" and lease.grants == 2


def test_a_drone_lost_inside_the_zone_blocks_it_until_the_operator_clears_it():
    inside = {1: False, 2: False, 3: False}
    lease = CoreLease([1, 2, 3], random.Random(2), lambda u: inside[u], operator_clear_s=20.0)
    t = wait_granted(lease, 3, (lease.request(3, 5.0) or 5.0), 8.0)
    inside[3] = True
    lease.advance(t + 1.0)
    lease.lose(3)  # powered off inside: its last known position is in the zone
    lease.request(1, t + 1.0)
    for k in range(int(15.0 / 0.05)):
        assert lease.status(1, t + 1.0 + 0.05 * k).state != "granted", "granted past a drone inside"
    wait_granted(lease, 1, t + 16.0, t + 26.0)  # cleared 20 s after the loss


def test_zone_inside_uses_the_daemon_margin_and_needs_the_drone_airborne():
    inside = zone_inside((0.0, 0.0, 4.0, 4.0), margin_m=1.0)
    assert inside((4.9, 2.0, 3.0)) and not inside((5.1, 2.0, 3.0)) and not inside((2.0, 2.0, 0.0))


def test_the_daemon_link_reports_a_powered_off_drone_as_a_daemon_sees_it():
    fleet = Fleet([1, 2, 3])
    link = SimLink(1, fleet)
    fleet.lost_at_s[2] = 10.0
    seen = {}
    for k in range(0, 100):
        fleet.now = 9.0 + 0.05 * k
        mv = {m.uav: m for m in link.latest_view().members}[2]
        seen.setdefault((mv.status, mv.worker_alive), fleet.now)
    assert seen[("alive", True)] == 9.0
    assert 11.0 <= seen[("stale", True)] < 11.55, "state stale after 1 s"
    assert 12.0 <= seen[("lost", False)] < 12.55, "token gone after the 2 s transport lease"
    assert LOST_CONFIRM_S > 0  # then the worker's own rule counts it lost
    link3 = SimLink(3, fleet)
    link.put_work("hello")
    fleet.now += fleet.timing.bus_delay_s
    assert link3.work_nowait() == ["hello"] and link3.work_nowait() == []
    assert not [x for x in fleet.bus if x[1] == 2], "nothing is sent to a powered-off drone"
