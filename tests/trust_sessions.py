"""zenoh sessions for trust tests: a member's (the fleet's own config for a role: mutual TLS and
the roster's access control) and a stranger's (whatever certificate it has, no access control
of its own, as an attacker would run it)."""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from fleet import config
from fleet.peer import zconf
from fleet.sites import Session
from fleet.trust.zsec import Role, tls_section


def member(cfg: config.FleetConfig, role: Role) -> zenoh.Session:
    connect = [ep for u in cfg.uav for ep in u.listen]
    return zenoh.open(zconf.session_config(cfg, role, Session("peer", [], connect)))


def stranger(cfg: config.FleetConfig, ca: Path, cert: Path | None = None,
             key: Path | None = None) -> zenoh.Session:
    """A session that trusts ``ca`` and shows ``cert`` (none: no client certificate)."""
    c = zconf.fleet_config(cfg.zenoh, [], [ep for u in cfg.uav for ep in u.listen])
    if cert is None or key is None:
        tls = {"root_ca_certificate": str(ca), "verify_name_on_connect": False}
    else:
        tls = tls_section(str(ca), str(cert), str(key))
    c.insert_json5("transport/link/tls", json.dumps(tls))
    return zenoh.open(c)
