"""`fleet gcs bridge` serves the live fleet over the Foxglove WebSocket protocol: a small client
(the public protocol, with the `websockets` package) subscribes to a drone's location channel
(``foxglove.LocationFix``) and receives its positions as the drone moves."""

from __future__ import annotations

import json
import struct
import subprocess
import time

import pytest

from fleet.wire import messages as m
from fleet.peer.local import LocalClient
from tests.fleetfile import make
from tests.procs import FLEET, snapshot, statuses
from tests.wait import wait_for

pytestmark = pytest.mark.system
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _ws_url(proc: subprocess.Popen, timeout_s: float) -> str:
    def address() -> str | None:
        line = proc.stdout.readline()
        assert line or proc.poll() is None, "the bridge ended without printing its address"
        return json.loads(line)["bridge"] if line.startswith('{"bridge"') else None
    return wait_for(address, timeout_s, "the bridge's address", every_s=0.0)


def _fixes(url: str, report, n: int, timeout_s: float) -> list[dict]:
    """Connect, subscribe to ``/uav/1/location`` (again, whenever it is advertised anew) and
    collect up to ``n`` fixes within ``timeout_s``, calling ``report`` before every read."""
    from websockets.sync.client import connect

    fixes: list[dict] = []
    with connect(url, subprotocols=SUBPROTOCOLS, open_timeout=10) as ws:
        subs: dict[int, int] = {}  # subscription id -> channel id

        def step() -> bool:
            report()
            try:
                msg = ws.recv(timeout=0.2)
            except TimeoutError:
                return False
            if isinstance(msg, str):
                d = json.loads(msg)
                for c in d.get("channels", []) if d.get("op") == "advertise" else []:
                    if c["topic"] == "/uav/1/location" and c["id"] not in subs.values():
                        assert c["schemaName"] == "foxglove.LocationFix", c
                        assert c["encoding"] == "json", c
                        sub = 7 + len(subs)
                        subs[sub] = c["id"]
                        ws.send(json.dumps({"op": "subscribe",
                                            "subscriptions": [{"id": sub, "channelId": c["id"]}]}))
            elif msg[0] == 0x01:
                sub_id, _log_ns = struct.unpack_from("<IQ", msg, 1)
                assert sub_id in subs, (sub_id, subs)
                fixes.append(json.loads(msg[13:]))
            return len(fixes) >= n
        try:
            wait_for(step, timeout_s, f"{n} location fixes", every_s=0.0)
        except AssertionError:
            pass  # the caller judges what came
    return fixes


@pytest.mark.timeout(90)
def test_a_foxglove_client_receives_a_drones_positions(tmp_path, fleet):
    cfg, path = make(tmp_path, 2)
    for u in cfg.roster:
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    wait_for(lambda: set(statuses(snapshot(path)).values()) == {"alive"}, 20, "fleet alive")
    bridge = subprocess.Popen(FLEET + ["gcs", "bridge", "--config", str(path), "--port", "0"],
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        url = _ws_url(bridge, 30)
        assert url.startswith("ws://127.0.0.1:")
        with LocalClient(cfg.local_endpoint(1)) as worker:
            lat = [22.3001]

            def report():
                lat[0] += 1e-5
                worker.put_report(m.WorkerReport(stamp_s=time.time(), state=m.MissionState.SEARCH,
                                                 lat_deg=lat[0], lon_deg=39.1, alt_m=13.0))

            fixes: list[dict] = []
            for attempt in range(2):  # a second connection if the first one's subscription
                # found no channel (the server once answered "unknown channel" to an id it had
                # just advertised): what is checked is that a client receives the positions
                fixes = _fixes(url, report, 5, 12.0 if attempt == 0 else 15.0)
                if len(fixes) >= 5:
                    break
        assert len(fixes) >= 5, fixes
        lats = [f["latitude"] for f in fixes]
        assert len(set(lats)) >= 3 and all(22.30 < x < 22.31 for x in lats), lats
        assert all(f["longitude"] == pytest.approx(39.1) for f in fixes)
        assert fixes[-1]["frame_id"] == "uav1"
    finally:
        bridge.terminate()
        try:
            bridge.wait(15)
        except subprocess.TimeoutExpired:
            bridge.kill()
            bridge.wait(5)
        bridge.stdout.close()
