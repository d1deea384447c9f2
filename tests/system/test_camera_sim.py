"""The worker holds no simulator world state: a real ``fleet worker`` process, watched from the
inside by a Python audit hook (``sys.addaudithook``), flies with the simulator's camera
(``fleet sim camera``) and never imports the world channel's module nor sends a byte to the
world port; its pixels come from the camera socket, which the hook sees it connect to.
Around it: ``fleet sim world`` (one vehicle, one disc) and the drone's ``fleet peer``."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import msgspec
import pytest

from fleet import config as fconfig
from fleet.config import Zone
from fleet.sim.process import free_udp_block
from tests.conftest import free_port, wait_for
from tests.procs import Fleet

pytestmark = pytest.mark.system

HOOK = r'''
import os, sys
_seen, _out = set(), open(os.environ["FLEET_AUDIT_LOG"], "a", buffering=1)
def _hook(event, args):
    if event == "import" and args[0].startswith("fleet."):
        line = f"import {args[0]}"
    elif event in ("socket.connect", "socket.sendto", "socket.bind"):
        line = f"{event} {args[1]!r}"
    else:
        return
    if line not in _seen:
        _seen.add(line)
        _out.write(line + "\n")
sys.addaudithook(_hook)
from fleet.cli import entry
entry()
'''


def _ll(e: float, n: float) -> str:
    import pymap3d

    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, 22.305, 39.103, 0.0)
    return f"{{ lat_deg = {lat:.7f}, lon_deg = {lon:.7f} }}"


def _files(tmp_path):
    corners = ", ".join(_ll(e, n) for e, n in ((-8, -8), (8, -8), (8, 8), (-8, 8)))
    field = tmp_path / "field.toml"
    field.write_text(f'name = "tiny"\ncorners = [{corners}]\n\n[drop_zone]\n'
                     f'center = {_ll(0.0, -5.5)}\nwidth_m = 4.0\nlength_m = 4.0\n')
    import pymap3d

    lat, lon, _ = pymap3d.enu2geodetic(0.0, -5.5, 0.0, 22.305, 39.103, 0.0)
    cfg = fconfig.local_fleet(1, free_port(), fleet="camtest", sock_dir=str(tmp_path),
                              zone=[Zone(name="drop", lat_deg=float(lat), lon_deg=float(lon))])
    cfg = msgspec.structs.replace(cfg, uav=[msgspec.structs.replace(
        cfg.uav[0], mavlink=f"udpin:127.0.0.1:{free_udp_block(1)}")])
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(fconfig.dumps(cfg))
    return fleet, field


@pytest.mark.timeout(300)
def test_the_worker_process_never_opens_the_world_channel(tmp_path):
    fleet_file, field = _files(tmp_path)
    world_port = free_udp_block(1)
    sock = f"/tmp/fleet-camtest-{os.getpid()}.sock"  # a short path: Unix sockets take <= 107
    audit = tmp_path / "audit.txt"
    procs = Fleet(tmp_path)
    worker = None
    try:
        sim = procs.start("sim", ["sim", "world", "--config", str(fleet_file), "--field",
                                  str(field), "--discs", "1", "--seed", "3", "--world-port",
                                  str(world_port), "--base-port-in", str(free_udp_block(1)),
                                  "--gripper-pty-dir", str(tmp_path / "pty"), "--gust-m-s2", "0"])
        wait_for(lambda: "ready" in sim.log(), 60.0, "the simulator")
        cam = procs.start("camera1", ["sim", "camera", "--uav", "1", "--world-port",
                                      str(world_port), "--socket", sock])
        procs.start("peer1", ["peer", "--config", str(fleet_file), "--uav", "1"])
        wlog = open(tmp_path / "worker1.log", "wb")
        worker = subprocess.Popen(
            [sys.executable, "-c", HOOK, "worker", "--config", str(fleet_file), "--uav", "1",
             "--field", str(field), "--camera", f"sim:{sock}", "--gripper",
             str(tmp_path / "pty" / "gripper-0")], stdout=wlog, stderr=subprocess.STDOUT,
            start_new_session=True, env={**os.environ, "FLEET_AUDIT_LOG": str(audit)})
        wtext = lambda: (tmp_path / "worker1.log").read_text(errors="replace")  # noqa: E731
        wait_for(lambda: "-> search" in wtext() or worker.poll() is not None, 150.0,
                 f"the worker searching:\n{wtext()}\n{procs.dump_logs()}")
        wait_for(lambda: "camera client connected" in cam.log(), 10.0, "the camera's client")
        wait_for(lambda: "vision: first frame" in wtext(), 30.0, f"a frame seen:\n{wtext()}")
        os.killpg(worker.pid, signal.SIGTERM)
        assert worker.wait(20) == 0, wtext()
        wlog.close()
    finally:
        if worker is not None and worker.poll() is None:
            os.killpg(worker.pid, signal.SIGKILL)
            worker.wait(5)
        procs.stop_all()
    text = wtext()
    frames = re.search(r"'vision': \{'frames': (\d+)", text)
    assert frames and int(frames.group(1)) >= 1, text  # it saw through the camera
    lines = audit.read_text().splitlines()
    assert f"socket.connect {sock!r}" in lines, lines  # the hook sees the worker's sockets
    assert any(line.startswith("socket.sendto") for line in lines), lines  # PX4's, at least
    assert not [line for line in lines if f", {world_port})" in line], lines
    assert "import fleet.sim.world_link" not in lines, lines
    assert not [line for line in lines if line.startswith("import fleet.sim.camera")], lines
