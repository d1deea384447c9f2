"""Fleet files for fault tests: drone i on 10.213.0.<i> inside its namespace, or behind a shim."""

from __future__ import annotations

from pathlib import Path

import msgspec

from fleet import config

PORT = 7447


def lab_fleet(tmp: Path, lab, fleet: str = "f", proto: str = "tcp",
              **overrides: object) -> tuple[config.FleetConfig, Path]:
    """Drone i listens on <proto>/10.213.0.i:7447 and connects to every drone before it."""
    n = lab.n
    cfg = config.local_fleet(n, PORT, fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"{proto}/{lab.addr(i + 1)}:{PORT}"],
        connect=[f"{proto}/{lab.addr(j + 1)}:{PORT}" for j in range(i)])
        for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, **overrides)
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path
