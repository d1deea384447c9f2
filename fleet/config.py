"""The fleet file: TOML read into strict msgspec Structs.

A bad file fails at start with the path of the bad field and what was expected, for example
``deploy/x.toml: bad config at `$.uav[1].listen[0]`: Expected `str`, got `int```.
Deployment variants are files under ``deploy/``; ``deploy/local.toml`` is a 3-drone fleet on
loopback.  :func:`local_fleet` builds the same shape for any size and ports (tests, benches,
``fleet config local``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import msgspec

from fleet import sites
from fleet.errors import ConfigError
from fleet.sites import Gcs, Router, Session, Site
from fleet.tomlfile import convert_toml

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
UavId = Annotated[int, msgspec.Meta(ge=1, le=255)]


class Strict(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    pass


class LatLonAlt(Strict):
    lat_deg: Annotated[float, msgspec.Meta(ge=-90, le=90)]
    lon_deg: Annotated[float, msgspec.Meta(ge=-180, le=180)]
    alt_m: float = 0.0


class ZenohOptions(Strict):
    mode: str = "peer"
    multicast_scouting: bool = False
    multicast_interface: str = "auto"
    lease_ms: Annotated[int, msgspec.Meta(ge=500, le=60000)] = 2000
    keep_alive: Annotated[int, msgspec.Meta(ge=1, le=16)] = 4
    retry_max_ms: Annotated[int, msgspec.Meta(ge=100, le=60000)] = 1000
    extra_json5: dict[str, str] = {}


class Rates(Strict):
    state_hz: Annotated[float, msgspec.Meta(gt=0, le=100)] = 10.0
    telemetry_hz: Annotated[float, msgspec.Meta(gt=0, le=50)] = 2.0
    local_view_hz: Annotated[float, msgspec.Meta(gt=0, le=50)] = 2.0
    # a daemon of a roster this big takes the other drones' samples from zenoh's FIFO at its
    # 50 Hz tick (less CPU in a big fleet, up to 20 ms later), a smaller one as they come
    # (docs/real-drones.md, section 10); 0: always at the tick
    batch_from: Annotated[int, msgspec.Meta(ge=0)] = 12


class Status(Strict):
    stale_after_s: PositiveFloat = 1.0


class Security(Strict):
    """``mode = "tls"`` (the default): mutual TLS with the fleet's CA and access control made
    from the roster (:mod:`fleet.trust`), key files in ``keys_dir`` (relative to the fleet
    file) as ``fleet keys`` writes them, each drone signing its compact state with its own key.
    ``mode = "plain"``: no TLS, no access control, one shared signing key (tests that need it)."""

    mode: str = "tls"
    keys_dir: str = ""
    ca: str = ""  # the CA certificate; default <keys_dir>/ca.pem
    operators: list[Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,32}$")]] = []
    routers: list[Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,32}$")]] = []
    max_drift_ms: Annotated[int, msgspec.Meta(ge=1, le=60000)] = 500
    signing_key_hex: str = ""  # plain mode only: one key for the whole fleet
    signing_key_file: str = ""


class Lease(Strict):
    """Drop-zone lease timing (see docs/zone-lease.md): a voter promises its vote for
    ``duration_s``; a holder enters only with ``enter_margin_s`` left and renews below
    ``renew_before_s``."""

    duration_s: PositiveFloat = 3.0
    enter_margin_s: PositiveFloat = 1.0
    renew_before_s: PositiveFloat = 1.5


class Zone(Strict):
    """A drop zone: its name and, optionally, its rectangle (centre, size along east and
    north, and a safety margin) so that drone positions tell who is inside."""

    name: str
    lat_deg: float | None = None
    lon_deg: float | None = None
    width_m: PositiveFloat = 4.0
    length_m: PositiveFloat = 4.0
    margin_m: Annotated[float, msgspec.Meta(ge=0)] = 1.0


class Uav(Strict):
    id: UavId
    site: str = ""  # a [[site]] name: join through that site's router
    listen: list[str] = []
    connect: list[str] = []
    local: str = ""  # local interface endpoint; default: a Unix socket under the runtime dir
    mavlink: str = ""  # e.g. udpin:127.0.0.1:14540 (PX4 SITL instance i: 14540+i)
    cert: str = ""  # tls mode: this drone's certificate; default <keys_dir>/uav-<id>.pem
    key: str = ""  # and its private key; default <keys_dir>/uav-<id>.key
    home: LatLonAlt | None = None
    waiting_spot: LatLonAlt | None = None


class FleetConfig(Strict):
    fleet: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_-]{1,32}$")]
    uav: list[Uav]
    zone: list[Zone] = msgspec.field(default_factory=lambda: [Zone(name="drop")])
    zenoh: ZenohOptions = ZenohOptions()
    rates: Rates = Rates()
    status: Status = Status()
    security: Security = Security()
    lease: Lease = Lease()
    site: list[Site] = []
    router: list[Router] = []
    gcs: Gcs = Gcs()

    def uav_session(self, uav: int) -> Session:
        """Drone ``uav``'s fleet session: through its site's router, or as the file says."""
        return sites.uav_session(self, uav)

    def gcs_session(self) -> Session:
        """The ground station's fleet session (it listens on nothing)."""
        return sites.gcs_session(self)

    def member(self, uav: int) -> Uav:
        for u in self.uav:
            if u.id == uav:
                return u
        ids = ", ".join(str(u.id) for u in self.uav)
        raise ConfigError("--uav", f"drone {uav} is not in the roster (ids: {ids})")

    @property
    def roster(self) -> list[int]:
        return [u.id for u in self.uav]

    def signing_key(self) -> bytes:
        sec = self.security
        text = sec.signing_key_hex
        if sec.signing_key_file:
            text = Path(sec.signing_key_file).read_text().strip()
        try:
            key = bytes.fromhex(text)
        except ValueError:
            raise ConfigError("$.security.signing_key_hex", "expected 64 hex digits") from None
        if len(key) != 32:
            raise ConfigError("$.security", f"signing key must be 32 bytes, got {len(key)}")
        return key

    def local_endpoint(self, uav: int) -> str:
        ep = self.member(uav).local
        if ep:
            return ep
        run = os.environ.get("XDG_RUNTIME_DIR") or "/tmp"
        # in a folder of this user's alone (the daemon makes it 0700 and checks it)
        return f"unixsock-stream/{run}/fleet-{os.getuid()}/fleet-{self.fleet}-{uav}.sock"


def _check(cfg: FleetConfig, source: str | None) -> FleetConfig:
    ids = cfg.roster
    if not ids:
        raise ConfigError("$.uav", "the roster is empty", source)
    if len(set(ids)) != len(ids):
        raise ConfigError("$.uav", f"duplicate drone ids in {ids}", source)
    if cfg.zenoh.mode not in ("peer", "client"):
        raise ConfigError("$.zenoh.mode", f"expected 'peer' or 'client', got {cfg.zenoh.mode!r}",
                          source)
    sec = cfg.security
    if sec.mode not in ("tls", "plain"):
        raise ConfigError("$.security.mode", f"expected 'tls' or 'plain', got {sec.mode!r}",
                          source)
    if sec.mode == "tls":
        if not sec.keys_dir:
            raise ConfigError("$.security.keys_dir", "tls mode (the default) needs the fleet's "
                              "keys: run `fleet keys init` and `fleet keys issue` and name their "
                              "folder here (or set mode = \"plain\" for a test fleet)", source)
        for i, u in enumerate(cfg.uav):
            for ep in [*u.listen, *u.connect]:
                if not ep.startswith(("tls/", "unixsock-stream/")):
                    raise ConfigError(f"$.uav[{i}]", f"endpoint {ep!r}: tls mode needs tls/ "
                                      "endpoints", source)
    names = [z.name for z in cfg.zone]
    if len(set(names)) != len(names) or not all(n.isidentifier() for n in names):
        raise ConfigError("$.zone", f"zone names must be unique identifiers, got {names}", source)
    lease = cfg.lease
    if not lease.enter_margin_s < lease.duration_s or not lease.renew_before_s < lease.duration_s:
        raise ConfigError("$.lease", "enter_margin_s and renew_before_s must be below duration_s",
                          source)
    from fleet.consensus.types import ConsensusError, LeaseConfig  # (imports no config)

    try:  # the protocol's own bounds (clock drift, send margin, exit lead), at load, not start
        LeaseConfig(lease_s=lease.duration_s, min_enter_s=lease.enter_margin_s,
                    renew_below_s=lease.renew_before_s)
    except ConsensusError as exc:
        d = LeaseConfig()
        usable = lease.duration_s * (1 - d.drift) - d.margin_s
        raise ConfigError("$.lease", "enter_margin_s must be above the exit lead "
                          f"{d.exit_lead_s:g} s and below {usable:.3g} s (duration_s less clock drift and send "
                          f"margin), got {lease.enter_margin_s:g} ({exc})", source) from None
    for i, u in enumerate(cfg.uav):
        for j, ep in enumerate([*u.listen, *u.connect]):
            if "/" not in ep:
                raise ConfigError(f"$.uav[{i}]", f"endpoint {ep!r} is not proto/address", source)
    sites.check(cfg, source)
    return cfg


def parse(text: str, source: str | None = None) -> FleetConfig:
    return _check(convert_toml(text, FleetConfig, source), source)


def load(path: str | os.PathLike[str]) -> FleetConfig:
    """Read a fleet file; relative key paths are taken from the fleet file's folder."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError("$", f"cannot read fleet file: {exc.strerror}", str(p)) from None
    return _anchor(parse(text, str(p)), p.resolve().parent)


def _anchor(cfg: FleetConfig, base: Path) -> FleetConfig:
    def at(v: str) -> str:
        return str(base / v) if v and not os.path.isabs(v) else v

    sec = cfg.security
    sec = msgspec.structs.replace(sec, keys_dir=at(sec.keys_dir), ca=at(sec.ca),
                                  signing_key_file=at(sec.signing_key_file))
    uavs = [msgspec.structs.replace(u, cert=at(u.cert), key=at(u.key)) for u in cfg.uav]
    return msgspec.structs.replace(cfg, security=sec, uav=uavs)


def secured(cfg: FleetConfig, keys_dir: str, operators: list[str] | None = None) -> FleetConfig:
    """``cfg`` in tls mode with its keys in ``keys_dir``: every ``tcp/`` endpoint becomes
    ``tls/`` (the demo and the tests secure loopback fleets this way)."""
    def tls(eps: list[str]) -> list[str]:
        return ["tls/" + e[4:] if e.startswith("tcp/") else e for e in eps]

    uavs = [msgspec.structs.replace(u, listen=tls(u.listen), connect=tls(u.connect))
            for u in cfg.uav]
    sec = msgspec.structs.replace(
        cfg.security, mode="tls", keys_dir=keys_dir, signing_key_hex="", signing_key_file="",
        operators=list(operators if operators is not None else cfg.security.operators))
    return _check(msgspec.structs.replace(cfg, uav=uavs, security=sec), None)


def dumps(cfg: FleetConfig) -> str:
    import tomli_w

    def drop_none(v: object) -> object:  # TOML has no null: an absent key means the default
        if isinstance(v, dict):
            return {k: drop_none(x) for k, x in v.items() if x is not None}
        if isinstance(v, list):
            return [drop_none(x) for x in v]
        return v

    return tomli_w.dumps(drop_none(msgspec.to_builtins(cfg)))


def local_fleet(n: int, base_port: int, fleet: str = "local", key_hex: str | None = None,
                sock_dir: str | None = None, **overrides: object) -> FleetConfig:
    """A fleet of ``n`` drones on loopback: drone i listens on base_port+i-1 and connects to
    every drone before it (a full mesh), multicast scouting off; plain mode (see
    :func:`secured`)."""
    uavs = []
    for i in range(1, n + 1):
        local = f"unixsock-stream/{sock_dir}/fleet-{fleet}-{i}.sock" if sock_dir else ""
        uavs.append(Uav(
            id=i,
            listen=[f"tcp/127.0.0.1:{base_port + i - 1}"],
            connect=[f"tcp/127.0.0.1:{base_port + j - 1}" for j in range(1, i)],
            local=local,
            mavlink=f"udpin:127.0.0.1:{14540 + i - 1}",
        ))
    cfg = FleetConfig(fleet=fleet, uav=uavs, security=Security(
        mode="plain", signing_key_hex=key_hex or os.urandom(32).hex()))
    if overrides:
        cfg = msgspec.structs.replace(cfg, **overrides)  # type: ignore[arg-type]
    return _check(cfg, None)
