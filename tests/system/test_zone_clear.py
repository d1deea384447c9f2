"""Safety over liveness (DESIGN.md section 5, property 4): a drone lost while its last known
position is inside the zone keeps the zone closed, until the operator clears it."""

from __future__ import annotations

import json
import signal
import time

import pymap3d
import pytest

from fleet.wire import messages as m
from fleet.config import Zone
from fleet.peer.local import LocalClient
from tests.fleetfile import make
from tests.procs import run_fleet, snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system

ZONE = Zone(name="drop", lat_deg=22.3, lon_deg=39.1, width_m=4.0, length_m=4.0, margin_m=1.0)


def hold(path, uav: int, timeout_s: float):
    return run_fleet(["zone", "hold", "--config", str(path), "--uav", str(uav), "--seconds",
                      "0.2", "--timeout", str(timeout_s), "--json"], timeout_s=timeout_s + 20)


def events(r) -> list[str]:
    return [json.loads(line)["event"] for line in r.stdout.splitlines() if line.startswith("{")]


def test_lost_drone_inside_blocks_the_zone_until_cleared(tmp_path, fleet):
    cfg, path = make(tmp_path, 3, zone=[ZONE])
    procs = {u: fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
             for u in cfg.roster}
    wait_for(lambda: set(statuses(snapshot(path)).values()) == {"alive"}, 10, "fleet alive")
    # voters answer "recovering" for one lease after their start: a first hold by drone 2 enters
    # once they all grant (the positive event), and leaves the zone free again
    assert "enter" in events(hold(path, 2, 15.0)), "drone 2 could not hold the zone at all"

    with LocalClient(cfg.local_endpoint(1)) as worker:
        # dropping, its estimate 3.5 m east of the zone's centre: outside the zone and its 1 m
        # margin, where a GPS estimate can put a drone that is inside; dropping counts it in
        lat, lon, _ = pymap3d.enu2geodetic(3.5, 0.0, 0.0, ZONE.lat_deg, ZONE.lon_deg, 0.0)
        inside = m.WorkerReport(stamp_s=time.time(), state=m.MissionState.DROP,
                                lat_deg=float(lat), lon_deg=float(lon), alt_m=2.0)

        def occupied():
            worker.put_report(inside)
            z = json.loads(run_fleet(["zone", "status", "--config", str(path), "--json"]).stdout)
            return 1 in z["zones"]["drop"].get("occupied", [])

        wait_for(occupied, 15, "the voters to see drone 1 inside the zone")
        procs[1].signal(signal.SIGKILL)  # lost with its last known position inside
    wait_for(lambda: statuses(snapshot(path))[1] == "lost", 5, "drone 1 lost")

    blocked = hold(path, 2, timeout_s=2 * cfg.lease.duration_s)
    assert blocked.returncode == 3 and events(blocked) == ["request", "timeout"], blocked.stdout

    refused = run_fleet(["zone", "clear", "--config", str(path), "--uav", "2"])
    assert refused.returncode == 2 and "not lost" in refused.stderr  # drone 2 is alive

    cleared = run_fleet(["zone", "clear", "--config", str(path), "--uav", "1"])
    assert cleared.returncode == 0, cleared.stderr
    served = hold(path, 2, timeout_s=10)
    assert served.returncode == 0 and events(served) == ["request", "enter", "exit"], served.stdout
    # the "enter" line says how long the protocol took inside the daemon: the daemon got the
    # request after "request" was stamped and saw the lease held before "enter" was printed
    recs = {r["event"]: r for r in (json.loads(line) for line in served.stdout.splitlines()
                                     if line.startswith("{"))}
    took_ms = (recs["enter"]["t"] - recs["request"]["t"]) * 1000
    assert 0 < recs["enter"]["daemon_acquire_ms"] <= took_ms + 1.0, recs
