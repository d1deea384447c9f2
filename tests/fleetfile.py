"""Fleet files for tests: loopback, free ports, sockets in the test's own temporary folder.

Secured by default (``secure=True``): a fresh CA, every drone's certificate and signing key and
one operator's (``op``) in ``<tmp>/keys``, ``tls/`` endpoints and the roster's access control,
as a real fleet runs.  ``secure=False`` is plain mode, for tests that need it (the daemons say
so in their logs).
"""

from __future__ import annotations

from pathlib import Path

import msgspec

from fleet import config
from tests.ports import free_ports

OPERATOR = "op"


def make_keys(keys: Path, cfg: config.FleetConfig, operators: list[str] = [OPERATOR]) -> Path:
    """A fresh CA and every roster drone's and ``operators``' keys in ``keys``."""
    from fleet.trust.run import make_keys as make

    return make(keys, cfg, list(operators))


def make(tmp: Path, n: int = 3, fleet: str = "t", secure: bool = True,
         max_drift_ms: int | None = None, **overrides: object
         ) -> tuple[config.FleetConfig, Path]:
    ports = free_ports(n)
    cfg = config.local_fleet(n, ports[0], fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
        connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)]) for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, **overrides)
    if secure:
        keys = make_keys(tmp / "keys", cfg)
        cfg = config.secured(cfg, str(keys), operators=[OPERATOR])
    if max_drift_ms is not None:
        cfg = msgspec.structs.replace(cfg, security=msgspec.structs.replace(
            cfg.security, max_drift_ms=max_drift_ms))
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path
