"""`fleet gcs command VERB`: the operator's command reaches the workers through their daemons,
joined as the fleet file says (here through a router, as in a two-site field); a drone that is
not up makes it exit 1 and say so."""

from __future__ import annotations

import json

import msgspec
import pytest

from fleet import config
from fleet.peer.local import LocalClient
from tests import lease_check as lc
from tests.fleetfile import make
from tests.ports import free_port
from tests.procs import run_fleet, wait_until

pytestmark = pytest.mark.system


def test_start_reaches_every_worker_through_a_router(tmp_path, fleet):
    cfg, _ = make(tmp_path, 3)
    ep = f"tcp/127.0.0.1:{free_port()}"
    cfg = msgspec.structs.replace(
        cfg, uav=[msgspec.structs.replace(u, listen=[], connect=[], site="a") for u in cfg.uav],
        site=[config.Site(name="a", connect=[ep])], router=[config.Router(name="r", listen=[ep])],
        gcs=config.Gcs(site="a"))
    path = tmp_path / "r.toml"
    path.write_text(config.dumps(cfg))
    router = fleet.start("router", ["router", "--config", str(path), "--name", "r"])
    wait_until(lambda: " up (zid" in router.log(), 20, "the router up")
    for u in cfg.roster[:2]:
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    lc.wait_mesh(cfg, uavs=[1, 2], timeout_s=20)
    workers = {u: LocalClient(cfg.local_endpoint(u)) for u in (1, 2)}
    try:

        r = run_fleet(["gcs", "command", "--config", str(path), "start", "--uav", "1",
                       "--operator", "test"], timeout_s=30)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout) == {"verb": "start", "uav": 1, "sent_to": [1],
                                        "unreachable": []}
        wait_until(lambda: any(c.verb == "start" for c in workers[1].commands), 10,
                   "drone 1's worker gets start")
        cmd = next(c for c in workers[1].commands if c.verb == "start")
        assert cmd.uav == 1 and cmd.operator == "test"

        r = run_fleet(["gcs", "command", "--config", str(path), "go_home", "--wait", "2"],
                      timeout_s=30)  # drone 3 never started
        assert r.returncode == 1 and json.loads(r.stdout)["unreachable"] == [3], r.stdout
        assert json.loads(r.stdout)["sent_to"] == [1, 2]
        wait_until(lambda: all(any(c.verb == "go_home" for c in w.commands)
                               for w in workers.values()), 10, "both workers get go_home")
    finally:
        for w in workers.values():
            w.close()
