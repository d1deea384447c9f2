"""The fleet files under deploy/ load, and zenoh accepts the session config of every drone, the
ground station and every router they describe (issue 16: a WiFi field, two sites)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fleet import config
from fleet.peer import zconf
from fleet.peer.router import router_config
from fleet.trust.files import default_operator
from fleet.trust.zsec import Role

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def load(name: str, tmp: Path) -> config.FleetConfig:
    """A deploy file as a drone loads it: a tls one with keys made by `fleet keys` (in ``tmp``
    instead of /etc/fleet/keys)."""
    from fleet import cli

    text = (DEPLOY / name).read_text()
    if 'keys_dir = "/etc/fleet/keys"' not in text:
        return config.load(DEPLOY / name)
    keys = tmp / "keys"
    path = tmp / name
    path.write_text(text.replace('keys_dir = "/etc/fleet/keys"', f'keys_dir = "{keys}"'))
    assert cli.main(["keys", "init", "-c", str(path), "--out", str(keys)]) == 0
    assert cli.main(["keys", "issue", "-c", str(path), "--out", str(keys), "--all"]) == 0
    return config.load(path)


@pytest.mark.parametrize("name", ["local.toml", "field-wifi.toml", "two-sites.toml",
                                  "local-routers.toml"])
def test_every_session_of_a_deploy_file(name, tmp_path):
    cfg = load(name, tmp_path)
    for u in cfg.roster:
        z = zconf.session_config(cfg, Role.uav(u), cfg.uav_session(u))
        assert json.loads(z.get_json("transport/link/tx/lease")) == cfg.zenoh.lease_ms
    zconf.session_config(cfg, default_operator(cfg), cfg.gcs_session())
    for r in cfg.router:
        assert json.loads(router_config(cfg, r.name).get_json("mode")) == "router"


def test_the_wifi_field_scouts_on_the_wireless_interface_with_tls(tmp_path):
    cfg = load("field-wifi.toml", tmp_path)
    z = zconf.session_config(cfg, Role.uav(1), cfg.uav_session(1))
    assert json.loads(z.get_json("scouting/multicast/enabled")) is True
    assert json.loads(z.get_json("scouting/multicast/interface")) == "wlan0"
    assert json.loads(z.get_json("transport/link/tls/enable_mtls")) is True
    assert cfg.zenoh.lease_ms == 2000
    assert all(ep.startswith("tls/") for u in cfg.uav for ep in u.listen)


def test_two_sites_drones_are_clients_of_their_router(tmp_path):
    cfg = load("two-sites.toml", tmp_path)
    assert {u: cfg.uav_session(u).connect[0] for u in cfg.roster} == {
        1: "tls/10.1.0.254:7447", 2: "tls/10.1.0.254:7447", 3: "tls/10.1.0.254:7447",
        4: "tls/10.2.0.254:7447", 5: "tls/10.2.0.254:7447", 6: "tls/10.2.0.254:7447"}
    assert {cfg.uav_session(u).mode for u in cfg.roster} == {"client"}
    assert cfg.gcs_session().connect == ["tls/10.1.0.254:7447"]
