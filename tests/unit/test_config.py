from pathlib import Path

import pytest

from fleet import config
from fleet.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_local_toml_is_a_three_drone_loopback_fleet():
    cfg = config.load(ROOT / "deploy/local.toml")
    assert cfg.roster == [1, 2, 3]
    assert cfg.zenoh.multicast_scouting is False
    assert cfg.zenoh.lease_ms == 2000
    for u in cfg.uav:
        for ep in u.listen + u.connect:
            assert ep.startswith("tcp/127.0.0.1:")
    assert len(cfg.signing_key()) == 32


def test_round_trip_through_toml(tmp_path):
    cfg = config.local_fleet(4, 9000, key_hex="ab" * 32)
    assert config.parse(config.dumps(cfg)) == cfg


@pytest.mark.parametrize("edit, path, words", [
    (("id = 2", 'id = "two"'), "$.uav[1].id", "Expected `int`, got `str`"),
    (("lease_ms = 2000", "lease_ms = 10"), "$.zenoh.lease_ms", ">= 500"),
    (("[rates]", "[rates]\nbogus = 1"), "$.rates", "unknown field `bogus`"),
    (("id = 3", "id = 1"), "$.uav", "duplicate drone ids"),
    (('mode = "peer"', 'mode = "router"'), "$.zenoh.mode", "expected 'peer' or 'client'"),
    (('fleet = "local"', 'fleet = "no spaces"'), "$.fleet", "Expected `str` matching regex"),
    (("enter_margin_s = 1.0", "enter_margin_s = 2.9"), "$.lease", "exit_lead_s < min_enter_s"),
])
def test_bad_file_names_the_field(edit, path, words):
    text = (ROOT / "deploy/local.toml").read_text()
    assert edit[0] in text
    with pytest.raises(ConfigError) as e:
        config.parse(text.replace(edit[0], edit[1], 1), "x.toml")
    msg = str(e.value)
    assert f"`{path}`" in msg and words in msg and msg.startswith("x.toml: ")


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        config.parse("fleet = = 1")
    with pytest.raises(ConfigError, match="cannot read fleet file"):
        config.load(tmp_path / "nope.toml")


def test_unknown_uav_and_bad_key():
    cfg = config.local_fleet(2, 9000, key_hex="zz" * 32)
    with pytest.raises(ConfigError, match=r"drone 7 is not in the roster \(ids: 1, 2\)"):
        cfg.member(7)
    with pytest.raises(ConfigError, match="64 hex digits"):
        cfg.signing_key()
