"""A reduced mission end to end with real processes: ``fleet sim mission`` with 3 drones and 3
discs on a small field in a 3 m/s wind with gusts (the simulator, three ``fleet peer`` and
three ``fleet worker`` processes).  Nobody tells the fleet when it is done: the drones search
their areas, sharing the work, and go home on their own.  From the simulator's truth: every
disc delivered, never more than one drone over the drop zone, airborne drones never closer than
a safe distance; every drone landed, every process exiting 0, the report and pictures written."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest

from tests.system.mission_files import files, kill_group, launch, logs_of

pytestmark = pytest.mark.system
SAFE_M = 0.6  # drones fly at their own altitudes, 0.8 m apart (fleet.mission.plan)


@pytest.mark.timeout(280)
def test_three_drones_deliver_every_disc_in_the_wind_and_land_on_their_own(tmp_path):
    fleet, field = files(tmp_path, half_width_m=8.0)  # 16 x 18 m: 12 lanes (18 x 18 m: 16)
    runs = tmp_path / "runs"
    t0 = time.monotonic()
    proc = launch(fleet, field, runs, "--discs", "3", "--seed", "5", "--time-limit-s", "200",
                  "--wind-m-s", "3", "--wind-gust-m-s", "1")
    try:
        out, _ = proc.communicate(timeout=250)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        proc.stdout.close()
        pytest.fail("fleet sim mission did not finish")
    text = out.decode(errors="replace")
    reports = list(runs.glob("mission-*/report.json"))
    assert len(reports) == 1, text
    report = json.loads(reports[0].read_text())
    brief = {k: v for k, v in report.items() if k not in ("logs", "drones")}
    why = f"{text}\n{json.dumps(brief, indent=1)}\n{logs_of(report)}"
    assert report["objects"] == 3 and report["delivered"] == 3, why
    assert report["found"] == 3 and report["picked"] == 3, why
    assert report["stopped_because"] == "all landed", why
    assert report["landed"] == [1, 2, 3], why
    assert report["max_in_drop_zone"] == 1, why
    assert report["min_separation_m"] is not None and report["min_separation_m"] > SAFE_M, why
    assert report["zone_overlaps"] == 0 and len(report["zone_intervals"]) >= 3, why
    assert report["exit_codes"] == {n: 0 for n in report["exit_codes"]}, why
    assert set(report["exit_codes"]) == {"sim", "recorder", "peer1", "peer2", "peer3",
                                         "camera1", "camera2", "camera3", "worker1",
                                         "worker2", "worker3"}, why
    assert proc.returncode == 0, why
    assert "operator" not in json.dumps(report["drones"]), why  # no go_home was sent
    for u, d in report["drones"].items():
        states = [s for _, s, _ in d["timeline"]]
        assert states[-1] == "done" and "go_home" in states, (u, d["timeline"], why)
        assert d["estimate_error"]["max_m"] is not None, why
    assert report["picks"]["held"] == 3 and report["picks"]["attempts"] >= 3, why
    for name in ("field", "picks"):
        assert Path(report["pictures"][name]).stat().st_size > 10_000, why
    assert "Traceback" not in logs_of(report, 100_000), why
    print(f"mission {report['mission_time_s']} s, wall {time.monotonic() - t0:.0f} s, picks "
          f"{report['picks']}")
