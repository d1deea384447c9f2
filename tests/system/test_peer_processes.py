"""Real `fleet peer` processes: alive within 5 s, lost within 1 s of kill -9, stale or lost
within 3 s of kill -STOP and alive again after kill -CONT; clean exit on SIGTERM."""

from __future__ import annotations

import signal
import time

import pytest

from fleet.gcs.observer import Observer
from tests.fleetfile import make
from tests.procs import snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system


def test_alive_kill_stop_cont(tmp_path, fleet):
    cfg, path = make(tmp_path, 3)
    t0 = time.monotonic()
    procs = {u: fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
             for u in cfg.roster}
    first = wait_for(lambda: (s := snapshot(path)) and
                       set(statuses(s).values()) == {"alive"} and s, 10, "all alive")
    assert time.monotonic() - t0 < 5.0, fleet.dump_logs()
    assert [d["state"] for d in first["drones"]] == ["no_worker"] * 3
    assert all(d["lat_deg"] is None for d in first["drones"])

    with Observer(cfg) as obs:
        wait_for(lambda: all(d["status"] == "alive" for d in obs.snapshot()["drones"]), 5,
                   "observer sees all alive")
        procs[3].signal(signal.SIGKILL)
        t_kill = time.monotonic()
        wait_for(lambda: obs.snapshot()["drones"][2]["status"] == "lost", 1.0,
                   "drone 3 lost within 1 s of kill -9")
        lost_after = time.monotonic() - t_kill
        assert statuses(snapshot(path))[3] == "lost"  # a fresh ground station knows it too

        procs[2].signal(signal.SIGSTOP)
        t_stop = time.monotonic()
        wait_for(lambda: obs.snapshot()["drones"][1]["status"] in ("stale", "lost"), 3.0,
                   "drone 2 stale or lost within 3 s of kill -STOP")
        assert time.monotonic() - t_stop <= 3.0
        procs[2].signal(signal.SIGCONT)
        wait_for(lambda: obs.snapshot()["drones"][1]["status"] == "alive", 8,
                   "drone 2 alive again after kill -CONT")
    print(f"lost after kill -9: {lost_after:.3f} s")
    assert statuses(snapshot(path)) == {1: "alive", 2: "alive", 3: "lost"}
    assert procs[1].stop() == 0 and procs[2].stop() == 0
    assert "peer daemon down" in procs[1].log()


WORKER_STAND_IN = """
import sys, time
from fleet.peer.local import LocalClient
with LocalClient(sys.argv[1]) as c:
    c.wait_daemon(10)
    print("attached", flush=True)
    time.sleep(float(sys.argv[2]))
"""


def worker_alive(view) -> bool:
    return [mv.worker_alive for mv in view.members if mv.uav == view.uav] == [True]


def test_a_worker_stopped_past_its_local_lease_shows_as_a_new_attachment(tmp_path, fleet):
    """What a hung worker's sharing glue looks at (fleet.worker.sharing, "detached and back"):
    after kill -STOP past the local session's 1 s lease and kill -CONT, the daemon has counted
    a second attachment, later than the first, and says how long it was without a worker."""
    import subprocess
    import sys

    from fleet.peer.local import LocalClient

    cfg, path = make(tmp_path, 1)
    fleet.start("peer1", ["peer", "--config", str(path), "--uav", "1"])
    ep = cfg.local_endpoint(1)
    worker = subprocess.Popen([sys.executable, "-c", WORKER_STAND_IN, ep, "30"],
                              stdout=subprocess.PIPE, start_new_session=True)
    try:
        assert worker.stdout is not None and worker.stdout.readline().strip() == b"attached"
        with LocalClient(ep, declare_alive=False) as probe:
            probe.wait_daemon(10)
            first = wait_for(lambda: (v := probe.wait_view(2)).worker_attaches == 1 and v, 5,
                               "the first attachment")
            worker.send_signal(signal.SIGSTOP)
            wait_for(lambda: not worker_alive(probe.wait_view(2)), 5,
                       "the daemon to see the stopped worker gone")
            time.sleep(1.5)  # the gap the daemon must report (not a wait for anything)
            worker.send_signal(signal.SIGCONT)
            again = wait_for(lambda: worker_alive(v := probe.wait_view(2)) and v, 10,
                               "the worker attached again after kill -CONT", every_s=0.1)
        assert again.worker_attaches == 2, fleet.dump_logs()
        assert again.worker_attached_mono_s > first.worker_attached_mono_s
        assert 1.5 <= again.worker_detached_s < 15, again.worker_detached_s
    finally:
        worker.send_signal(signal.SIGCONT)
        worker.kill()
        worker.wait(5)
        if worker.stdout is not None:
            worker.stdout.close()
