"""The network lab on the peer daemons as they are (issue 2): each drone in its own namespace.

A 1 | 2 partition (nftables drops on the receiving side) makes the single drone see the other
two as lost and the pair see it as lost; healing brings everyone back.  20 % receive-side loss
on every drone keeps the fleet connected.  The views are read over each daemon's local Unix
socket, which is reachable from the root namespace (the fleet network is not).
"""

from __future__ import annotations

import os
import time

import pytest

from fleet.errors import LinkError
from fleet.peer.local import LocalClient
from tests.faults.fleets import lab_fleet
from tests.wait import wait_for

pytestmark = [pytest.mark.faults, pytest.mark.system]


def views(clients: dict[int, LocalClient]) -> dict[int, dict[int, str]] | None:
    """Every daemon's view, or None when one does not answer in time.  (While zenoh tears down
    the links of a partition a daemon's local interface can be silent for several seconds,
    although its owner thread is idle; see docs/faults.md.)"""
    out = {}
    for u, c in clients.items():
        try:
            v = c.wait_view(1.0)
        except LinkError:
            return None
        out[u] = {mv.uav: mv.status for mv in v.members}
    return out


def all_alive(clients):
    v = views(clients)
    return v is not None and all(set(s.values()) == {"alive"} for s in v.values()) and v


def test_partition_and_heal_views(tmp_path, fleet, netlab):
    lab = netlab(3)
    cfg, path = lab_fleet(tmp_path, lab)
    for u in cfg.roster:
        fleet.procs[f"peer{u}"] = lab.start(u, f"peer{u}", ["peer", "--config", str(path),
                                                            "--uav", str(u)], tmp_path)
    socks = [cfg.local_endpoint(u).split("/", 1)[1] for u in cfg.roster]
    wait_for(lambda: all(os.path.exists(s) for s in socks), 15, "daemons' local sockets")
    clients = {u: LocalClient(cfg.local_endpoint(u), declare_alive=False) for u in cfg.roster}
    try:
        wait_for(lambda: all_alive(clients), 15, "all alive in every namespace")
        lab.partition([1], [2, 3])
        t_cut = time.monotonic()

        seen: list = []

        def split():
            v = views(clients)
            seen.append((round(time.monotonic() - t_cut, 2), v))
            return v is not None and (v[1][2] == v[1][3] == "lost" and v[2][1] == v[3][1] == "lost"
                    and v[2][3] == v[3][2] == "alive") and v

        try:
            wait_for(split, 20, "1 | 2 partition seen from both sides")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; last views {seen[-3:]}") from None
        print(f"partition seen after {time.monotonic() - t_cut:.2f} s")
        assert lab.dropped(1) > 0 and lab.dropped(2) > 0
        lab.heal()
        t_heal = time.monotonic()
        wait_for(lambda: all_alive(clients), 15, "all alive again after healing")
        print(f"healed after {time.monotonic() - t_heal:.2f} s")

        lab.loss(20)
        t_loss = time.monotonic()
        while time.monotonic() - t_loss < 3.0:  # observe 3 s of loss: the fleet stays together
            v = views(clients)
            assert v is not None, "a daemon stopped answering under 20 % loss"
            assert all(s != "lost" for d in v.values() for s in d.values()), v
            time.sleep(0.2)
        assert sum(lab.dropped(u) for u in cfg.roster) > 0
        lab.heal()
    finally:
        for c in clients.values():
            c.close()
