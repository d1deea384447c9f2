"""Operator commands with answers, end to end: the simulator, two ``fleet peer`` and two
``fleet worker --wait-start`` processes, and ``fleet gcs command`` as the operator types it.

The workers stay on the ground until ``start --all``; ``hold`` holds a flying drone and
``resume`` resumes it, both shown in the drones' state; a command id sent again after it was
applied is answered as a duplicate and not applied again; a command to a drone whose daemon was
killed exits non-zero naming it."""

from __future__ import annotations

import json
import signal
import time

import pytest

from fleet.sim.process import free_udp_block
from tests.procs import run_fleet, snapshot, wait_until
from tests.system.test_mission_sim import _files

pytestmark = pytest.mark.system
FLYING = {"search", "picking", "go_to_drop", "waiting_to_drop", "drop"}


def command(path, *args: str, deadline_s: float = 3.0) -> tuple[int, dict, str]:
    r = run_fleet(["gcs", "command", *args, "--config", str(path), "--json", "--deadline",
                   str(deadline_s)], timeout_s=deadline_s + 20)
    return r.returncode, (json.loads(r.stdout) if r.stdout.strip() else {}), r.stderr


def drones(path) -> dict[int, dict]:
    return {d["uav"]: d for d in snapshot(path)["drones"]}


def states(path) -> dict[int, str]:
    return {u: d["state"] for u, d in drones(path).items()}


@pytest.mark.timeout(170)
def test_commands_are_answered_applied_once_and_acted_on(tmp_path, fleet):
    path, field = _files(tmp_path)
    pty = tmp_path / "pty"
    world_port = free_udp_block(1)
    sim = fleet.start("sim", ["sim", "world", "--config", str(path), "--field", str(field),
                              "--discs", "2", "--seed", "3", "--world-port", str(world_port),
                              "--base-port-in", str(free_udp_block(2)), "--gripper-pty-dir",
                              str(pty), "--gust-m-s2", "0"])
    wait_until(lambda: "ready" in sim.log(), 30, "the simulator ready")
    for u in (1, 2):
        fleet.start(f"peer{u}", ["peer", "--config", str(path), "--uav", str(u)])
    for k, u in enumerate((1, 2)):
        fleet.start(f"worker{u}", ["worker", "--config", str(path), "--uav", str(u), "--field",
                                   str(field), "--camera", "sim", "--world-port",
                                   str(world_port), "--gripper", f"{pty}/gripper-{k}",
                                   "--wait-start"])
    wait_until(lambda: states(path) == {1: "idle", 2: "idle"}, 40, "both workers waiting")

    # waiting for start: other commands are not applicable, and nobody takes off
    rc, out, err = command(path, "hold", "--uav", "1")
    assert rc == 0 and out["answers"]["1"]["result"] == "not_applicable", (out, err)
    assert out["answers"]["1"]["why"] == "waiting for start"
    time.sleep(1.0)  # the workers would have armed by now had anything started them
    ground = drones(path)
    assert {u: d["state"] for u, d in ground.items()} == {1: "idle", 2: "idle"}
    assert all((d["alt_m"] or 0.0) < 10.0 + 0.5 for d in ground.values()), ground  # ground AMSL

    rc, out, err = command(path, "start", "--all")
    assert rc == 0, (out, err)
    assert {u: a["result"] for u, a in out["answers"].items()} == {"1": "accepted",
                                                                   "2": "accepted"}, out
    wait_until(lambda: set(states(path).values()) <= FLYING, 60, "both drones flying")
    rc, out, _ = command(path, "start", "--uav", "2")
    assert rc == 0 and out["answers"]["2"]["result"] == "not_applicable", out

    rc, held, err = command(path, "hold", "--uav", "1")
    assert rc == 0 and held["answers"]["1"]["result"] == "accepted", (held, err)
    wait_until(lambda: states(path)[1] == "hold", 5, "drone 1 holding")
    assert states(path)[2] in FLYING  # only the addressed drone holds
    rc, out, _ = command(path, "resume", "--uav", "1")
    assert rc == 0 and out["answers"]["1"]["result"] == "accepted", out
    wait_until(lambda: states(path)[1] in FLYING, 5, "drone 1 resumed")

    # the same hold arriving again (same id) is answered, not applied again
    rc, again, _ = command(path, "hold", "--uav", "1", "--cmd-id", held["cmd_id"],
                           "--repeat", "2")
    assert rc == 0 and again["answers"]["1"]["duplicate"] is True, again
    assert again["answers"]["1"]["result"] == "accepted"  # the first copy's answer
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        assert states(path)[1] != "hold", "a duplicate hold was applied"

    fleet.procs["peer2"].signal(signal.SIGKILL)
    t0 = time.monotonic()
    rc, out, err = command(path, "hold", "--all", deadline_s=2.0)
    assert rc == 1 and out["silent"] == [2], (out, err)
    assert "no answer to hold from drone(s) 2 within 2 s" in err
    assert out["answers"]["1"]["result"] == "accepted"
    assert time.monotonic() - t0 < 12.0  # the deadline holds, whatever the dead link does
