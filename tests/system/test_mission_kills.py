"""Faults in the full stack, in one ``fleet sim mission`` run with real processes (3 drones, 2
discs, small field, wind on, ``--survive-losses``):

* early in the search, one drone's daemon is SIGKILLed: the fleet marks it lost, its worker
  holds, then (its daemon gone for 20 s) flies home and lands; the others adopt its lanes;
* the first drone to hold the drop zone has its worker SIGKILLed inside: the fleet marks it
  (no worker), PX4's offboard-loss failsafe lands it there, and no other drone enters the zone
  while it may be in it: the zone stays closed until the operator (this test, once the
  simulator's truth shows it on the ground) clears it; the last drone finishes its own area and
  both lost drones', and delivers the disc that is not stuck on the dead drone.

The simulator's truth says: never more than one drone over the zone, no entry between the kill
and the clear, every free disc delivered, every drone on the ground at the end.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from tests.procs import run_fleet
from tests.system.mission_files import files, kill_group, launch, logs_of, read_json, run_dir
from tests.wait import wait_for

pytestmark = pytest.mark.system


def _wait(cond, timeout_s: float, what: str, proc):
    """:func:`tests.wait.wait_for`, failing at once when the launcher has ended."""

    def check():
        if proc.poll() is not None:
            raise AssertionError(f"the launcher ended while waiting for {what}")
        return cond()

    return wait_for(check, timeout_s, what, every_s=0.1)


@pytest.mark.timeout(450)
def test_a_killed_daemon_and_a_worker_killed_in_the_zone_are_survived(tmp_path):
    fleet, field = files(tmp_path, half_width_m=5.5, north_m=5.0)  # 11 x 14 m: one survivor flies it all
    runs = tmp_path / "runs"
    proc = launch(fleet, field, runs, "--discs", "2", "--seed", "5", "--time-limit-s", "330",
                  "--survive-losses")
    killed: dict[str, float] = {}
    try:
        run = _wait(lambda: run_dir(runs), 30, "the run folder", proc)
        live = lambda: read_json(run / "live.json") or {"drones": {}}  # noqa: E731
        pids = lambda: read_json(run / "pids.json") or {}  # noqa: E731
        truth = lambda: read_json(run / "truth.json") or {}  # noqa: E731
        searching = _wait(lambda: [u for u, d in live()["drones"].items()
                                   if d["state"] == "search"], 90, "a drone searching", proc)
        lost_daemon = int(searching[0])
        os.kill(pids()[f"peer{lost_daemon}"], signal.SIGKILL)
        killed[f"peer{lost_daemon}"] = time.time()
        dropping = _wait(lambda: [u for u, d in live()["drones"].items()
                                  if d["state"] == "drop" and int(u) != lost_daemon],
                         200, "a drone in the drop zone", proc)
        in_zone = int(dropping[0])
        os.kill(pids()[f"worker{in_zone}"], signal.SIGKILL)
        killed[f"worker{in_zone}"] = time.time()
        _wait(lambda: not live()["drones"][str(in_zone)]["worker_alive"], 10,
              "the fleet to mark the dead worker", proc)
        _wait(lambda: live()["drones"][str(lost_daemon)]["status"] == "lost", 10,
              "the fleet to mark the lost daemon", proc)
        _wait(lambda: truth().get("poses", {}).get(str(in_zone), [0, 0, 9])[2] < 0.1, 40,
              "the drone without a worker to land (PX4's failsafe)", proc)
        time.sleep(5.0)  # observe the closed zone a while: nobody may enter (checked below)
        # the operator's override, on the run's own secured fleet file (fresh keys per run)
        cleared = run_fleet(["zone", "clear", "--config", str(run / "fleet.toml"), "--uav",
                             str(in_zone),
                             "--force", "--operator", "test"])
        assert cleared.returncode == 0, cleared.stderr
        killed["clear"] = time.time()
        out, _ = proc.communicate(timeout=360)
    except BaseException:
        kill_group(proc)
        raise
    finally:
        if proc.stdout is not None:
            proc.stdout.close()
    report = json.loads((run / "report.json").read_text())
    brief = {k: v for k, v in report.items() if k not in ("logs", "drones")}
    why = f"{out.decode(errors='replace')}\n{json.dumps(brief, indent=1)}\n{logs_of(report)}"
    t = read_json(run / "truth.json")
    survivor = ({1, 2, 3} - {in_zone, lost_daemon}).pop()
    assert report["stopped_because"] == "all landed", why
    assert set(report["lost"]) == {f"peer{lost_daemon}", f"worker{in_zone}"}, why
    assert report["max_in_drop_zone"] <= 1, why  # never two (entries below: none while closed)
    entries = [(u, a) for u, a, _b in t["zone_intervals"] if u != in_zone
               and killed[f"worker{in_zone}"] < a < killed["clear"]]
    assert not entries, f"entered while the dead drone may be inside: {entries}\n{why}"
    stuck = [d for d in t["discs"] if d["held_by"] == in_zone]
    assert all(d["delivered"] for d in t["discs"] if d not in stuck), why
    assert report["delivered"] == report["objects"] - len(stuck) >= 1, why
    assert all(p[2] < 0.1 for p in t["poses"].values()), why
    assert survivor in report["landed"], why
    log = {n: Path(p).read_text(errors="replace") for n, p in report["logs"].items()}
    assert f"drone {lost_daemon} " in log[f"worker{survivor}"], why
    assert f"drone {in_zone} " in log[f"worker{survivor}"], why
    assert "going home" in log[f"worker{lost_daemon}"], why
    print(f"mission {report['wall_s']} s, survivor uav {survivor}, lanes adopted: "
          + "; ".join(line.split(": ", 2)[-1] for line in log[f"worker{survivor}"].splitlines()
                      if "adopted" in line))
