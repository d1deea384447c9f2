"""A whole simulated mission with real processes: ``fleet sim mission`` on a small field with two
drones and two discs (the simulator, two ``fleet peer`` and two ``fleet worker`` processes, each
in its own process group).  Every disc must be delivered, no two drones over the drop zone at
once (the simulator's truth), every process exiting 0.  The workers share the work (the default
``--strategy shared``): with both discs in drone 2's area, drone 1 is done long before and takes
over lanes of drone 2 through the daemons."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pymap3d
import pytest

from fleet import config as fconfig
from fleet.config import Zone
from fleet.sim.process import free_udp_block
from tests.conftest import free_port

pytestmark = pytest.mark.system
LAT0, LON0 = 22.3050000, 39.1030000


def _ll(e: float, n: float) -> str:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, LAT0, LON0, 0.0)
    return f"{{ lat_deg = {lat:.7f}, lon_deg = {lon:.7f} }}"


def _files(tmp_path):
    """A 20 x 16 m field, drop zone on its south side; two drones on loopback."""
    corners = ", ".join(_ll(e, n) for e, n in ((-10, -8), (10, -8), (10, 8), (-10, 8)))
    field = tmp_path / "field.toml"
    field.write_text(f'name = "small"\ncorners = [{corners}]\n\n[drop_zone]\n'
                     f'center = {_ll(0.0, -5.5)}\nwidth_m = 4.0\nlength_m = 4.0\n')
    lat, lon, _ = pymap3d.enu2geodetic(0.0, -5.5, 0.0, LAT0, LON0, 0.0)
    cfg = fconfig.local_fleet(2, free_port(), fleet="systest", sock_dir=str(tmp_path),
                              zone=[Zone(name="drop", lat_deg=float(lat), lon_deg=float(lon))])
    mav = free_udp_block(2)
    uavs = [msgspec.structs.replace(u, mavlink=f"udpin:127.0.0.1:{mav + i}")
            for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs)
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(fconfig.dumps(cfg))
    return fleet, field


@pytest.mark.timeout(200)
def test_two_drones_deliver_every_disc_without_sharing_the_zone(tmp_path):
    fleet, field = _files(tmp_path)
    runs = tmp_path / "runs"
    cmd = [sys.executable, "-m", "fleet.cli_main", "sim", "mission", "--config", str(fleet),
           "--field", str(field), "--discs", "2", "--seed", "3", "--time-limit-s", "150",
           "--no-live", "--out", str(runs)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    t0 = time.monotonic()
    try:
        out, _ = proc.communicate(timeout=185)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        out, _ = proc.communicate(timeout=20)
        pytest.fail(f"fleet sim mission did not finish:\n{out.decode(errors='replace')}")
    text = out.decode(errors="replace")
    reports = list(runs.glob("mission-*/report.json"))
    assert len(reports) == 1, text
    report = json.loads(reports[0].read_text())
    logs = "\n".join(f"--- {name}\n{Path(p).read_text(errors='replace')[-2500:]}"
                     for name, p in report["logs"].items())
    why = f"{text}\n{json.dumps({k: v for k, v in report.items() if k != 'logs'}, indent=1)}\n{logs}"
    assert report["discs_delivered"] == 2, why
    assert report["zone_overlaps"] == 0 and len(report["zone_intervals"]) >= 2, why
    assert all(i["exit_s"] is not None for i in report["zone_intervals"]), why
    assert report["exit_codes"] == {n: 0 for n in report["exit_codes"]}, why
    assert set(report["exit_codes"]) == {"sim", "camera1", "camera2", "peer1", "peer2", "worker1",
                                         "worker2"}, why
    assert report["stopped_because"] == "all delivered and landed", why
    assert sum(report["deliveries_per_drone"].values()) == 2, why
    assert proc.returncode == 0, why
    assert "Traceback" not in logs, why
    full = {n: Path(p).read_text(errors="replace") for n, p in report["logs"].items()}
    assert "took lanes" in full["worker1"] and "gave lanes" in full["worker2"], why
    print(f"mission: {report['completion_s']} s, wall {time.monotonic() - t0:.0f} s")
