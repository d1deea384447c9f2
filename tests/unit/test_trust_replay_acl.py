"""The replay namespace in the roster's access control: an operator may put, delete and declare
tokens under ``fleet/<fleet>-replay/**`` (where ``fleet gcs replay`` republishes), everyone may
listen there, and nothing of what an operator may do on the live fleet's keys is widened.

The rules are read the way zenoh reads them: a message of a kind, on a flow, from a subject
(the certificate's common name) passes when one of the subject's policy's rules names that kind
and flow and has a key expression that includes the message's key (default deny)."""

from __future__ import annotations

import pytest
import zenoh

from fleet.trust.zsec import Role, access_control, replay_fleet

ACL = access_control("f", [1, 2], ["alice"], ["west"])
OPERATOR, DRONE1, ROUTER = Role.operator("alice").cn, Role.uav(1).cn, Role.router("west").cn
LIVE = ["fleet/f/uav/1/state", "fleet/f/uav/2/telemetry", "fleet/f/uav/1/event",
        "fleet/f/uav/1/work", "fleet/f/uav/1/ack", "fleet/f/zone/drop/lease/1",
        "fleet/f/zone/drop/held/2", "fleet/f/alive/1", "fleet/f/alive/1/worker"]
REPLAY = ["fleet/f-replay/uav/1/state", "fleet/f-replay/uav/2/telemetry",
          "fleet/f-replay/uav/1/event", "fleet/f-replay/uav/1/ack", "fleet/f-replay/uav/1/work",
          "fleet/f-replay/alive/1", "fleet/f-replay/alive/2/worker"]


def allowed(cn: str, message: str, flow: str, key: str, acl=ACL) -> bool:
    subjects = {s["id"] for s in acl["subjects"] if cn in s["cert_common_names"]}
    rules = {r["id"]: r for r in acl["rules"]}
    names = {n for p in acl["policies"] if set(p["subjects"]) & subjects for n in p["rules"]}
    return any(message in rules[n]["messages"] and flow in rules[n]["flows"] and any(
        zenoh.KeyExpr(k).includes(zenoh.KeyExpr(key)) for k in rules[n]["key_exprs"])
        for n in names)


def test_the_replay_namespace_is_a_chunk_of_its_own():
    assert replay_fleet("f") == "f-replay"
    replay, live = zenoh.KeyExpr("fleet/f-replay/**"), zenoh.KeyExpr("fleet/f/**")
    assert not replay.intersects(live)


@pytest.mark.parametrize("message", ["put", "delete", "liveliness_token"])
def test_an_operator_may_replay_under_the_replay_namespace_only(message):
    for key in REPLAY:
        assert allowed(OPERATOR, message, "ingress", key), (message, key)
    for key in LIVE:  # the live fleet's keys: as before, refused
        assert not allowed(OPERATOR, message, "ingress", key), (message, key)
    # a replay of a replay, another fleet's replay: not opened
    for key in ("fleet/f-replay-replay/uav/1/state", "fleet/g-replay/uav/1/state",
                "fleet/f-replay2/alive/1"):
        assert not allowed(OPERATOR, message, "ingress", key), (message, key)


def test_what_an_operator_may_say_on_the_live_keys_is_unchanged():
    says = ("put", "delete", "query", "reply", "declare_queryable", "liveliness_token")
    keys = LIVE + ["fleet/f/gcs/command/hold", "fleet/f/gcs/command/zone/clear",
                   "fleet/f/uav/1/view", "fleet/f/zone/drop/vote/1"]
    live = {m: [k for k in keys if allowed(OPERATOR, m, "ingress", k)] for m in says}
    assert live == {"put": ["fleet/f/gcs/command/hold", "fleet/f/gcs/command/zone/clear"],
                    "delete": [], "query": ["fleet/f/uav/1/view"], "reply": [],
                    "declare_queryable": [], "liveliness_token": []}, live


def test_drones_get_nothing_to_say_in_the_replay_namespace():
    for message in ("put", "delete", "liveliness_token", "reply", "declare_queryable"):
        for key in REPLAY:
            assert not allowed(DRONE1, message, "ingress", key), (message, key)
    pol = {p["id"]: p["rules"] for p in ACL["policies"]}
    assert "replay" in pol["operators"] and all(
        "replay" not in pol[f"uav{n}"] for n in (1, 2))


def test_everyone_hears_the_replay_and_a_router_forwards_it():
    for cn in (OPERATOR, DRONE1, ROUTER):
        for message in ("declare_subscriber", "declare_liveliness_subscriber",
                        "liveliness_query"):
            assert allowed(cn, message, "ingress", "fleet/f-replay/**"), (cn, message)
            assert allowed(cn, message, "egress", "fleet/f-replay/**"), (cn, message)
        for key in REPLAY:  # a session sends the replay's messages to the roster's subjects
            assert allowed(cn, "put", "egress", key), (cn, key)
    for key in REPLAY:
        assert allowed(ROUTER, "put", "ingress", key), key
        assert allowed(ROUTER, "liveliness_token", "ingress", key), key


def test_a_fleet_without_operators_opens_no_replay_puts():
    acl = access_control("f", [1, 2])
    assert "replay" not in {r["id"] for r in acl["rules"]}
    assert not allowed(DRONE1, "put", "ingress", REPLAY[0], acl)
