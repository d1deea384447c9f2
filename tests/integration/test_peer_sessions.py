"""Several daemons in one process on loopback; the worker's local interface; nothing local
leaks onto the fleet network."""

from __future__ import annotations

from pathlib import Path

import threading
import time

import pytest

from fleet import config
from fleet.wire import messages as m
from fleet.keys import Keys
from fleet.peer.daemon import Daemon
from fleet.peer.local import LocalClient
from tests.conftest import wait_for
from fleet.trust.zsec import Role
from tests.fleetfile import OPERATOR, make
from tests.trust_sessions import member, stranger


@pytest.fixture
def fleet3(tmp_path, request):
    batch_from = getattr(request, "param", None)  # see test_daemons_see_each_other_alive
    cfg, _ = make(tmp_path, 3, **({} if batch_from is None else
                                  {"rates": config.Rates(batch_from=batch_from)}))
    daemons = [Daemon(cfg, u) for u in cfg.roster]
    threads = []
    for d in daemons:
        d.open()
        t = threading.Thread(target=d.run, daemon=True)
        t.start()
        threads.append(t)
    yield cfg, daemons
    for d in daemons:
        d.stop()
    for t in threads:
        t.join(5)
    for d in daemons:
        d.close()


def status(d: Daemon, uav: int) -> str:
    return d.view.status(uav, time.monotonic())


@pytest.mark.parametrize("fleet3", [None, 0], ids=["as_they_come", "queued"], indirect=True)
def test_daemons_see_each_other_alive(fleet3):
    cfg, ds = fleet3
    for d in ds:
        for other in cfg.roster:
            if other != d.uav:
                wait_for(lambda: status(d, other) == "alive", 5, f"{d.uav} to see {other}")
    assert ds[0].view.members[2].state.state == m.MissionState.NO_WORKER
    assert ds[0].view.members[2].state.lat_deg is None
    # the peers' telemetry, taken at the owner's tick
    wait_for(lambda: ds[0].view.members[3].telemetry is not None, 5, "1 to hear 3's telemetry")
    assert ds[0].view.members[3].telemetry.uav == 3


def test_a_queued_subscriber_holds_the_sender_back_instead_of_dropping(tmp_path):
    import zenoh

    from fleet.peer import zconf
    from fleet.peer.offers import drain, queued

    ep = f"unixsock-stream/{tmp_path}/fifo.sock"
    here = zenoh.open(zconf.local_config(ep, listen=True))
    there = zenoh.open(zconf.local_config(ep, listen=False))
    n = 3000  # far past the FIFO's 8 and the socket's buffers: the sender must be held back
    try:
        sub, mine = queued(here, "t/**", 8), queued(there, "t/**", 8)
        assert list(drain(None, 10)) == []  # before a daemon opened its subscriber
        time.sleep(1.0)  # the subscription reaches the other session
        sent = []

        def send():
            for i in range(n):
                there.put("t/a", b"%05d" % i + bytes(2000),
                          congestion_control=zenoh.CongestionControl.BLOCK)
            sent.append(time.monotonic())

        t = threading.Thread(target=send, daemon=True)
        t.start()
        time.sleep(1.0)
        assert not sent, "the sender was not held back by the full FIFO"
        assert len(list(drain(sub, 5))) == 5  # at most `limit` at a time
        got = 5
        deadline = time.monotonic() + 30
        while got < n and time.monotonic() < deadline:
            batch = list(drain(sub, 100))
            assert all(k == "t/a" and int(p[:5]) == got + i for i, (k, p) in enumerate(batch))
            got += len(batch)
            time.sleep(0.001) if not batch else None
        t.join(5)
        assert got == n and sent  # every sample, in order, none dropped
        assert list(drain(mine, 10)) == []  # a session's own samples are not taken
    finally:
        there.close()
        here.close()


def test_worker_reports_reach_the_fleet_and_local_keys_never_do(fleet3):
    cfg, ds = fleet3
    seen: list[str] = []
    # the secured fleet: a ground station's certificate, subscribed to everything (its own
    # access control would not even declare `**`: a session of no access control of its own)
    kd = Path(cfg.security.keys_dir)
    spy = stranger(cfg, kd / "ca.pem", kd / f"operator-{OPERATOR}.pem",
                   kd / f"operator-{OPERATOR}.key")
    spy_subs = [spy.declare_subscriber(ke, lambda s: seen.append(str(s.key_expr)))
                for ke in ("**", f"fleet/{cfg.fleet}/**")]
    keys = Keys(cfg.fleet)
    worker_tokens: list[str] = []
    spy_live = spy.liveliness().declare_subscriber(
        keys.alive_all(), lambda s: worker_tokens.append(f"{s.kind}:{s.key_expr}"), history=True)
    try:
        with LocalClient(cfg.local_endpoint(1)) as w:
            wait_for(lambda: ds[0].worker_alive, 5, "daemon 1 to see its worker")
            report = m.WorkerReport(stamp_s=time.time(), state=m.MissionState.SEARCH,
                                    lat_deg=24.5, lon_deg=54.4, alt_m=3.0, battery_pct=87.0)

            def reported():
                w.put_report(report)
                st = ds[1].view.members[1].state
                return st is not None and st.state == m.MissionState.SEARCH

            wait_for(reported, 5, "daemon 2 to see drone 1 searching")
            st = ds[1].view.members[1].state
            assert st.lat_deg == pytest.approx(24.5) and st.alt_m == pytest.approx(3.0)
            wait_for(lambda: ds[2].view.members[1].worker_token, 5, "worker token mirrored")
            view = w.wait_view(3)
            assert {mv.uav: mv.status for mv in view.members} == {1: "alive", 2: "alive",
                                                                  3: "alive"}
            w.put_event("detection", "red disc", {"e_m": 1.0})
            wait_for(lambda: any(k.endswith("/uav/1/event") for k in seen), 5, "event published")
        wait_for(lambda: not ds[0].worker_alive, 5, "daemon 1 to notice its worker left")
        wait_for(lambda: any(t.startswith("SampleKind.DELETE") and t.endswith("1/worker")
                             for t in worker_tokens), 5, "worker token withdrawn")
        wait_for(lambda: ds[1].view.members[1].state.state == m.MissionState.NO_WORKER, 5,
                 "drone 1 back to no worker")
        assert status(ds[1], 1) == "alive"  # the daemon keeps running without its worker
    finally:
        spy_live.undeclare()
        for s in spy_subs:
            s.undeclare()
        spy.close()
    assert seen, "the spy saw nothing at all: the test would prove nothing"
    assert not [k for k in seen if "local" in k.split("/")[:1]], seen
    assert all(k.startswith(f"fleet/{cfg.fleet}/") for k in seen)


def test_operator_command_reaches_only_the_addressed_worker(fleet3):
    cfg, ds = fleet3
    keys = Keys(cfg.fleet)
    gcs = member(cfg, Role.operator(OPERATOR))
    try:
        with LocalClient(cfg.local_endpoint(2)) as w2, LocalClient(cfg.local_endpoint(3)) as w3:
            wait_for(lambda: ds[1].worker_alive and ds[2].worker_alive, 5, "workers attached")

            def sent():
                gcs.put(keys.command("hold"), m.encode(m.Command(verb="hold", stamp_s=1, uav=2)))
                return w2.commands

            wait_for(sent, 5, "worker 2 to get the hold")
            assert w2.commands[0].verb == "hold"

            def resumed():  # a later command to drone 3 itself: once it is there, a wrongly
                gcs.put(keys.command("resume"),  # routed hold would have come before it
                        m.encode(m.Command(verb="resume", stamp_s=2, uav=3)))
                return w3.commands

            wait_for(resumed, 5, "worker 3 to get its own resume")
            assert [c.verb for c in w3.commands] == ["resume"] * len(w3.commands), w3.commands
    finally:
        gcs.close()


def test_the_daemon_counts_worker_attachments_so_a_restarted_worker_knows_it(fleet3):
    from fleet.worker.sharing import wait_restart

    cfg, ds = fleet3
    started = time.monotonic()
    with LocalClient(cfg.local_endpoint(1)) as w:
        assert wait_restart(w, started, 5.0) is False, "the first worker since the daemon started"
        view = w.wait_view(3)
        assert view.worker_attaches == 1 and view.worker_attached_mono_s >= started
        wait_for(lambda: ds[1].view.members[1].worker_token, 5, "worker token mirrored")
    wait_for(lambda: not ds[0].worker_alive, 5, "daemon 1 to notice its worker left")
    wait_for(lambda: not ds[1].view.members[1].worker_token, 5, "worker token withdrawn")
    assert [mv.worker_alive for mv in ds[1].fleet_view(time.monotonic()).members
            if mv.uav == 1] == [False]
    again = time.monotonic()
    with LocalClient(cfg.local_endpoint(1)) as w:
        assert wait_restart(w, again, 5.0) is True, "a worker restarted under the same daemon"
        assert w.wait_view(3).worker_attaches == 2
