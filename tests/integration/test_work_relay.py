"""Three daemons with the work relay on loopback, a LocalClient per drone: sharing messages go
from worker to worker through the daemons, a claim is answered across them, and the workers'
sharing glue shares out the lanes of a drone whose daemon dies."""

from __future__ import annotations

from pathlib import Path

import threading
import time

import pytest

from fleet import config
from fleet.keys import Keys
from fleet.mission import fsm
from fleet.wire import work as sm
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan, mission_config
from fleet.mission.claims import Send, SharingCore, Work
from fleet.peer.daemon import Daemon
from fleet.peer.local import LocalClient
from fleet.peer.work import WorkRelay
from fleet.worker.sharing import WorkSharing
from tests.conftest import wait_for
from fleet.trust.zsec import Role
from tests.fleetfile import make
from tests.trust_sessions import member, stranger

LANES_OF = {1: (0, 1, 2, 3), 2: (), 3: (4,)}
ENDS = {i: ((0.0, 2.0 * i), (20.0, 2.0 * i)) for i in range(5)}


QUEUED = pytest.mark.parametrize("relayed", [None, 0], ids=["as_they_come", "queued"],
                                 indirect=True)


@pytest.fixture
def relayed(tmp_path, request):
    # rates.batch_from 0 (QUEUED): the daemons take the peers' samples from zenoh's FIFO at
    # their tick, as a daemon of a big fleet does
    batch_from = getattr(request, "param", None)
    cfg, _ = make(tmp_path, 3, **({} if batch_from is None else
                                  {"rates": config.Rates(batch_from=batch_from)}))
    daemons = [Daemon(cfg, u, services=[WorkRelay(u, cfg.fleet)]) for u in cfg.roster]
    threads = []
    clients: dict[int, LocalClient] = {}
    gone: set[int] = set()

    def kill(u: int) -> None:
        """Drone ``u`` goes down: its worker's session and its daemon close."""
        gone.add(u)
        clients[u].close()
        d = daemons[cfg.roster.index(u)]
        d.stop()
        threads[cfg.roster.index(u)].join(5)
        d.close()

    try:
        for d in daemons:
            d.open()
            t = threading.Thread(target=d.run, daemon=True)
            t.start()
            threads.append(t)
        for u in cfg.roster:
            clients[u] = LocalClient(cfg.local_endpoint(u))
        for d in daemons:
            wait_for(lambda: all(d.view.status(o, time.monotonic()) == "alive"
                                 for o in cfg.roster if o != d.uav), 10, f"{d.uav} to see all")
        for u, c in clients.items():
            c.wait_daemon(5)
        yield cfg, daemons, clients, kill
    finally:
        live = [d for d in daemons if d.uav not in gone]
        for u, c in clients.items():
            if u not in gone:
                c.close()
        for d in live:
            d.stop()
        for t in threads:
            t.join(5)
        for d in live:
            d.close()


def test_progress_reaches_every_other_worker_and_nobody_else(relayed):
    cfg, ds, cs, _kill = relayed
    got: dict[int, list[sm.Message]] = {1: [], 2: [], 3: []}
    msg = sm.Progress(1, 0, 2, 9, (0, 1))

    def arrived():
        cs[1].put_work(msg)  # at least once: the core re-sends its Progress, so does this
        for u, c in cs.items():
            got[u] += c.work_nowait()
        return got[2] and got[3]

    wait_for(arrived, 10, "workers 2 and 3 to get drone 1's Progress", every_s=0.1)
    assert set(got[2]) == {msg} and set(got[3]) == {msg}
    assert not got[1] and not cs[1].work_nowait()  # a daemon never echoes its own
    assert ds[0].services[0].status()["work.out"] >= 1
    assert not any(d.bad_input() for d in ds)


def test_a_worker_speaking_for_another_drone_is_not_relayed(relayed):
    cfg, ds, cs, _kill = relayed
    cs[2].put_work(sm.Progress(3, 0, 0, 1, ()))
    wait_for(lambda: ds[1].bad_input().get("local/wrong_sender"), 5, "the drop to be counted")
    cs[2].put_work(sm.Progress(2, 0, 0, 1, ()))  # sent after the bad one on the same path
    msgs = wait_for(lambda: cs[1].work_nowait(), 5, "the good one at worker 1", every_s=0.05)
    assert msgs == [sm.Progress(2, 0, 0, 1, ())]  # the bad one never left drone 2
    assert ds[0].bad_input() == {} and ds[2].bad_input() == {}


@QUEUED
def test_a_remote_impostor_on_a_drones_key_is_counted_there(relayed):
    cfg, ds, cs, _kill = relayed
    # on the secured fleet only a holder of drone 1's certificate may put on drone 1's key (the
    # access control stops anyone else first): a second session with it is the impostor the
    # daemon's own check catches; junk on drone 2's key comes from drone 2's certificate
    keys_dir = Path(cfg.security.keys_dir)
    spy = member(cfg, Role.uav(1))
    spy2 = stranger(cfg, keys_dir / "ca.pem", keys_dir / "uav-2.pem", keys_dir / "uav-2.key")
    try:
        def counted():
            spy.put(Keys(cfg.fleet).uav(1, "work"), sm.encode(sm.Progress(1, 0, 0, 1, ())))
            spy2.put(Keys(cfg.fleet).uav(2, "work"), b"\xc1garbage")
            return ds[0].bad_input().get("work/spoofed") and ds[0].bad_input().get(
                "work/bad_payload")

        wait_for(counted, 10, "daemon 1 to count the impostor and the garbage", every_s=0.1)
    finally:
        spy.close()
        spy2.close()
    assert not cs[1].work_nowait()  # neither reached drone 1's worker


def test_an_idle_drone_claims_lanes_and_the_victim_answers_across_daemons(relayed):
    cfg, ds, cs, _kill = relayed
    cores = {u: SharingCore(u, LANES_OF, ENDS) for u in cfg.roster}
    works: dict[int, list[Work]] = {u: [] for u in cfg.roster}

    def run(u, effects):
        for e in effects:
            if isinstance(e, Send):
                cs[u].put_work(e.msg)
            elif isinstance(e, Work):
                works[u].append(e)

    def pump():
        now = time.monotonic()
        for u, core in cores.items():
            for msg in cs[u].work_nowait():
                run(u, core.receive(msg, now))
            run(u, core.report((0.0, 0.0), False, now))
        return cores[2].own

    wait_for(pump, 15, "drone 2 to be granted lanes by drone 1", every_s=0.1)
    granted = set(cores[2].own)
    assert granted and granted <= {1, 2, 3}  # never drone 1's current lane
    assert not granted & set(cores[1].own), "a lane with two owners"
    assert cores[1].stats["granted"] == 1 and works[1] and works[2]
    wait_for(lambda: (pump(), cores[3].views[1].lanes == tuple(cores[1].own))[1], 5,
             "drone 3 to see drone 1's shorter list")
    assert not any(d.bad_input() for d in ds)


@QUEUED
def test_a_dead_drones_lanes_are_shared_out_by_the_others_workers(relayed):
    cfg, ds, cs, kill = relayed
    plan = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)],
                                     rectangle(15, 2.5, 4, 4)), 3)
    ws = {u: WorkSharing(u, plan, cfg.roster, cs[u], mission_config(plan, i + 1), epoch=5)
          for i, u in enumerate(cfg.roster)}
    search = fsm.MissionState(mode="search")
    works: dict[int, object] = {}

    def pump(us):
        now = time.monotonic()
        for u in us:
            w = ws[u].inputs(search, (15.0, 12.0, 3.0), now)[0]
            works[u] = w or works.get(u)

    wait_for(lambda: (pump(cfg.roster), ws[1].core.views[3].seq and ws[2].core.views[3].seq)[1],
             10, "drones 1 and 2 to hear drone 3", every_s=0.1)
    kill(3)
    lanes3 = {ln.id for ln in plan.uavs[2].lanes}

    def shared_out():
        pump([1, 2])
        got = {u: {ln.id for ln in works[u].lanes} & lanes3 if works.get(u) else set()
               for u in (1, 2)}
        return got if got[1] and got[2] else None

    got = wait_for(shared_out, 10, "drones 1 and 2 to adopt drone 3's lanes", every_s=0.1)
    assert got[1] | got[2] == lanes3 and not got[1] & got[2]
    assert ws[1].statistics()["lost"] == [3] and ws[2].statistics()["lost"] == [3]
    assert not any(d.bad_input() for d in ds[:2])
