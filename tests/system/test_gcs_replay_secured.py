"""A replay beside a live SECURED fleet, watched from the fleet's own file (issues 13 and 14).

Two ``fleet peer`` processes on fresh keys (mutual TLS, the roster's access control), a
``fleet gcs record`` of them, then ``fleet gcs replay`` of that recording on the operator's
certificate, listening on a ``tls/`` endpoint, with ``fleet gcs record --fleet s-replay -e``
and ``fleet gcs snapshot --fleet s-replay -e`` watching it through the same fleet file.  The
watchers get the replayed states, telemetry and tokens as recorded; the live daemons' views
(members, states, counters, zones) do not change.  Last, the operator's certificate is shown
still refused on the live drones' keys: its forged state, telemetry and token never reach a
daemon, while its control (junk on a command key, which it may put) is counted.
"""

from __future__ import annotations

import json
import time

import pytest

from fleet.wire import messages as m
from fleet.gcs import mcapio
from fleet.keys import Keys
from fleet.mavlink.state import CompactState, StateEncoder
from fleet.trust.files import signing_keys
from fleet.trust.zsec import Role
from tests import trust_sessions as ts
from tests.fleetfile import OPERATOR, make
from tests.ports import free_port
from tests.procs import run_fleet
from tests.replays import NOT_REPLAYED, recorder_stats, sequence, wait_recorded
from tests.system.test_trust import summary, views
from tests.wait import wait_for

pytestmark = pytest.mark.system


@pytest.mark.timeout(90)
def test_a_replay_of_a_secured_fleet_is_watched_from_its_own_file_and_the_live_fleet_unchanged(
        tmp_path, fleet):
    t_start = time.monotonic()
    cfg, path = make(tmp_path, 2, fleet="s")
    k = Keys(cfg.fleet)
    for u in cfg.roster:
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    recording = tmp_path / "live.mcap"
    recorder = fleet.start("recorder", ["gcs", "record", "--config", str(path), "--out",
                                        str(recording)])
    gcs = ts.member(cfg, Role.operator(OPERATOR))
    try:
        heard: list[str] = []
        sub = gcs.declare_subscriber(k.uav_all("state"), lambda s: heard.append(str(s.key_expr)))
        wait_for(lambda: len(vs := views(gcs, k, 2, strict=False, wait_s=1.0)) == 2 and all(
            mv.status == "alive" for v in vs.values() for mv in v.members), 30,
            "both daemons see both drones alive")
        t_rec = time.monotonic()  # a few seconds of the live fleet, both drones heard
        wait_for(lambda: all(heard.count(k.uav(u, "state")) >= 30 for u in cfg.roster)
                 and time.monotonic() - t_rec >= 3.0, 15, "three seconds of states")
        print(f"live fleet up and recorded: {time.monotonic() - t_start:.1f} s")
        sub.undeclare()
        assert recorder.stop(10) == 0, recorder.log()
        rec = mcapio.read(str(recording))
        assert rec.complete and rec.fleet == "s"
        recorded_states = {u: rec_states for u in cfg.roster if (rec_states := [
            x.json()["state_name"] for x in rec.messages if x.topic == f"/uav/{u}/state"])}
        assert set(recorded_states) == {1, 2}, rec.topics()
        before = {u: summary(v) for u, v in views(gcs, k, 2).items()}
        assert all(not s["bad_input"] for s in before.values()), before

        # the replay beside the live fleet, and its watchers, all from the one fleet file
        endpoint = f"tls/127.0.0.1:{free_port()}"
        copy = tmp_path / "replayed.mcap"
        t0 = time.monotonic()
        speed = 0.5  # room for the snapshot below to start while the replay runs
        replay = fleet.start("replay", ["gcs", "replay", str(recording), "--config", str(path),
                                        "-l", endpoint, "--speed", str(speed), "--wait-s", "20"])
        watcher = fleet.start("replay-recorder", [
            "gcs", "record", "--config", str(path), "--fleet", "s-replay", "-e", endpoint,
            "--out", str(copy)])
        # the replay starts once the watcher subscribes; then the map's and watch's observer
        wait_for(lambda: "replaying" in replay.log(), 25, "the replay started")
        snap = run_fleet(["gcs", "snapshot", "--config", str(path), "--fleet", "s-replay",
                          "-e", endpoint, "--json", "--wait", "5"], timeout_s=30)
        assert snap.returncode == 0, snap.stderr
        seen = json.loads(snap.stdout)
        assert replay.p.wait(30) == 0, replay.log()
        result = json.loads([ln for ln in replay.log().splitlines()
                             if ln.startswith('{"replayed"')][-1])
        print(f"replay and its watchers: {time.monotonic() - t0:.1f} s, {result}")
        assert result["replay_s"] < result["expected_s"] + 0.5, result
        assert result["as_fleet"] == "s-replay"
        assert not set(result["published"]) & set(NOT_REPLAYED), result
        assert seen["fleet"] == "s-replay", seen
        drones = {d["uav"]: d for d in seen["drones"]}
        for u in cfg.roster:
            assert drones[u]["status"] == "alive", drones
            assert drones[u]["state"].lower() in {s.lower() for s in recorded_states[u]}, (
                drones[u], recorded_states[u][-1])
        assert seen["gcs_bad_input"] == {}, seen["gcs_bad_input"]

        wait_recorded(str(copy), rec)
        assert watcher.stop(10) == 0, watcher.log()
        stats = recorder_stats(watcher)
        assert stats["dropped"] == 0 and stats["undecodable"] == 0, stats
        got = mcapio.read(str(copy))
        assert got.fleet == "s-replay"
        for topic in rec.topics():
            kind = next(x.kind for x in rec.messages if x.topic == topic)
            if kind in NOT_REPLAYED:
                assert topic not in got.topics(), topic
                continue
            want, have = sequence(rec.messages, topic), sequence(got.messages, topic)
            if kind == "alive":  # the replay's end withdraws the tokens still declared
                assert have[:len(want)] == want and not any(
                    a for _, _, a in have[len(want):]), (want, have)
                continue
            assert have == want, (topic, len(want), len(have))
        for u in cfg.roster:  # (what the recorder heard of the live fleet: at least a second)
            assert got.topics().get(f"/uav/{u}/state", 0) >= 10, got.topics()

        after = {u: summary(v) for u, v in views(gcs, k, 2).items()}
        assert after == before, (before, after)  # members, states, counters, zones

        # the operator's certificate on the live drones' keys: still refused by the daemons
        frame = StateEncoder(1, signing_keys(cfg)[1], time.time()).encode(
            CompactState(1, int(m.MissionState.DROP), 22.3, 39.1, 3.0), time.time())
        token = gcs.liveliness().declare_token(k.alive(1) + "/worker")
        for _ in range(3):
            gcs.put(k.uav(1, "state"), frame)
            gcs.put(k.uav(1, "telemetry"), b"FORGED by the operator")
            gcs.put(k.uav(2, "event"), b"FORGED by the operator")
            time.sleep(0.05)
        gcs.put(k.command("resume"), b"control: junk command from the operator")
        wait_for(lambda: all(v.bad_input.get("command/wrong_schema")
                             for v in views(gcs, k, 2).values()), 5,
                 "the control is counted by both drones")
        token.undeclare()
        for u, v in views(gcs, k, 2).items():
            s = summary(v)
            assert set(s["bad_input"]) == {"command/wrong_schema"}, (u, s["bad_input"])
            assert s["members"] == before[u]["members"], (u, s["members"])
    finally:
        gcs.close()
