"""Which fleet id a ground-station tool watches, and which extra endpoints it connects to: how
``gcs watch``, ``snapshot``, ``record`` and ``serve`` watch a replay from the fleet's own file.

``--fleet ID`` names the keys to listen to (a replay's ``<fleet>-replay``); the session stays
the fleet file's (its certificate and the access control made for the fleet file's id, which
opens the replay namespace: docs/security.md).  ``-e/--connect`` adds endpoints to the ground
station's session, such as the replay's ``-l``.  On a secured fleet both must fit what the
access control opens: only ``tls/`` endpoints, and a fleet id other than the file's must be
its replay's.
"""

from __future__ import annotations

import argparse
import re

import msgspec

from fleet.config import FleetConfig
from fleet.errors import ConfigError
from fleet.trust.zsec import replay_fleet

FLEET_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")  # one key chunk, no wildcards


def check_endpoints(cfg: FleetConfig, endpoints: list[str], flag: str) -> list[str]:
    """``endpoints`` as given; a ConfigError naming ``flag`` for a non-``tls/`` one on a
    secured fleet (the access control knows a peer only by its certificate)."""
    if cfg.security.mode == "tls":
        for ep in endpoints:
            if not ep.startswith("tls/"):
                raise ConfigError(flag, f"endpoint {ep!r}: the fleet is secured (tls mode), "
                                        f"use tls/{ep.split('/', 1)[-1]}")
    return list(endpoints)


def watched_fleet(cfg: FleetConfig, fleet: str | None) -> str:
    """The fleet id to listen to: ``fleet`` (checked), or the file's."""
    if not fleet or fleet == cfg.fleet:
        return cfg.fleet
    if not FLEET_ID.fullmatch(fleet):
        raise ConfigError("--fleet", f"{fleet!r} is not a fleet id (letters, digits, - and _)")
    if cfg.security.mode == "tls" and fleet != replay_fleet(cfg.fleet):
        raise ConfigError("--fleet", f"{fleet!r}: on the secured fleet {cfg.fleet!r} the access "
                                     f"control opens only its replay's namespace, "
                                     f"{replay_fleet(cfg.fleet)!r}")
    return fleet


def with_connect(cfg: FleetConfig, connect: list[str]) -> FleetConfig:
    """``cfg`` whose ground-station session also connects to ``connect`` (checked)."""
    extra = check_endpoints(cfg, connect, "--connect")
    if not extra:
        return cfg
    g, joined = cfg.gcs, cfg.gcs_session()
    if g.site:  # a client of the site's router, plus the given endpoints
        gcs = msgspec.structs.replace(g, connect=[*g.connect, *extra])
    else:
        gcs = msgspec.structs.replace(g, connect=[*joined.connect, *extra], mode=joined.mode)
    return msgspec.structs.replace(cfg, gcs=gcs)


def watching(cfg: FleetConfig, fleet: str | None, connect: list[str]
             ) -> tuple[FleetConfig, str]:
    """(the config to open the session with, the fleet id to listen to)."""
    return with_connect(cfg, connect), watched_fleet(cfg, fleet)


def watch_options(p: argparse.ArgumentParser) -> None:
    """``--fleet`` and ``-e/--connect`` of every tool that watches."""
    p.add_argument("--fleet", default=None, help="watch this fleet id instead of the file's "
                                                 "(a replay: <fleet>-replay)")
    p.add_argument("-e", "--connect", action="append", default=[], metavar="ENDPOINT",
                   help="also connect to this zenoh endpoint (a replay's -l)")
