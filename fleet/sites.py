"""Sites and routers of a fleet file: which field network each drone is on and how every
fleet session (daemon, ground station, router) joins the fleet.

A *site* is one field network whose drones reach the fleet through the site's zenoh router(s)
(``[[site]] connect``), as clients or as peers; *routers* (``[[router]]``, run by
`fleet router`) link the sites.  Zenoh does the routing.  A fleet file without sites is the
full mesh of peers it always was.  Pure: the parsed fleet file in, endpoints out (the structs
are fields of :class:`fleet.config.FleetConfig`, which checks them with :func:`check`).
"""

from __future__ import annotations

import msgspec

from fleet.errors import ConfigError


class _Strict(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    pass


class Site(_Strict):
    """A field network: its drones join the fleet through the site's router(s) at ``connect``
    (as zenoh ``client``s, or as ``peer``s that also reach each other on the site's network);
    see docs/real-drones.md.  Zenoh routes between sites; nothing of ours does."""

    name: str
    connect: list[str]
    mode: str = "client"


class Router(_Strict):
    """A zenoh router (`fleet router --name NAME`): ``listen`` for its site's drones and the
    other routers, ``connect`` to the other sites' routers."""

    name: str
    listen: list[str] = []
    connect: list[str] = []
    multicast_scouting: bool = False  # answer the site's drones' scouting (WiFi fields)
    multicast_interface: str = "auto"
    # The other sites' drones' compact states passed on to this router's side at most this
    # often per drone (zenoh's downsampling on the router's ingress; 0: every one).  A drone
    # hears its own site at the full state rate and the far ones at this; it must stay under
    # the fleet file's `status.stale_after_s` or far drones would flicker to stale.
    remote_state_hz: float = 0.0
    # the same for their telemetry (battery, mode, deliveries; 2 Hz at the source); 0: all
    remote_telemetry_hz: float = 0.0


class Gcs(_Strict):
    """Where the ground station joins: ``site`` (a client of that site's router) or explicit
    ``connect`` endpoints; by default a peer connecting to every drone's ``listen``."""

    site: str = ""
    connect: list[str] = []
    mode: str = "peer"


class Session(msgspec.Struct, frozen=True):
    """How one process's fleet session joins: zenoh mode and endpoints."""

    mode: str
    listen: list[str]
    connect: list[str]


def site_named(cfg, name: str) -> Site:
    for s in cfg.site:
        if s.name == name:
            return s
    raise ConfigError("$.site", f"no site named {name!r} (sites: "
                                f"{', '.join(s.name for s in cfg.site) or 'none'})")


def router_named(cfg, name: str) -> Router:
    for r in cfg.router:
        if r.name == name:
            return r
    raise ConfigError("--name", f"no router named {name!r} in the fleet file (routers: "
                                f"{', '.join(r.name for r in cfg.router) or 'none'})")


def served_by(cfg, name: str) -> list[int]:
    """The drones router ``name`` serves: those of every site whose router endpoints are among
    its ``listen`` (how a site names its router)."""
    r = router_named(cfg, name)
    names = {s.name for s in cfg.site if set(s.connect) & set(r.listen)}
    return [u.id for u in cfg.uav if u.site in names]


def downsampling(cfg, name: str, key) -> list[dict]:
    """zenoh ``downsampling`` entries for router ``name``: the compact states and telemetry of
    the drones it does not serve (they reach it only over router links) at ``remote_state_hz``
    and ``remote_telemetry_hz`` each, one rule per drone and stream (zenoh keeps one rate per
    rule); ``key(uav, topic)`` names a drone's key.  Empty when the router passes everything."""
    r = router_named(cfg, name)
    mine = set(served_by(cfg, name))
    rules = [{"key_expr": key(u.id, topic), "freq": hz}
             for topic, hz in (("state", r.remote_state_hz), ("telemetry", r.remote_telemetry_hz))
             if hz for u in cfg.uav if u.id not in mine]
    if not rules:
        return []
    return [{"id": f"far_drones_{name}".replace("-", "_"), "messages": ["put"],
             "flows": ["ingress"], "rules": rules}]


def uav_session(cfg, uav: int) -> Session:
    """Drone ``uav``'s fleet session: through its site's router, or as the file says."""
    u = cfg.member(uav)
    if not u.site:
        return Session(cfg.zenoh.mode, list(u.listen), list(u.connect))
    site = site_named(cfg, u.site)
    listen = list(u.listen) if site.mode == "peer" else []  # a client listens on nothing
    return Session(site.mode, listen, [*site.connect, *u.connect])


def uav_links(cfg, uav: int) -> int:
    """How many fleet links drone ``uav``'s session can hold at once: the other drones in a
    mesh, its site's routers as a client, and as a peer on a site also that site's drones."""
    u = cfg.member(uav)
    if not u.site:
        return len(cfg.roster) - 1
    s = uav_session(cfg, uav)
    if s.mode == "client":
        return len(s.connect)
    return len(s.connect) + sum(v.site == u.site for v in cfg.uav) - 1


def gcs_links(cfg) -> int:
    """How many fleet links the ground station's session can hold: every drone as a peer of
    the mesh, its router(s) as a client."""
    s = gcs_session(cfg)
    return len(s.connect) if s.mode == "client" else len(cfg.roster)


def gcs_session(cfg) -> Session:
    """The ground station's fleet session (it listens on nothing)."""
    g = cfg.gcs
    if g.site:
        site = site_named(cfg, g.site)
        return Session("client", [], [*site.connect, *g.connect])
    if g.connect:
        return Session(g.mode, [], list(g.connect))
    return Session(cfg.zenoh.mode, [], [ep for u in cfg.uav for ep in u.listen])


def check(cfg, source: str | None) -> None:
    """The sites, routers and ground station of a fleet file name each other correctly."""
    for what, items in (("site", cfg.site), ("router", cfg.router)):
        names = [x.name for x in items]
        if len(set(names)) != len(names) or not all(
                n and n.replace("-", "_").isidentifier() for n in names):
            raise ConfigError(f"$.{what}", f"{what} names must be unique names, got {names}",
                              source)
    sites = {s.name for s in cfg.site}
    for i, s in enumerate(cfg.site):
        if s.mode not in ("client", "peer"):
            raise ConfigError(f"$.site[{i}].mode", f"expected 'client' or 'peer', got "
                                                   f"{s.mode!r}", source)
        if not s.connect:
            raise ConfigError(f"$.site[{i}].connect", "a site needs its router's endpoints",
                              source)
    for i, u in enumerate(cfg.uav):
        if u.site and u.site not in sites:
            raise ConfigError(f"$.uav[{i}].site", f"no site named {u.site!r} (sites: "
                                                   f"{sorted(sites)})", source)
    if cfg.gcs.site and cfg.gcs.site not in sites:
        raise ConfigError("$.gcs.site", f"no site named {cfg.gcs.site!r} (sites: "
                                        f"{sorted(sites)})", source)
    if cfg.gcs.mode not in ("client", "peer"):
        raise ConfigError("$.gcs.mode", f"expected 'client' or 'peer', got {cfg.gcs.mode!r}",
                          source)
    for i, r in enumerate(cfg.router):
        if r.remote_state_hz < 0 or (r.remote_state_hz and
                                     1.0 / r.remote_state_hz >= cfg.status.stale_after_s):
            raise ConfigError(f"$.router[{i}].remote_state_hz",
                              f"expected 0 (every state) or a rate above 1 / status."
                              f"stale_after_s = {1.0 / cfg.status.stale_after_s:g} Hz (far "
                              f"drones would show stale), got {r.remote_state_hz:g}", source)
        if r.remote_telemetry_hz < 0:
            raise ConfigError(f"$.router[{i}].remote_telemetry_hz",
                              f"expected 0 (all) or a rate, got {r.remote_telemetry_hz:g}", source)
        for ep in [*r.listen, *r.connect]:
            if "/" not in ep:
                raise ConfigError(f"$.router[{i}]", f"endpoint {ep!r} is not proto/address",
                                  source)
