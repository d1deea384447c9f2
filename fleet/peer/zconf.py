"""zenoh session configurations built from the fleet file.

Two kinds of session exist on a drone: the *fleet* session (peer mode, the configured
listen/connect endpoints, the short transport lease) and the *local* session of the daemon
(a Unix socket only, no scouting of any kind), which the worker joins.  Nothing ever connects
the two, so local traffic cannot reach the fleet network.
"""

from __future__ import annotations

import json
import os

import zenoh

from fleet import log
from fleet.config import FleetConfig, Session, ZenohOptions
from fleet.errors import ConfigError

_log = log.get("fleet.trust")


# Quality of service of the drop-zone lease's messages (asks, votes, notes, the worker's requests
# and updates): sent at once instead of waiting to be batched with others (zenoh batches up to a
# time limit otherwise, which costs a lease round trip up to a millisecond per hop), ahead of
# the telemetry streams (replies take ``express`` only: zenoh ignores a reply's priority).  Used
# for the bare baseline of ``bench/zone.py`` too.
URGENT: dict = {"express": True, "priority": zenoh.Priority.INTERACTIVE_HIGH}


def direct(callback) -> zenoh.handlers.Callback:
    """``callback`` as a zenoh handler that zenoh calls on its own receiving thread
    (``indirect=False``).  zenoh-python's default for a plain function is to hand each sample
    to a Python thread of its own first: one more thread wake-up per sample (about 0.1 ms here)
    and, for a ``get``, a thread started per query (0.2-0.3 ms of the call).  Only for callbacks
    that return at once: they hold up zenoh's receiving thread while they run."""
    return zenoh.handlers.Callback(callback, indirect=False)


def runtime_env(peers: int) -> str:
    """``ZENOH_RUNTIME`` for a daemon with ``peers`` peers: enough threads in zenoh's receiving
    runtime that links closing at once cannot stall it.  zenoh closes a TCP link with SO_LINGER
    (10 s): when a partition makes the lease of every link to the far side expire together,
    each close blocks one of the runtime's worker threads (2 by default) for up to 10 s, and
    with all of them blocked the daemon's *local* session (the worker's link) hears nothing
    meanwhile (seen in 3-4 of 6 partitions; none in 12 with 4 threads).  One thread per peer
    plus two."""
    return f"(rx: (worker_threads: {max(4, peers + 2)}))"


def use_runtime_env(peers: int) -> None:
    """Set :func:`runtime_env` for this process (a long-running program's ``main``, before its
    first session: zenoh reads it once); an operator's own ``ZENOH_RUNTIME`` wins."""
    os.environ.setdefault("ZENOH_RUNTIME", runtime_env(peers))


def _set(cfg: zenoh.Config, key: str, value: object) -> None:
    cfg.insert_json5(key, json.dumps(value))


def fleet_config(opts: ZenohOptions, listen: list[str], connect: list[str],
                 mode: str | None = None, security: dict | None = None) -> zenoh.Config:
    """A fleet session's config; ``security`` is :func:`fleet.trust.zsec.session_security`'s
    (mutual TLS and access control), ``None`` or ``{}`` for none."""
    cfg = zenoh.Config()
    _set(cfg, "mode", mode or opts.mode)
    _set(cfg, "listen/endpoints", list(listen))
    _set(cfg, "connect/endpoints", list(connect))
    _set(cfg, "scouting/multicast/enabled", opts.multicast_scouting)
    if opts.multicast_scouting:
        _set(cfg, "scouting/multicast/interface", opts.multicast_interface)
    _set(cfg, "transport/link/tx/lease", opts.lease_ms)
    _set(cfg, "transport/link/tx/keep_alive", opts.keep_alive)
    _set(cfg, "connect/retry", {"period_init_ms": min(250, opts.retry_max_ms),
                                "period_max_ms": opts.retry_max_ms, "period_increase_factor": 2})
    for key, value in (security or {}).items():
        _set(cfg, key, value)
    for key, value in opts.extra_json5.items():
        try:
            cfg.insert_json5(key, value)
        except zenoh.ZError as exc:
            raise ConfigError(f"$.zenoh.extra_json5.{key}", f"zenoh refused it: {exc}") from None
    return cfg


def session_config(cfg: FleetConfig, role, session: Session) -> zenoh.Config:
    """The fleet session of ``role`` (:class:`fleet.trust.zsec.Role`), joining as ``session``
    says (:mod:`fleet.sites`), with the fleet file's transport security; every fleet session is
    built here (plain mode says so in the log)."""
    from fleet.trust.zsec import session_security

    if cfg.security.mode == "plain":
        _log.warning("PLAIN mode: no TLS, no access control, one shared signing key (%s); for "
                     "tests only", role.cn)
    return fleet_config(cfg.zenoh, session.listen, session.connect, session.mode,
                        session_security(cfg, role))


def open_session(cfg: FleetConfig, role, session: Session, who: str) -> zenoh.Session:
    """:func:`session_config`'s session opened; a LinkError (exit 3: retried by a service
    manager) when zenoh refuses, for example a client whose router is not up yet."""
    from fleet.errors import LinkError

    try:
        return zenoh.open(session_config(cfg, role, session))
    except zenoh.ZError as exc:
        raise LinkError(f"{who}: cannot join the fleet ({session.mode}, connect "
                        f"{session.connect}): {exc}") from None


def local_config(endpoint: str, *, listen: bool) -> zenoh.Config:
    """The daemon listens on ``endpoint``; the worker (``listen=False``) connects to it."""
    cfg = zenoh.Config()
    _set(cfg, "mode", "peer")
    _set(cfg, "listen/endpoints", [endpoint] if listen else [])
    _set(cfg, "connect/endpoints", [] if listen else [endpoint])
    _set(cfg, "scouting/multicast/enabled", False)
    _set(cfg, "scouting/gossip/enabled", False)
    _set(cfg, "transport/link/tx/lease", 1000)
    _set(cfg, "connect/retry", {"period_init_ms": 100, "period_max_ms": 500,
                                "period_increase_factor": 2})
    return cfg
