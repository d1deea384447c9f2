"""Fleet files for fault tests: drone i on 10.213.0.<i> inside its namespace, or behind a shim."""

from __future__ import annotations

from pathlib import Path

import msgspec

from fleet import config

PORT = 7447


def lab_fleet(tmp: Path, lab, fleet: str = "f", proto: str = "tcp", secure: bool = True,
              **overrides: object) -> tuple[config.FleetConfig, Path]:
    """Drone i listens on <proto>/10.213.0.i:7447 and connects to every drone before it;
    secured (fresh keys, ``tcp/`` made ``tls/``, as tests.fleetfile.make) unless ``secure`` is
    False or the protocol is not TCP."""
    n = lab.n
    cfg = config.local_fleet(n, PORT, fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"{proto}/{lab.addr(i + 1)}:{PORT}"],
        connect=[f"{proto}/{lab.addr(j + 1)}:{PORT}" for j in range(i)])
        for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, **overrides)
    if secure and proto == "tcp":
        from tests.fleetfile import OPERATOR, make_keys

        cfg = config.secured(cfg, str(make_keys(tmp / "keys", cfg)), operators=[OPERATOR])
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path


def lab_daemons(tmp: Path, fleet, netlab, n: int = 3, **overrides: object):
    """A lab of ``n`` namespaces with one `fleet peer` in each (``lab_fleet``'s file), up and
    meshed; returns ``(lab, cfg, path)``."""
    from tests import lease_check as lc

    lab = netlab(n)
    cfg, path = lab_fleet(tmp, lab, **overrides)

    def starter(u, name, args):
        p = lab.start(u, name, args, tmp)
        fleet.procs[name] = p
        return p

    lc.start_daemons(fleet, path, cfg, starter=starter)
    lc.wait_mesh(cfg, timeout_s=20)
    return lab, cfg, path


def shim_fleet(tmp: Path, n: int, fleet: str = "s", **overrides: object):
    """Drones on ``udp/127.0.0.1``; every connect goes through a :class:`UdpShim` (returned, not
    started).  Gossip is off so that nobody learns a real port and bypasses the shim."""
    from tests.faults.shim import Faults, UdpShim
    from tests.fleetfile import free_ports

    real = free_ports(n)
    shim = UdpShim({i + 1: real[i] for i in range(n)}, overrides.pop("faults", Faults()),
                   overrides.pop("seed", 0))
    cfg = config.local_fleet(n, real[0], fleet=fleet, sock_dir=str(tmp))
    uavs = [msgspec.structs.replace(
        u, listen=[f"udp/127.0.0.1:{real[i]}"],
        connect=[f"udp/127.0.0.1:{shim.ports[j + 1]}" for j in range(i)])
        for i, u in enumerate(cfg.uav)]
    zenoh_opts = msgspec.structs.replace(cfg.zenoh,
                                         extra_json5={"scouting/gossip/enabled": "false",
                                                      "transport/unicast/open_timeout": "1000"})
    cfg = msgspec.structs.replace(cfg, uav=uavs, zenoh=zenoh_opts, **overrides)
    path = tmp / f"{fleet}.toml"
    path.write_text(config.dumps(cfg))
    return config.load(path), path, shim
