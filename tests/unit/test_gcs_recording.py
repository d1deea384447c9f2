"""Recording without a network: the channel catalogue (every family decoded, a schema for every
kind, bad payloads kept as undecodable), a file cut off mid-chunk still read up to its last
whole chunk, and the pick figure's data taken from a recorded pick."""

from __future__ import annotations

import json
import os

import msgspec

from fleet.wire import messages as m
from fleet.wire import zone as zm
from fleet.gcs import mcapio, plot
from fleet.gcs.channels import Classifier, schema_of
from fleet.gcs.record import McapSink
from fleet.mavlink.state import CompactState, StateEncoder

KEY = bytes(range(32))
T0 = 1_800_000_000.0


def test_every_family_gets_a_channel_with_a_schema():
    c = Classifier("f", KEY)
    enc = StateEncoder(1, KEY, T0)
    state = enc.encode(CompactState(1, 3, 22.3, 39.1, 12.5), T0)
    cases = {
        "fleet/f/uav/1/state": state,
        "fleet/f/uav/1/telemetry": m.encode(m.Telemetry(uav=1, stamp_s=T0)),
        "fleet/f/uav/1/event": m.encode(m.Event(uav=1, stamp_s=T0, kind="warning", text="x")),
        "fleet/f/uav/1/ack": m.encode(m.CommandAck(uav=1, cmd_id="a", verb="hold",
                                                   result="accepted", stamp_s=T0)),
        "fleet/f/gcs/command/hold": m.encode(m.Command(verb="hold", stamp_s=T0, cmd_id="a")),
        "fleet/f/gcs/command/zone/clear": zm.encode(zm.Clear(zone="drop", uav=0, epoch=1,
                                                             stamp=5, target_uav=2)),
        "fleet/f/zone/drop/held/2": zm.encode(zm.Held(zone="drop", uav=2, epoch=1, stamp=5,
                                                       req=zm.ReqRef(5, 2), remaining_s=9.0)),
    }
    topics = {}
    for key, payload in cases.items():
        for rec in c.classify(key, payload, T0):
            topics[rec.topic] = rec
            name, text = schema_of(rec.kind)
            assert name and json.loads(text), rec.kind
            json.loads(rec.data)
    assert set(topics) == {"/uav/1/state", "/uav/1/location", "/uav/1/telemetry",
                           "/uav/1/event", "/log", "/uav/1/ack", "/gcs/command/hold",
                           "/gcs/command/zone/clear", "/zone/drop/held/2"}
    fix = json.loads(topics["/uav/1/location"].data)
    assert (fix["latitude"], fix["altitude"]) == (22.3, 12.5)
    assert schema_of("location")[0] == "foxglove.LocationFix"
    log = json.loads(topics["/log"].data)
    assert (log["level"], log["message"], log["name"]) == (3, "warning: x", "uav1")
    bad = c.classify("fleet/f/uav/1/telemetry", b"\x01garbage", T0)
    assert [r.kind for r in bad] == ["undecodable"]
    assert json.loads(bad[0].data)["key"] == "fleet/f/uav/1/telemetry"
    assert c.classify("fleet/f/elsewhere", b"x", T0)[0].topic == "/undecodable"


def _write(path, n_chunks: int, per_chunk: int = 50) -> McapSink:
    c = Classifier("f", KEY)
    sink = McapSink(str(path), {"fleet": "f"})
    for k in range(n_chunks * per_chunk):
        t = T0 + k * 0.1
        for rec in c.classify("fleet/f/uav/1/telemetry",
                              m.encode(m.Telemetry(uav=1, stamp_s=t, uptime_s=k)), t):
            sink.write(rec, int(t * 1e9))
        if (k + 1) % per_chunk == 0:
            sink.flush()
    return sink


def test_a_recording_cut_mid_chunk_keeps_every_whole_chunk(tmp_path):
    path = tmp_path / "cut.mcap"
    sink = _write(path, 3)
    whole = os.path.getsize(path)
    for rec in Classifier("f", KEY).classify(
            "fleet/f/uav/1/telemetry", m.encode(m.Telemetry(uav=1, stamp_s=T0)), T0):
        sink.write(rec, int(T0 * 1e9) + 10**12)
    sink.flush()  # a fourth chunk, then cut in its middle (as SIGKILL during a write would)
    sink._fh.close()  # no summary: the process is gone
    size = os.path.getsize(path)
    with open(path, "r+b") as fh:
        fh.truncate(whole + (size - whole) // 2)
    got = mcapio.read(str(path))
    assert not got.complete and got.fleet == "f"
    assert [x.json()["uptime_s"] for x in got.messages] == [float(k) for k in range(150)]
    ok = tmp_path / "ok.mcap"
    _write(ok, 1).finish({"dropped": 0})
    full = mcapio.read(str(ok))
    assert full.complete and len(full.messages) == 50
    assert json.loads(full.metadata["fleet.recorder"]["dropped"]) == 0


def test_a_recorded_pick_gives_its_altitude_and_distance(tmp_path):
    c = Classifier("f", KEY)
    path = tmp_path / "pick.mcap"
    sink = McapSink(str(path), {"fleet": "f"})

    def put(key, msg, t):
        for rec in c.classify(key, m.encode(msg), t):
            sink.write(rec, int(t * 1e9))

    put("fleet/f/uav/1/event", m.Event(uav=1, stamp_s=T0, kind="detection",
                                       data={"e_m": 4.0, "n_m": 0.0}), T0)
    put("fleet/f/uav/1/event", m.Event(uav=1, stamp_s=T0, kind="state",
                                       data={"old": "search", "new": "picking"}), T0 + 0.01)
    for k in range(20):
        t = T0 + 0.5 * k
        put("fleet/f/uav/1/telemetry", m.Telemetry(uav=1, stamp_s=t, e_m=4.0 - 0.1 * (19 - k),
                                                   n_m=0.0, u_m=3.0 - 0.14 * k), t)
    put("fleet/f/uav/1/event", m.Event(uav=1, stamp_s=T0 + 10, kind="picked",
                                       data={"e_m": 4.0, "n_m": 0.0}), T0 + 10)
    sink.finish({})
    rec = mcapio.read(str(path))
    (p,) = plot.picks(rec)
    assert p["picked"] and p["object"] == (4.0, 0.0) and p["t1"] - p["t0"] > 9
    tr = plot.tracks(rec)[1]
    assert tr[-1][3] < 0.5 and abs(tr[-1][1] - 4.0) < 1e-9
    files = plot.write_all(rec, tmp_path / "figs")
    assert all(f.stat().st_size > 5000 for f in files)
    assert msgspec.json.decode(rec.of_kind("telemetry")[0].data, type=m.Telemetry).uav == 1
