"""Files and helpers for the system tests that run ``fleet sim mission`` with real processes: a
small field (24 x 18 m by default, drop zone on its south side), a loopback fleet of 3 drones, and a
launcher started in its own process group."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import msgspec
import pymap3d

from fleet import config as fconfig
from fleet.config import Zone
from fleet.sim.process import free_udp_block
from tests.conftest import free_port

LAT0, LON0 = 22.3050000, 39.1030000


def _ll(e: float, n: float) -> str:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, LAT0, LON0, 0.0)
    return f"{{ lat_deg = {lat:.7f}, lon_deg = {lon:.7f} }}"


def files(tmp_path: Path, n: int = 3, name: str = "systest", half_width_m: float = 12.0,
          north_m: float = 9.0) -> tuple[Path, Path]:
    w, top = half_width_m, north_m  # the field: -w..w east, -9..north_m north
    corners = ", ".join(_ll(e, n_) for e, n_ in ((-w, -9), (w, -9), (w, top), (-w, top)))
    field = tmp_path / "field.toml"
    field.write_text(f'name = "small"\ncorners = [{corners}]\n\n[drop_zone]\n'
                     f'center = {_ll(0.0, -6.5)}\nwidth_m = 4.0\nlength_m = 4.0\n')
    lat, lon, _ = pymap3d.enu2geodetic(0.0, -6.5, 0.0, LAT0, LON0, 0.0)
    cfg = fconfig.local_fleet(n, free_port(), fleet=name, sock_dir=str(tmp_path),
                              zone=[Zone(name="drop", lat_deg=float(lat), lon_deg=float(lon))])
    mav = free_udp_block(n)
    uavs = [msgspec.structs.replace(u, mavlink=f"udpin:127.0.0.1:{mav + i}")
            for i, u in enumerate(cfg.uav)]
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(fconfig.dumps(msgspec.structs.replace(cfg, uav=uavs)))
    return fleet, field


def launch(fleet: Path, field: Path, runs: Path, *extra: str) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "fleet.cli_main", "sim", "mission", "--config", str(fleet),
           "--field", str(field), "--no-live", "--out", str(runs), "--map-port", "0", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)


def run_dir(runs: Path) -> Path | None:
    found = sorted(runs.glob("mission-*"))
    return found[0] if found else None


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def processes_mentioning(text: str) -> list[tuple[int, str]]:
    """Live processes (not zombies) whose command line contains ``text``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and state != "Z":
            out.append((int(d.name), cmd))
    return out


def kill_group(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(5)


def logs_of(report: dict, tail: int = 2500) -> str:
    return "\n".join(f"--- {name}\n{Path(p).read_text(errors='replace')[-tail:]}"
                     for name, p in report.get("logs", {}).items())
