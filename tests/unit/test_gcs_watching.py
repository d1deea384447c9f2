"""How a ground-station tool watches a replay from the fleet's own file (``--fleet``,
``-e/--connect``) and which replay ids and endpoints a secured fleet takes."""

from __future__ import annotations

import argparse

import msgspec
import pytest

from fleet import config
from fleet.errors import ConfigError
from fleet.gcs.replay import replay_id
from fleet.gcs.watching import watch_options, watching

PLAIN = config.local_fleet(2, 9200, fleet="f")
SECURED = config.secured(PLAIN, "keys", operators=["op"])


def test_the_watched_id_and_the_extra_endpoints():
    cfg, fleet = watching(PLAIN, None, [])
    assert (cfg, fleet) == (PLAIN, "f")
    cfg, fleet = watching(PLAIN, "anything-replay", ["tcp/127.0.0.1:7400"])
    assert fleet == "anything-replay" and cfg.fleet == "f"  # the session stays the file's
    assert cfg.gcs_session().connect == ["tcp/127.0.0.1:9200", "tcp/127.0.0.1:9201",
                                         "tcp/127.0.0.1:7400"]
    sited = msgspec.structs.replace(PLAIN, gcs=msgspec.structs.replace(
        PLAIN.gcs, connect=["tcp/10.0.0.1:7447"]))
    cfg, _ = watching(sited, None, ["tcp/127.0.0.1:7400"])
    assert cfg.gcs_session().connect == ["tcp/10.0.0.1:7447", "tcp/127.0.0.1:7400"]
    with pytest.raises(ConfigError, match="not a fleet id"):
        watching(PLAIN, "f/**", [])


def test_a_secured_fleet_watches_its_replay_only_and_over_tls():
    cfg, fleet = watching(SECURED, "f-replay", ["tls/127.0.0.1:7400"])
    assert fleet == "f-replay" and cfg.gcs_session().connect[-1] == "tls/127.0.0.1:7400"
    with pytest.raises(ConfigError, match=r"--fleet.*opens only its replay's namespace, "
                                          r"'f-replay'"):
        watching(SECURED, "g-replay", [])
    with pytest.raises(ConfigError, match=r"--connect.*secured \(tls mode\), use "
                                          r"tls/127.0.0.1:7400"):
        watching(SECURED, "f-replay", ["tcp/127.0.0.1:7400"])


def test_the_replay_id():
    assert replay_id(PLAIN, "f", None) == "f-replay"
    assert replay_id(PLAIN, "g", None) == "g-replay"  # a recording of another fleet
    assert replay_id(PLAIN, "f", "mine") == "mine"
    assert replay_id(SECURED, "g", None) == "f-replay"  # the only one the ACL opens
    assert replay_id(SECURED, "f", "f-replay") == "f-replay"
    with pytest.raises(ConfigError, match=r"--as-fleet.*goes under 'f-replay'"):
        replay_id(SECURED, "f", "mine")


def test_every_watching_tool_takes_the_same_options():
    from fleet import cli

    parser = argparse.ArgumentParser()
    watch_options(parser)
    assert vars(parser.parse_args(["--fleet", "f-replay", "-e", "tls/a:1", "--connect",
                                   "tls/b:2"])) == {"fleet": "f-replay",
                                                    "connect": ["tls/a:1", "tls/b:2"]}
    for tool in ("watch", "snapshot", "record", "serve"):
        argv = ["gcs", tool, "-c", "x.toml", "--fleet", "f-replay", "-e", "tls/a:1",
                *(["--out", "o.mcap"] if tool == "record" else [])]
        args = cli.build_parser(argv).parse_args(argv)
        assert (args.fleet, args.connect) == ("f-replay", ["tls/a:1"]), tool
