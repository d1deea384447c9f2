"""``fleet router --config FILE --name NAME``: run one of the fleet file's zenoh routers.

A router links its site's drones (zenoh clients, or peers on the site's network) and the other
sites' routers (``[[router]] connect``); zenoh's own router mode does all the routing, with the
fleet's transport lease and, when the fleet file has them, its TLS and access control
(:func:`security_entries`).  The process holds no fleet state: it logs its links as they change
and runs until SIGINT/SIGTERM (exit 0), 2 on a bad fleet file, 3 when zenoh cannot open.
"""

from __future__ import annotations

import argparse

from fleet import config as fconfig
from fleet import log, sites
from fleet.keys import Keys
from fleet.errors import ConfigError, LinkError
from fleet.stopping import on_stop_signals

_log = log.get("fleet.router")
LINK_LOG_PERIOD_S = 2.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("router", help="run a zenoh router of the fleet file (sites, big fleets)")
    p.add_argument("-c", "--config", required=True, help="fleet file (TOML)")
    p.add_argument("--name", required=True, help="the router's name in the fleet file")
    p.add_argument("-l", "--listen", action="append", default=None,
                   help="zenoh endpoint to listen on (replaces the fleet file's)")
    p.add_argument("-e", "--connect", action="append", default=None,
                   help="zenoh endpoint to connect to (replaces the fleet file's)")
    p.set_defaults(func=main)


def security_entries(cfg: fconfig.FleetConfig, name: str) -> dict[str, object]:
    """zenoh config entries for router ``name``'s TLS and access control, from the fleet file
    the same way as the peers' (``fleet.trust``: certificate ``router-<name>``); empty when
    the fleet file asks for none (plain mode)."""
    from fleet.trust.zsec import Role, session_security

    return session_security(cfg, Role.router(name))


def router_config(cfg: fconfig.FleetConfig, name: str, listen: list[str] | None = None,
                  connect: list[str] | None = None):
    """The zenoh config of router ``name``: router mode, its endpoints, the fleet's lease."""
    import json

    import msgspec

    from fleet.peer import zconf

    r = sites.router_named(cfg, name)
    listen = r.listen if listen is None else listen
    connect = r.connect if connect is None else connect
    if not listen and not connect:
        raise ConfigError(f"$.router.{name}", "a router needs listen or connect endpoints")
    opts = msgspec.structs.replace(cfg.zenoh, multicast_scouting=r.multicast_scouting,
                                   multicast_interface=r.multicast_interface)
    zcfg = zconf.fleet_config(opts, list(listen), list(connect), mode="router")
    for key, value in security_entries(cfg, name).items():
        zcfg.insert_json5(key, json.dumps(value))
    far = sites.downsampling(cfg, name, Keys(cfg.fleet).uav)
    if far:
        zcfg.insert_json5("downsampling", json.dumps(far))
    return zcfg


def _rate(hz: float) -> str:
    return f"{hz:g} Hz" if hz else "the full rate"


def main(args: argparse.Namespace) -> int:
    import zenoh

    from fleet.peer import zconf

    cfg = fconfig.load(args.config)
    zcfg = router_config(cfg, args.name, args.listen, args.connect)
    zconf.use_runtime_env(len(cfg.roster) + len(cfg.router))  # a link per drone and router
    stop = on_stop_signals("router")
    try:
        session = zenoh.open(zcfg)
    except zenoh.ZError as exc:
        raise LinkError(f"cannot open router {args.name}: {exc}") from None
    r = sites.router_named(cfg, args.name)
    try:
        far = len(cfg.uav) - len(sites.served_by(cfg, args.name))
        _log.info("router %s up (zid %s): fleet %s, listen %s, connect %s, %s", args.name,
                  session.zid(), cfg.fleet, args.listen or r.listen, args.connect or r.connect,
                  f"the {far} far drones' states at {_rate(r.remote_state_hz)}, telemetry at "
                  f"{_rate(r.remote_telemetry_hz)}" if far else "no far drones")
        seen: tuple[int, int] | None = None
        while not stop.wait(LINK_LOG_PERIOD_S if seen is not None else 0.2):
            now = (len(list(session.info.routers_zid())), len(list(session.info.peers_zid())))
            if now != seen:
                _log.info("router %s links: %d routers, %d peers", args.name, *now,
                          extra={"routers": now[0], "peers": now[1]})
                seen = now
    finally:
        session.close()
        _log.info("router %s down", args.name)
    return 0
