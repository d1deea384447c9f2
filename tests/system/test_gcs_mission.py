"""The operator's ground station on one short simulated mission (shared by the tests of this
module, which run in order): the simulator, two ``fleet peer`` and two ``fleet worker
--wait-start`` processes, ``fleet gcs record`` from the start.

1. commands with answers: the workers stay on the ground until ``start --all``; ``hold`` holds
   a flying drone and ``resume`` resumes it (their state shows it); the same command id sent
   again is answered as a duplicate and not applied again; a command to a drone whose daemon
   was killed exits non-zero naming it;
2. the recording opens with the ``mcap`` reader, has a schema on every channel, and holds as
   many messages per channel as the daemons say they sent, the recorder dropping none;
3. a recording cut off by SIGKILL opens and holds all but about the last second;
4. a replay beside the live fleet reproduces each channel's sequence with its timing within
   10 % and changes nothing in the live fleet;
5. plots of the recording are written, none of them blank.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from fleet.sim.process import free_udp_block
from tests.procs import FLEET, Fleet, run_fleet, snapshot
from tests.replays import NOT_REPLAYED, recorder_stats, sequence, wait_recorded
from tests.system.mission_files import files
from tests.wait import wait_for

pytestmark = pytest.mark.system
FLYING = {"search", "picking", "go_to_drop", "waiting_to_drop", "drop"}


@pytest.fixture(scope="module")
def ctx(tmp_path_factory, request):
    tmp = tmp_path_factory.mktemp("gcs")
    path, field = files(tmp, n=2)
    fleet = Fleet(tmp)
    c = SimpleNamespace(tmp=tmp, path=path, field=field, fleet=fleet,
                        recording=tmp / "mission.mcap")
    failed = request.session.testsfailed
    c.recorder = fleet.start("recorder", ["gcs", "record", "--config", str(path), "--out",
                                          str(c.recording)])
    pty = tmp / "pty"
    world_port = free_udp_block(1)
    sim = fleet.start("sim", ["sim", "world", "--config", str(path), "--field", str(field),
                              "--discs", "2", "--seed", "3", "--world-port", str(world_port),
                              "--base-port-in", str(free_udp_block(2)), "--gripper-pty-dir",
                              str(pty), "--gust-m-s2", "0"])
    try:
        wait_for(lambda: "ready" in sim.log(), 30, "the simulator ready")
        for u in (1, 2):
            fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
        for u in (1, 2):  # each drone's camera, rendered by the simulator's side
            fleet.start(f"camera{u}", ["sim", "camera", "--uav", str(u), "--world-port",
                                       str(world_port), "--socket", str(tmp / f"cam{u}.sock"),
                                       "--seed", "3"])
        for k, u in enumerate((1, 2)):
            fleet.start(f"worker{u}", ["worker", "--config", str(path), "--uav", str(u),
                                       "--field", str(field), "--camera",
                                       f"sim:{tmp / f'cam{u}.sock'}", "--gripper",
                                       f"{pty}/gripper-{k}", "--wait-start"])
        yield c
    finally:
        fleet.stop_all()
        if request.session.testsfailed > failed:
            print(fleet.dump_logs())


def command(path, *args: str, deadline_s: float = 3.0) -> tuple[int, dict, str]:
    r = run_fleet(["gcs", "command", *args, "--config", str(path), "--json", "--deadline",
                   str(deadline_s)], timeout_s=deadline_s + 20)
    return r.returncode, (json.loads(r.stdout) if r.stdout.strip() else {}), r.stderr


def drones(path) -> dict[int, dict]:
    return {d["uav"]: d for d in snapshot(path)["drones"]}


def states(path) -> dict[int, str]:
    return {u: d["state"] for u, d in drones(path).items()}


@pytest.mark.timeout(240)
def test_commands_are_answered_applied_once_and_acted_on(ctx):
    path = ctx.path
    wait_for(lambda: states(path) == {1: "idle", 2: "idle"}, 90, "both workers waiting")

    # waiting for start: other commands are not applicable, and nobody takes off
    rc, out, err = command(path, "hold", "--uav", "1")
    assert rc == 0 and out["answers"]["1"]["result"] == "not_applicable", (out, err)
    assert out["answers"]["1"]["why"] == "waiting for start"
    # on the ground now; and nothing started them before the start below: it is accepted
    # by both (a drone already started answers "already started")
    ground = drones(path)
    assert {u: d["state"] for u, d in ground.items()} == {1: "idle", 2: "idle"}
    # on the ground (a takeoff climbs 3 m; the estimate itself wanders by tenths of a metre)
    assert all(d["alt_m"] is not None and d["alt_m"] < 11.5 for d in ground.values()), ground

    rc, out, err = command(path, "start", "--all")
    assert rc == 0, (out, err)
    assert {u: a["result"] for u, a in out["answers"].items()} == {"1": "accepted",
                                                                   "2": "accepted"}, out
    wait_for(lambda: set(states(path).values()) <= FLYING, 60, "both drones flying")
    rc, out, _ = command(path, "start", "--uav", "2")
    assert rc == 0 and out["answers"]["2"]["result"] == "not_applicable", out

    rc, held, err = command(path, "hold", "--uav", "1")
    assert rc == 0 and held["answers"]["1"]["result"] == "accepted", (held, err)
    wait_for(lambda: states(path)[1] == "hold", 5, "drone 1 holding")
    assert states(path)[2] in FLYING  # only the addressed drone holds
    rc, out, _ = command(path, "resume", "--uav", "1")
    assert rc == 0 and out["answers"]["1"]["result"] == "accepted", out
    wait_for(lambda: states(path)[1] in FLYING, 5, "drone 1 resumed")

    # the same hold arriving again (same id) is answered, not applied again
    rc, again, _ = command(path, "hold", "--uav", "1", "--cmd-id", held["cmd_id"],
                           "--repeat", "2")
    assert rc == 0 and again["answers"]["1"]["duplicate"] is True, again
    assert again["answers"]["1"]["result"] == "accepted"  # the first copy's answer
    # not applied: a resume after it (commands are handled in order) finds drone 1 not holding
    rc, out, _ = command(path, "resume", "--uav", "1")
    assert rc == 0 and out["answers"]["1"]["result"] == "not_applicable", (
        "a duplicate hold was applied", out)
    assert out["answers"]["1"]["why"].startswith("not holding"), out
    assert states(path)[1] != "hold", "a duplicate hold was applied"

    ctx.fleet.procs["peer2"].signal(signal.SIGKILL)
    t0 = time.monotonic()
    rc, out, err = command(path, "hold", "--all", deadline_s=2.0)
    assert rc == 1 and out["silent"] == [2], (out, err)
    assert "no answer to hold from drone(s) 2 within 2 s" in err
    assert out["answers"]["1"]["result"] == "accepted"
    assert time.monotonic() - t0 < 12.0  # the deadline holds, whatever the dead link does
    rc, out, _ = command(path, "resume", "--uav", "1")  # flying on for the tests below
    assert rc == 0 and out["answers"]["1"]["result"] == "accepted", out


@pytest.mark.timeout(60)
def test_recording_opens_with_a_schema_on_every_channel_and_nothing_lost(ctx):
    from mcap.reader import make_reader

    from fleet.gcs import mcapio

    assert ctx.recorder.stop(10) == 0, ctx.recorder.log()
    stats = recorder_stats(ctx.recorder)
    assert stats["dropped"] == 0 and stats["undecodable"] == 0, stats
    with open(ctx.recording, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chans = {c.topic: c for c in summary.channels.values()}
    for topic, c in chans.items():
        schema = summary.schemas[c.schema_id]
        assert schema.encoding == "jsonschema" and json.loads(schema.data), topic
        assert c.message_encoding == "json"
    assert summary.schemas[chans["/uav/1/location"].schema_id].name == "foxglove.LocationFix"
    assert summary.schemas[chans["/log"].schema_id].name == "foxglove.Log"
    for topic in ("/uav/1/state", "/uav/1/telemetry", "/uav/1/event", "/uav/1/ack",
                  "/uav/2/state", "/uav/1/work", "/alive"):
        assert topic in chans, sorted(chans)
    counts = summary.statistics.channel_message_counts
    assert {t: counts[c.id] for t, c in chans.items()} == stats["channels"]

    rec = mcapio.read(str(ctx.recording))
    assert rec.complete and rec.fleet == "systest"
    ctx.rec = rec
    for uav in (1, 2):
        _counts_match_what_the_daemon_sent(rec, uav)


def _counts_match_what_the_daemon_sent(rec, uav: int) -> None:
    """Between the first and the last telemetry recorded from ``uav``, as many messages of each
    family as that drone's daemon counted putting (``Telemetry.sent``): exact for the families
    on the same queue as the telemetry, one either way for the states (a higher priority)."""
    mine = [x for x in rec.messages if x.topic.startswith(f"/uav/{uav}/") and not x.derived]
    tel = [(i, x) for i, x in enumerate(mine) if x.kind == "telemetry"]
    (ia, a), (ib, b) = tel[0], tel[-1]
    sa, sb = a.json()["sent"], b.json()["sent"]
    window = mine[ia:ib]
    for fam in ("telemetry", "event", "ack", "work", "state"):
        sent = sb.get(fam, 0) - sa.get(fam, 0)
        got = sum(1 for x in window if x.kind == fam)
        slack = 1 if fam in ("state", "work") else 0
        assert abs(got - sent) <= slack, (uav, fam, got, sent)
    assert sb.get("state", 0) - sa.get("state", 0) > 50  # the window is a real one


@pytest.mark.timeout(60)
def test_a_recording_killed_with_sigkill_opens_and_keeps_all_but_the_last_second(ctx):
    from fleet.gcs import mcapio

    out = ctx.tmp / "killed.mcap"
    rec = ctx.fleet.start("recorder-killed", ["gcs", "record", "--config", str(ctx.path),
                                              "--out", str(out)])
    wait_for(lambda: out.exists() and out.stat().st_size > 2000, 15, "a first chunk")
    time.sleep(2.0)  # a few chunks
    t_kill = time.time()
    rec.signal(signal.SIGKILL)
    rec.p.wait(5)
    got = mcapio.read(str(out))
    assert not got.complete and got.messages
    last_s = got.messages[-1].log_ns / 1e9
    assert t_kill - last_s <= 1.5, (t_kill, last_s)  # a chunk a second, plus its writing
    states = [x for x in got.messages if x.topic == "/uav/1/state"]
    span = (states[-1].log_ns - states[0].log_ns) / 1e9
    assert span >= 1.5 and len(states) >= 0.8 * 10 * span, (len(states), span)


def _replay_fleet_file(ctx, endpoint: str) -> Path:
    """The replay's own fleet: same roster and key, every drone reached at the replay."""
    import msgspec

    from fleet import config as fconfig

    cfg = fconfig.load(ctx.path)
    uavs = [msgspec.structs.replace(u, listen=[endpoint], connect=[]) for u in cfg.uav]
    out = ctx.tmp / "replay-fleet.toml"
    out.write_text(fconfig.dumps(msgspec.structs.replace(cfg, fleet="systest-replay",
                                                         uav=uavs)))
    return out


@pytest.mark.timeout(120)
def test_replay_reproduces_each_channel_with_its_timing_and_leaves_the_live_fleet_alone(ctx):
    from fleet.gcs import mcapio
    from tests.ports import free_port

    rec = getattr(ctx, "rec", None) or mcapio.read(str(ctx.recording))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    replay_cfg = _replay_fleet_file(ctx, endpoint)
    before = drones(ctx.path)
    assert before[1]["status"] == "alive" and before[1]["state"] in FLYING, before
    copy = ctx.tmp / "replayed.mcap"
    watcher = ctx.fleet.start("replay-recorder", ["gcs", "record", "--config", str(replay_cfg),
                                                  "--out", str(copy)])
    speed = 6.0
    # the replay connects to the live fleet's daemons: beside it on the same network
    r = subprocess.run(FLEET + ["gcs", "replay", str(ctx.recording), "--config", str(ctx.path),
                                "--speed", str(speed), "-l", endpoint, "--wait-s", "10"],
                       capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.splitlines()[-1])
    assert out["as_fleet"] == "systest-replay"
    assert "command" not in out["published"] and "lease" not in out["published"]
    assert abs(out["replay_s"] - out["expected_s"]) <= 0.1 * out["expected_s"], out
    wait_recorded(str(copy), rec)
    assert watcher.stop(10) == 0, watcher.log()
    assert recorder_stats(watcher)["dropped"] == 0
    got = mcapio.read(str(copy))

    for topic, n in rec.topics().items():
        kind = next(x.kind for x in rec.messages if x.topic == topic)
        if kind in NOT_REPLAYED:
            assert topic not in got.topics(), topic
            continue
        want, seen = sequence(rec.messages, topic), sequence(got.messages, topic)
        if kind == "alive":  # then the replay's end withdraws the tokens still declared
            assert seen[:len(want)] == want and not any(a for _, _, a in seen[len(want):]), (
                want, seen)
            continue
        assert seen == want, (topic, len(want), len(seen))
        if n >= 10:
            span = [(m[-1].log_ns - m[0].log_ns) / 1e9 for m in
                    ([x for x in rec.messages if x.topic == topic],
                     [x for x in got.messages if x.topic == topic])]
            assert abs(span[1] - span[0] / speed) <= 0.1 * span[0] / speed, (topic, span)

    after = drones(ctx.path)  # the live fleet: nothing changed, nothing dropped
    assert after[1]["status"] == "alive" and after[1]["state"] in FLYING, after
    assert after[1]["bad_input"] == before[1]["bad_input"] == {}, after


@pytest.mark.timeout(200)
def test_plots_of_the_recorded_mission_are_written_and_not_blank(ctx):
    import matplotlib.image as mpimg
    import numpy as np

    out = ctx.tmp / "plots"
    r = run_fleet(["gcs", "plot", str(ctx.recording), "--out", str(out), "--field",
                   str(ctx.field)], timeout_s=180)
    assert r.returncode == 0, r.stderr
    files = [Path(line) for line in r.stdout.split()]
    assert sorted(f.name for f in files) == ["field.png", "lease.png", "picks.png",
                                             "timeline.png"]
    for f in files:
        img = mpimg.imread(f)[..., :3]
        colours = np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
        ink = float((img.mean(axis=2) < 0.9).mean())  # share of pixels that are not white
        assert len(colours) > 20 and ink > 0.01, (f.name, len(colours), ink)
