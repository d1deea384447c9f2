"""The live map in headless Chromium while a short simulated mission flies (real processes).

Everything runs in a network namespace of the test's own whose only interface is loopback: the
mission (`fleet sim mission`: simulator, three daemons, three workers), `fleet gcs serve` and the
browser (`tests/system/map_browser.py`, Selenium with Debian's chromium and chromedriver).  The
page must show every drone with its state, positions that change, a killed daemon as lost within
a few seconds, and a drone in hold after its hold button is pressed and confirmed; the page's
resource list must name nothing but the map's own server.  The screenshot is kept under
``test-artifacts/``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.faults import netns
from tests.system.mission_files import files

pytestmark = pytest.mark.system
ARTIFACTS = ROOT / "test-artifacts"
PORT = 8765
KILL, HOLD = 3, 1


def _in_ns(ns: str, args: list[str], log: Path | None = None, **kw) -> subprocess.Popen:
    if log is None:
        return subprocess.Popen(["ip", "netns", "exec", ns, *args], stdout=subprocess.PIPE,
                                start_new_session=True, cwd=ROOT, **kw)
    with open(log, "wb") as out:  # the child keeps its own copy of the descriptor
        return subprocess.Popen(["ip", "netns", "exec", ns, *args], stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True, cwd=ROOT, **kw)


def _descendants(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        kids.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += kids.get(p, [])
    return out


def _daemon_pid(launcher: int, uav: int) -> int:
    for p in _descendants(launcher):
        try:
            argv = Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"peer" in argv and b"--uav" in argv and argv[argv.index(b"--uav") + 1] == str(uav).encode():
            return p
    raise AssertionError(f"no `fleet peer --uav {uav}` among the mission's processes")


@pytest.fixture
def loopback_ns():
    why = netns.available()
    assert why is None, f"the map test needs a network namespace: {why}"
    name = netns.lab_prefix("map")
    netns.sh("ip", "netns", "add", name)
    try:
        netns.sh("ip", "-n", name, "link", "set", "lo", "up")
        links = netns.sh("ip", "-n", name, "-o", "link").stdout
        assert [ln.split(":")[1].strip() for ln in links.splitlines()] == ["lo"], links
        yield name
    finally:
        for pid in netns.sh("ip", "netns", "pids", name, check=False).stdout.split():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass
        netns.sh("ip", "netns", "del", name, check=False)


@pytest.mark.timeout(200)
def test_the_map_shows_the_mission_live_and_commands_a_drone(tmp_path, loopback_ns):
    ns = loopback_ns
    fleet, field = files(tmp_path, 3, "maptest")
    py = [sys.executable, "-m", "fleet.cli_main"]
    # the launcher serves the map itself (`fleet gcs serve` on the run's secured fleet file)
    mission = _in_ns(ns, [*py, "sim", "mission", "--config", str(fleet), "--field", str(field),
                          "--discs", "3", "--seed", "5", "--time-limit-s", "150", "--no-live",
                          "--map-port", str(PORT), "--survive-losses",
                          "--out", str(tmp_path / "runs")],
                     tmp_path / "mission.log")
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "map.png"
    shot.unlink(missing_ok=True)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    drive = _in_ns(ns, [sys.executable, "-m", "tests.system.map_browser", f"http://127.0.0.1:{PORT}/",
                        "1,2,3", str(KILL), str(HOLD), str(shot)],
                   stdin=subprocess.PIPE, text=True, env=env)
    steps: dict[str, dict] = {}

    def logs() -> str:
        maps = sorted((tmp_path / "runs").glob("mission-*/map.log"))
        return "\n".join(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}"
                         for p in (tmp_path / "mission.log", *maps))

    try:
        for line in drive.stdout:
            s = json.loads(line)
            steps[s["step"]] = s
            if s["step"] == "kill":
                os.kill(_daemon_pid(mission.pid, KILL), signal.SIGKILL)
                drive.stdin.write("killed\n")
                drive.stdin.flush()
        rc = drive.wait(timeout=30)
        why = f"{json.dumps(steps, indent=1)}\n{logs()}"
        assert rc == 0, why
        assert len(steps["positions"]["moved"]) >= 2, why
        assert steps["feed_rate"]["per_s"] >= 5, why
        assert steps["lost_shown"]["after_s"] < 5 and steps["lost_shown"]["svg_status"] == "lost", why
        assert [str(HOLD), "accepted"] in steps["hold_answers"]["answers"], why
        base = f"http://127.0.0.1:{PORT}/"
        assert steps["resources"]["names"] and all(
            n.startswith(base) for n in steps["resources"]["names"]), why
        assert shot.stat().st_size > 10_000, why
    finally:
        for p in (drive, mission):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in (drive, mission):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        if drive.stdout:
            drive.stdout.close()
        if drive.stdin:
            drive.stdin.close()
