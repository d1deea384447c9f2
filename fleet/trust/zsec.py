"""zenoh transport security from the fleet file: mutual TLS and roster-made access control.

:func:`session_security` gives the zenoh config entries of one process's fleet session, for a
:class:`Role` (a drone, an operator or a router); every fleet session (daemons, ground station,
tools, routers) builds its config through it.  In ``plain`` mode it gives nothing.

Access control (:func:`access_control`) is pure, made from the roster alone: default deny; the
remote subjects are identified by their certificates' common names (``uav-<N>``,
``operator-<name>``, ``router-<name>``).  Ingress from drone N: puts on its own
``uav/N/{state,telemetry,event,work}`` and ``zone/*/{lease,held}/N``, its liveliness tokens
``alive/N[/worker]``, queryables and replies on ``zone/*/vote/N`` and ``uav/N/view``, asks on
``zone/*/vote/*``.  Ingress from an operator: puts on ``gcs/command/**`` (commands and ``zone
clear``) and view queries; and, in the replay namespace ``fleet/<fleet>-replay/**``
(:func:`replay_fleet`, where ``fleet gcs replay`` republishes a recording and no daemon
listens), puts, deletes and liveliness tokens.  Everyone on the roster may declare subscribers
and liveliness subscribers on the fleet's keys and the replay's, and a session sends everything
under both to them (egress: zenoh needs egress rules for the remote subjects, our own
subscriber declarations included, or nothing flows).  A router forwards others' messages: it is
trusted like the fleet itself and enforces the same rules on what it receives.  Details:
docs/security.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable

if TYPE_CHECKING:
    from fleet.config import FleetConfig

ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]
LISTEN = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]


@dataclass(frozen=True)
class Role:
    """Who a fleet session speaks for: ``uav`` (name = the drone id), ``operator`` or
    ``router`` (name = the operator's or router's name)."""

    kind: str
    name: str

    @staticmethod
    def uav(n: int) -> "Role":
        return Role("uav", str(n))

    @staticmethod
    def operator(name: str) -> "Role":
        return Role("operator", name)

    @staticmethod
    def router(name: str) -> "Role":
        return Role("router", name)

    @property
    def cn(self) -> str:
        """The common name of this role's certificate."""
        return f"{self.kind}-{self.name}"


def _rule(rid: str, messages: list[str], flows: list[str], keys: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": flows, "permission": "allow",
            "key_exprs": keys}


def replay_fleet(fleet: str) -> str:
    """The fleet id under which a secured ``fleet``'s recordings are replayed: the one
    namespace besides the fleet's own that its access control opens, and only that one (a
    chunk of its own, so ``fleet/<fleet>-replay/**`` never meets ``fleet/<fleet>/**``)."""
    return f"{fleet}-replay"


def access_control(fleet: str, roster: Iterable[int], operators: Iterable[str] = (),
                   routers: Iterable[str] = ()) -> dict[str, Any]:
    """The ``access_control`` section shared by every session of ``fleet`` (pure)."""
    b = f"fleet/{fleet}"
    r = f"fleet/{replay_fleet(fleet)}"
    rules = [
        _rule("listen", LISTEN, ["ingress", "egress"], [f"{b}/**", f"{r}/**"]),
        _rule("send", ALL_MESSAGES, ["egress"], [f"{b}/**", f"{r}/**"]),
        _rule("ask", ["query"], ["ingress"], [f"{b}/zone/*/vote/*"]),
        _rule("view_query", ["query"], ["ingress"], [f"{b}/uav/*/view"]),
        _rule("command", ["put"], ["ingress"], [f"{b}/gcs/command/**"]),
        # an operator's replay: what `fleet gcs replay` says (states, telemetry, events,
        # answers, work, the drones' tokens), in a namespace no daemon listens to
        _rule("replay", ["put", "delete", "liveliness_token"], ["ingress"], [f"{r}/**"]),
        _rule("router_all", ALL_MESSAGES, ["ingress"], [f"{b}/**", f"{r}/**"]),
    ]
    subjects, policies = [], []
    for n in roster:
        rules.append(_rule(f"uav{n}_put", ["put"], ["ingress"], [
            f"{b}/uav/{n}/state", f"{b}/uav/{n}/telemetry", f"{b}/uav/{n}/event",
            f"{b}/uav/{n}/work", f"{b}/uav/{n}/ack", f"{b}/zone/*/lease/{n}",
            f"{b}/zone/*/held/{n}"]))
        rules.append(_rule(f"uav{n}_token", ["liveliness_token"], ["ingress"],
                           [f"{b}/alive/{n}", f"{b}/alive/{n}/worker"]))
        rules.append(_rule(f"uav{n}_answer", ["declare_queryable", "reply"], ["ingress"],
                           [f"{b}/zone/*/vote/{n}", f"{b}/uav/{n}/view"]))
        subjects.append({"id": f"uav{n}", "cert_common_names": [Role.uav(n).cn]})
        policies.append({"id": f"uav{n}", "subjects": [f"uav{n}"], "rules": [
            "listen", "send", "ask", "view_query", f"uav{n}_put", f"uav{n}_token",
            f"uav{n}_answer"]})
    ops = [Role.operator(o).cn for o in operators]
    if ops:
        subjects.append({"id": "operators", "cert_common_names": ops})
        policies.append({"id": "operators", "subjects": ["operators"],
                         "rules": ["listen", "send", "view_query", "command", "replay"]})
    rts = [Role.router(r).cn for r in routers]
    if rts:
        subjects.append({"id": "routers", "cert_common_names": rts})
        policies.append({"id": "routers", "subjects": ["routers"],
                         "rules": ["listen", "send", "router_all"]})
    used = {r for p in policies for r in p["rules"]}
    return {"enabled": True, "default_permission": "deny",
            "rules": [r for r in rules if r["id"] in used], "subjects": subjects,
            "policies": policies}


def tls_section(ca: str, cert: str, key: str) -> dict[str, Any]:
    """``transport/link/tls``: the fleet's CA, this process's certificate for both directions,
    mutual authentication.  Names are not checked against addresses (drones' addresses are not
    known when keys are made): the CA and the certificate's common name are the identity."""
    return {"root_ca_certificate": ca, "listen_private_key": key, "listen_certificate": cert,
            "connect_private_key": key, "connect_certificate": cert, "enable_mtls": True,
            "verify_name_on_connect": False}


def session_security(cfg: "FleetConfig", role: Role) -> dict[str, Any]:
    """zenoh config entries (key -> value) that secure ``role``'s fleet session; ``{}`` in
    plain mode.  Checks that the key files exist and are private."""
    from fleet.trust.files import identity_paths

    if cfg.security.mode == "plain":
        return {}
    ca, cert, key = identity_paths(cfg, role)
    return {"transport/link/tls": tls_section(str(ca), str(cert), str(key)),
            "access_control": access_control(cfg.fleet, cfg.roster, cfg.security.operators,
                                             cfg.security.routers)}
