"""`fleet gcs watch` shows every roster drone live and leaves the fleet as it found it."""

from __future__ import annotations

import pytest

from tests.fleetfile import make
from tests.procs import run_fleet, snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system


def test_watch_shows_the_fleet_and_disturbs_nothing(tmp_path, fleet):
    cfg, path = make(tmp_path, 3)
    for u in cfg.roster[:2]:  # drone 3 never starts: it must show as unknown
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    wait_for(lambda: statuses(snapshot(path)) == {1: "alive", 2: "alive", 3: "unknown"}, 10,
               "two drones alive")
    r = run_fleet(["gcs", "watch", "--config", str(path), "--seconds", "2"], timeout_s=30)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert f"fleet {cfg.fleet}" in out
    assert out.count("alive") >= 2 and "unknown" in out
    assert "zone drop" in out  # the daemons' zone view reached the table
    snap = snapshot(path)
    assert statuses(snap) == {1: "alive", 2: "alive", 3: "unknown"}
    for d in snap["drones"][:2]:
        assert d["bad_input"] == {}, d  # the ground station sent nothing they had to drop


def test_bad_fleet_file_fails_with_the_field_path(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('fleet = "x"\n[[uav]]\nid = "one"\n')
    r = run_fleet(["gcs", "snapshot", "--config", str(bad), "--json"])
    assert r.returncode == 2
    assert "bad config at `$.uav[0].id`: Expected `int`, got `str`" in r.stderr
    r = run_fleet(["peer", "--config", str(tmp_path / "none.toml"), "--uav", "1"])
    assert r.returncode == 2 and "cannot read fleet file" in r.stderr
