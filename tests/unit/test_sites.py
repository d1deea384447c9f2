"""Sites and routers in the fleet file (fleet/sites.py): how each session joins, and clear
errors for a file whose names do not match."""

from __future__ import annotations

import pytest

from fleet import config, sites
from fleet.errors import ConfigError
from fleet.peer.router import router_config

TWO_SITES = '''
fleet = "two"
[security]
mode = "plain"
signing_key_hex = "5d0c8e5bd2b4a7c1e6f3a9081b7d4c2e9f6a3b5c8d1e4f7a0b3c6d9e2f5a8b1c"
[[site]]
name = "north"
connect = ["tcp/10.1.0.254:7447"]
[[site]]
name = "south"
mode = "peer"
connect = ["tcp/10.2.0.254:7447"]
[[router]]
name = "rn"
listen = ["tcp/10.1.0.254:7447", "tcp/10.9.0.1:7448"]
[[router]]
name = "rs"
listen = ["tcp/10.2.0.254:7447"]
connect = ["tcp/10.9.0.1:7448"]
[gcs]
site = "north"
[[uav]]
id = 1
site = "north"
listen = ["tcp/10.1.0.1:7447"]
[[uav]]
id = 2
site = "south"
listen = ["tcp/10.2.0.2:7447"]
[[uav]]
id = 3
listen = ["tcp/10.3.0.3:7447"]
'''


def test_sessions_through_site_routers():
    cfg = config.parse(TWO_SITES)
    assert cfg.uav_session(1) == config.Session("client", [], ["tcp/10.1.0.254:7447"])
    assert cfg.uav_session(2) == config.Session("peer", ["tcp/10.2.0.2:7447"],
                                                ["tcp/10.2.0.254:7447"])
    assert cfg.uav_session(3) == config.Session("peer", ["tcp/10.3.0.3:7447"], [])
    assert cfg.gcs_session() == config.Session("client", [], ["tcp/10.1.0.254:7447"])
    assert config.parse(config.dumps(cfg)) == cfg


def test_a_fleet_without_sites_is_the_mesh_it_was():
    cfg = config.local_fleet(3, 17000)
    assert cfg.gcs_session().connect == [f"tcp/127.0.0.1:{17000 + i}" for i in range(3)]
    assert cfg.uav_session(3).connect == ["tcp/127.0.0.1:17000", "tcp/127.0.0.1:17001"]


@pytest.mark.parametrize("edit, path, words", [
    (('site = "south"', 'site = "west"'), "$.uav[1].site", "no site named 'west'"),
    (('[gcs]\nsite = "north"', '[gcs]\nsite = "east"'), "$.gcs.site", "no site named 'east'"),
    (('mode = "peer"', 'mode = "router"'), "$.site[1].mode", "expected 'client' or 'peer'"),
    (('name = "rs"', 'name = "rn"'), "$.router", "must be unique"),
    (('connect = ["tcp/10.9.0.1:7448"]', 'connect = ["10.9.0.1"]'), "$.router[1]",
     "not proto/address"),
])
def test_bad_sites_name_the_field(edit, path, words):
    with pytest.raises(ConfigError) as e:
        config.parse(TWO_SITES.replace(*edit), "two.toml")
    assert f"bad config at `{path}`" in str(e.value) and words in str(e.value)


def test_router_config_is_router_mode_with_the_fleet_lease():
    import json

    cfg = config.parse(TWO_SITES)
    z = router_config(cfg, "rs")
    assert json.loads(z.get_json("mode")) == "router"
    assert json.loads(z.get_json("listen/endpoints")) == ["tcp/10.2.0.254:7447"]
    assert json.loads(z.get_json("connect/endpoints")) == ["tcp/10.9.0.1:7448"]
    assert json.loads(z.get_json("transport/link/tx/lease")) == cfg.zenoh.lease_ms
    with pytest.raises(ConfigError, match="no router named 'rw'"):
        router_config(cfg, "rw")


def test_a_router_passes_the_far_sites_states_at_its_remote_rate():
    import json

    cfg = config.parse(TWO_SITES.replace(
        'name = "rs"', 'name = "rs"\nremote_state_hz = 2.0\nremote_telemetry_hz = 0.5'))
    assert sites.served_by(cfg, "rn") == [1] and sites.served_by(cfg, "rs") == [2]
    assert sites.downsampling(cfg, "rn", lambda u, t: f"{u}/{t}") == []  # rn passes all
    z = router_config(cfg, "rs")
    (item,) = json.loads(z.get_json("downsampling"))
    assert item["flows"] == ["ingress"] and item["messages"] == ["put"]
    # one rule per far drone and stream (zenoh keeps one rate per rule), its own drone alone
    assert item["rules"] == [{"key_expr": "fleet/two/uav/1/state", "freq": 2.0},
                             {"key_expr": "fleet/two/uav/3/state", "freq": 2.0},
                             {"key_expr": "fleet/two/uav/1/telemetry", "freq": 0.5},
                             {"key_expr": "fleet/two/uav/3/telemetry", "freq": 0.5}]


@pytest.mark.parametrize("hz", ["-1.0", "0.5", "1.0"])
def test_a_remote_state_rate_that_would_show_far_drones_stale_is_refused(hz):
    text = TWO_SITES.replace('name = "rs"', f'name = "rs"\nremote_state_hz = {hz}')
    with pytest.raises(ConfigError, match=r"\$.router\[1\].remote_state_hz"):
        config.parse(text)


def test_each_session_counts_the_links_it_can_hold():
    """zenoh's receiving threads are sized by these (fleet.peer.zconf.runtime_env): a client
    drone holds one link to its router, not one per drone of the fleet."""
    cfg = config.parse(TWO_SITES)
    assert sites.uav_links(cfg, 1) == 1  # a client of the north router
    assert sites.uav_links(cfg, 2) == 1  # a peer of the south site: its router, no other drone
    assert sites.uav_links(cfg, 3) == 2  # no site: the mesh, the two others
    assert sites.gcs_links(cfg) == 1
    assert sites.gcs_links(config.local_fleet(5, 17000)) == 5
