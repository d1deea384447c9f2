"""The mission's launcher stops everything it started, however it is stopped: ``fleet sim
mission`` is sent SIGTERM (what ``timeout`` and service managers send) or SIGKILL (nothing it
can catch) once its seven processes are up; within a few seconds none of them is left (its
children die with it through PR_SET_PDEATHSIG).  SIGINT and SIGHUP take SIGTERM's path
(tests/unit/test_mission_report.py checks the handler)."""

from __future__ import annotations

import signal
import subprocess

import pytest

from tests.system.mission_files import (files, kill_group, launch, processes_mentioning, read_json,
                                        run_dir)
from tests.wait import wait_for

pytestmark = pytest.mark.system
NAMES = {"launcher", "sim", "recorder", "peer1", "peer2", "peer3", "camera1", "camera2", "camera3",
         "worker1", "worker2", "worker3"}


def _started(runs, proc, timeout_s: float = 90.0) -> dict:
    """pids.json with every child, once the workers have taken off."""
    def up():
        assert proc.poll() is None, proc.stdout.read().decode(errors="replace")
        run = run_dir(runs)
        pids = read_json(run / "pids.json") if run else None
        live = read_json(run / "live.json") if run else None
        if pids and set(pids) == NAMES and live and all(
                d["worker_alive"] for d in live["drones"].values()):
            return pids
        return None
    return wait_for(up, timeout_s, "the mission's processes up and its workers alive", 0.2)


def _gone_within(tmp_path, timeout_s: float) -> list:
    """What is still running after ``timeout_s`` (empty once everything has gone)."""
    try:
        wait_for(lambda: not processes_mentioning(str(tmp_path)), timeout_s,
                 "every process gone", 0.1)
    except AssertionError:
        pass
    return processes_mentioning(str(tmp_path))


@pytest.mark.timeout(150)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_a_stopped_launcher_leaves_no_process_running(tmp_path, sig):
    fleet, field = files(tmp_path)
    runs = tmp_path / "runs"
    proc = launch(fleet, field, runs, "--discs", "2", "--time-limit-s", "120")
    try:
        _started(runs, proc)
        proc.send_signal(sig)  # the launcher only, not its process group
        if sig != signal.SIGKILL:
            out, _ = proc.communicate(timeout=60)
            assert proc.returncode == 128 + sig, out.decode(errors="replace")
            report = read_json(run_dir(runs) / "report.json")
            assert report is not None and report["stopped_because"] == f"signal {sig.name}"
            assert set(report["exit_codes"]) == NAMES - {"launcher"}
        else:
            proc.wait(10)
        left = _gone_within(tmp_path, 10.0)
        assert not left, f"still running after {sig.name} of the launcher: {left}"
    finally:
        kill_group(proc)
        for p in processes_mentioning(str(tmp_path)):
            subprocess.run(["kill", "-9", str(p[0])], check=False)
        if proc.stdout is not None:
            proc.stdout.close()
