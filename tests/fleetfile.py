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
    """A fresh CA and every roster drone's and ``operators``' keys in ``keys`` (what
    ``fleet keys init`` and ``fleet keys issue --all`` write)."""
    from fleet.trust import pki
    from fleet.trust.files import signing_key_path
    from fleet.trust.zsec import Role

    pki.make_ca(keys, cfg.fleet)
    for u in cfg.roster:
        pki.issue(keys, Role.uav(u).cn)
        pki.write_signing_key(signing_key_path(keys, u))
    for o in operators:
        pki.issue(keys, Role.operator(o).cn)
    return keys


def make(tmp: Path, n: int = 3, fleet: str = "t", secure: bool = True,
         **overrides: object) -> tuple[config.FleetConfig, Path]:
    ports = free_ports(n)
    cfg = config.local_fleet(n, ports[0], fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
        connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)]) for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, **overrides)
    if secure:
        keys = make_keys(tmp / "keys", cfg)
        cfg = config.secured(cfg, str(keys), operators=[OPERATOR])
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path
