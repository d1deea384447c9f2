"""Three daemons with the zone service in this process on loopback: the lease's events are
handled in zenoh's callbacks under the service's lock (fleet/peer/zone.py), so these
check what that shape must keep: an acquisition and a release through the local interface,
bad worker input counted in the daemon's ``bad_input`` (not lost in a callback thread), and a
bug raised in a callback stopping the daemon instead of vanishing with the thread."""

from __future__ import annotations

import threading
import time

import pytest

from fleet import config
from fleet.wire import messages as m
from fleet.peer.zone import ZoneService
from fleet.keys import LocalKeys
from fleet.peer.daemon import Daemon
from fleet.peer.local import LocalClient
from tests.conftest import wait_for
from tests.fleetfile import make

LEASE = config.Lease(duration_s=1.5, enter_margin_s=0.6, renew_before_s=0.8)


@pytest.fixture
def zoned(tmp_path, request):
    # param 0: rates.batch_from 0, the daemons take the peers' samples from zenoh's FIFO at
    # their tick, as a daemon of a big fleet does
    batch_from = getattr(request, "param", None)
    cfg, _ = make(tmp_path, 3, lease=LEASE, **({} if batch_from is None else
                                               {"rates": config.Rates(batch_from=batch_from)}))
    daemons = [Daemon(cfg, u, services=[ZoneService(cfg, u)]) for u in cfg.roster]
    errors: dict[int, BaseException] = {}
    threads = []

    def run(d: Daemon) -> None:
        try:
            d.run()
        except BaseException as exc:  # noqa: BLE001 (the test looks at it)
            errors[d.uav] = exc

    try:
        for d in daemons:
            d.open()
            t = threading.Thread(target=run, args=(d,), daemon=True)
            t.start()
            threads.append(t)
        for d in daemons:
            wait_for(lambda: all(d.view.status(o, time.monotonic()) == "alive"
                                 for o in cfg.roster if o != d.uav), 10, f"{d.uav} to see all")
        voters = [v for d in daemons for svc in d.services if isinstance(svc, ZoneService)
                  for v in svc.core.voters.values()]
        assert voters
        # voters answer "recovering" for a lease after their start: wait until every one is past it
        wait_for(lambda: all(time.monotonic() >= v.ready_mono_s for v in voters), 10,
                 "every voter past its recovery")
        yield cfg, daemons, threads, errors
    finally:
        for d, t in zip(daemons, threads):
            d.stop()
            t.join(5)
        for d in daemons:
            d.close()


def _wait_update(c: LocalClient, zone: str, pred, timeout_s: float, what: str):
    """The first lease update for which ``pred`` holds (each poll blocks up to 0.2 s for more)."""
    return wait_for(lambda: next((u for _t, u in c.wait_lease_updates(zone, 0.2) if pred(u)),
                                 None), timeout_s, what, every_s=0.0)


@pytest.mark.parametrize("zoned", [None, 0], ids=["as_they_come", "queued"], indirect=True)
def test_a_worker_acquires_and_releases_through_its_daemon(zoned):
    cfg, daemons, _threads, errors = zoned
    zone = cfg.zone[0].name
    with LocalClient(cfg.local_endpoint(2)) as c:
        c.wait_daemon(5)
        for _cycle in range(3):
            c.request_lease(zone)
            upd = _wait_update(c, zone, lambda u: u.holding, 5, "the lease to be held")
            assert upd.event == "entered" and upd.acquire_s is not None and upd.acquire_s < 1.0
            # drone 1's voter hears of the holder by the lease's own messages, a moment later
            wait_for(lambda: daemons[0].fleet_view(time.monotonic()).zones[0].holder == 2, 5,
                     "drone 1's view to name drone 2 the holder")
            c.release_lease(zone)
            _wait_update(c, zone, lambda u: u.phase == "idle", 5, "the release to be confirmed")
            wait_for(lambda: daemons[0].fleet_view(time.monotonic()).zones[0].holder is None, 5,
                     "drone 1's voter to free the zone")
    assert not errors and not any(d.bad_input() for d in daemons)


def test_bad_worker_requests_are_counted_by_the_daemon_and_harm_nothing(zoned):
    cfg, daemons, _threads, errors = zoned
    zone = cfg.zone[0].name
    with LocalClient(cfg.local_endpoint(1)) as c:
        c.wait_daemon(5)
        c.session.put(LocalKeys.zone(zone, "request"), b"\x00not msgpack")
        c.session.put(LocalKeys.zone("nowhere", "request"),
                      m.encode(m.LeaseRequest(action="request", stamp_s=time.time())))
        wait_for(lambda: sum(daemons[0].bad_input().values()) >= 2, 5, "both drops counted")
        bad = daemons[0].bad_input()
        assert bad.get("local/bad_lease_request") == 1 and sum(bad.values()) == 2, bad
        c.request_lease(zone)  # and the daemon still serves a good one
        _wait_update(c, zone, lambda u: u.holding, 5, "the lease to be held")
        c.release_lease(zone)
    assert not errors


def test_a_bug_in_a_zone_callback_stops_the_daemon(zoned):
    cfg, daemons, threads, errors = zoned
    svc = daemons[2].services[0]
    assert isinstance(svc, ZoneService) and svc.core is not None

    def broken(*_a, **_k):
        raise RuntimeError("voter bug")

    svc.core.handle = broken  # the next ask drone 3's voter gets raises on zenoh's thread
    with LocalClient(cfg.local_endpoint(1)) as c:
        c.wait_daemon(5)
        c.request_lease(cfg.zone[0].name)
        threads[2].join(5)
    assert not threads[2].is_alive(), "drone 3's owner loop should have stopped"
    assert isinstance(errors.get(3), RuntimeError) and "voter bug" in str(errors[3])
    assert 1 not in errors and 2 not in errors
