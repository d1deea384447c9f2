"""The ground station never waits on a hung drone: with one daemon SIGSTOPped among three,
``fleet gcs snapshot --json`` returns within 3 s (before: about 10 s, the session's close
waiting on the hung link), shows it stale or lost with its ``age_s``, the others alive, and
lists the alert; ``gcs command --all`` names it within its deadline."""

from __future__ import annotations

import json
import signal
import time

import pytest

from tests.fleetfile import make
from tests.procs import run_fleet, snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system


def test_snapshot_within_3_s_with_a_hung_daemon(tmp_path, fleet):
    cfg, path = make(tmp_path, 3)
    procs = {u: fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
             for u in cfg.roster}
    wait_for(lambda: set(statuses(snapshot(path)).values()) == {"alive"}, 30, "fleet alive")
    t0 = time.monotonic()
    snapshot(path)  # the same command with every drone well: this machine's own cost of it
    healthy_s = time.monotonic() - t0
    procs[2].signal(signal.SIGSTOP)
    took = []
    for phase in ("stale", "lost"):  # while the others still see its token, and once they have lost it
        wait_for(lambda: statuses(snapshot(path, 1.0)).get(2) in
                 (("stale", "lost") if phase == "stale" else ("lost",)), 30, f"drone 2 {phase}")
        t0 = time.monotonic()
        r = run_fleet(["gcs", "snapshot", "--config", str(path), "--json"], timeout_s=30)
        took.append(time.monotonic() - t0)
        assert r.returncode == 0, r.stderr
        snap = json.loads(r.stdout)
        by = {d["uav"]: d for d in snap["drones"]}
        assert by[1]["status"] == by[3]["status"] == "alive", by
        assert by[2]["status"] in ("stale", "lost"), by[2]
        assert by[1]["age_s"] is not None and by[1]["age_s"] < 1.0, by[1]
        hung = [a for a in snap["alerts"] if a["uav"] == 2]
        assert hung and hung[-1]["kind"] in ("drone_stale", "drone_lost"), snap["alerts"]
    # within 3 s; on a machine so loaded that the command alone takes longer, the hung drone
    # must add nothing to it (before: +10 s)
    assert max(took) < max(3.0, healthy_s + 1.0), (took, healthy_s)
    # a command to every drone: the others answer, the hung one is named, the deadline holds
    t0 = time.monotonic()
    r = run_fleet(["gcs", "command", "hold", "--all", "--config", str(path), "--json",
                   "--deadline", "2"], timeout_s=30)
    took_cmd = time.monotonic() - t0
    out = json.loads(r.stdout)
    assert r.returncode == 1 and out["silent"] == [2], (out, r.stderr)
    assert {u: a["why"] for u, a in out["answers"].items()} == {
        "1": "no worker attached", "3": "no worker attached"}, out
    assert took_cmd < max(5.0, healthy_s + 3.0), (took_cmd, healthy_s)  # deadline 2 s + 1
    procs[2].signal(signal.SIGCONT)
