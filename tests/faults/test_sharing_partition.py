"""Work sharing across a real 1 | 2 partition: three `fleet peer` daemons, each in its own
network namespace (nftables drops on the receiving side), and each drone's sharing glue
(:class:`fleet.worker.sharing.WorkSharing`) in this process on its daemon's local socket.

While cut off, the single drone takes none of the pair's lanes (it sees a minority) and the
pair shares out its lanes; once healed, the single drone finds itself in the pair's
``Progress.lost`` and rejoins, and every lane ends with exactly one owner.
"""

from __future__ import annotations

import time

import pytest

from fleet.mission import fsm
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan, mission_config
from fleet.peer.local import LocalClient
from fleet.worker.sharing import WorkSharing
from tests.faults.fleets import lab_daemons
from tests.sharing_check import owners
from tests.wait import wait_for

pytestmark = [pytest.mark.faults, pytest.mark.system]

PLAN = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)],
                                 rectangle(15, 2.5, 4, 4)), 3)
SEARCH = fsm.MissionState(mode="search")


def test_a_drone_partitioned_off_rejoins_and_every_lane_keeps_one_owner(tmp_path, fleet, netlab):
    lab, cfg, _path = lab_daemons(tmp_path, fleet, netlab)
    clients = {u: LocalClient(cfg.local_endpoint(u)) for u in cfg.roster}
    try:
        for c in clients.values():
            c.wait_daemon(10)
        t0 = time.monotonic()
        ws = {u: WorkSharing(u, PLAN, cfg.roster, clients[u], mission_config(PLAN, i + 1),
                             epoch=5, started_mono_s=t0)
              for i, u in enumerate(cfg.roster)}

        def pump() -> None:
            now = time.monotonic()
            for w in ws.values():
                w.inputs(SEARCH, (15.0, 12.0, 3.0), now)

        def step(cond):
            pump()
            return cond()

        wait_for(lambda: step(lambda: all(ws[u].core.views[o].seq for u in cfg.roster
                                            for o in cfg.roster if o != u)), 15,
                   "every worker to hear every other", every_s=0.2)
        lanes3 = {ln.id for ln in PLAN.uavs[2].lanes}
        mine3 = set(ws[3].core.own)
        lab.partition([3], [1, 2])
        wait_for(lambda: step(lambda: lanes3 <= set(ws[1].core.own) | set(ws[2].core.own)),
                   25, "the pair to share out drone 3's lanes", every_s=0.2)
        cut_off = set(ws[3].core.own)
        assert cut_off <= mine3, f"the cut-off drone adopted the pair's lanes: {cut_off}"
        lab.heal()

        def settled() -> bool:
            own = owners(ws)
            return (ws[3].counts["rejoins"] >= 1 and all(len(v) == 1 for v in own.values())
                    and set(own) == {ln.id for u in PLAN.uavs for ln in u.lanes})

        wait_for(lambda: step(settled), 40, "drone 3 to rejoin and one owner per lane",
                   every_s=0.2)
        assert ws[1].counts["rejoins"] == ws[2].counts["rejoins"] == 0, "the pair did not rejoin"
        print(f"partition: drone 3 kept {sorted(cut_off)}, rejoined "
              f"{ws[3].counts['rejoins']} time(s); lanes now {owners(ws)}")
    finally:
        for c in clients.values():
            c.close()
