"""Fleet files for tests: loopback, free ports, sockets in the test's own temporary folder."""

from __future__ import annotations

from pathlib import Path

import msgspec

from fleet import config
from tests.ports import free_ports


def make(tmp: Path, n: int = 3, fleet: str = "t", **overrides: object) -> tuple[config.FleetConfig, Path]:
    ports = free_ports(n)
    cfg = config.local_fleet(n, ports[0], fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
        connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)]) for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, **overrides)
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path
