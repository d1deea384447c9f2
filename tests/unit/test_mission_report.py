"""The simulator's truth for the mission report (fleet.sim.truth) and the report built from it and
the fleet's events (fleet.sim.report): zone occupancy, separation, grasps, deliveries, and each
drone's timeline, zone wait and picks."""

from __future__ import annotations

from fleet.wire import messages as m
from fleet.sim import report
from fleet.sim.sensors import Error3
from fleet.sim.truth import TruthRecorder, read
from fleet.sim.world import Disc, DropZone, World


class Vehicle:
    def __init__(self, pose):
        self.pose, self.est_err = pose, Error3(0.3, 0.4, 0.0)

    def world_pose(self):
        return self.pose


def test_truth_counts_drones_over_the_zone_separation_grasps_and_deliveries(tmp_path):
    world = World([Disc(0, "red", 10.0, 0.0, 0.3)], [DropZone("drop", 0.0, 0.0, 4.0, 4.0)])
    a, b = Vehicle((0.5, 0.5, 2.0)), Vehicle((8.0, 0.0, 3.0))
    clock = [100.0]
    rec = TruthRecorder(world, {1: a, 2: b}, tmp_path / "truth.json", wall=lambda: clock[0])
    for k in range(40):
        now = k * 0.05
        clock[0] = 100.0 + now
        if k == 10:
            b.pose = (1.0, 1.0, 2.5)  # the second one over the zone too
        if k == 12:
            b.pose = (9.9, 0.1, 0.6)
        if k == 14:
            world.discs[0].held_by = 2
        if k == 20:
            world.discs[0].held_by, world.discs[0].delivered = None, True
        if k == 25:
            a.pose = (20.0, 0.0, 3.0)
        rec.step(now, 0.01)
    rec.close()
    t = read(tmp_path / "truth.json")
    assert t["max_in_drop_zone"] == 2
    assert t["min_separation"]["uavs"] == [1, 2] and abs(t["min_separation"]["m"] - 0.86) < 0.01
    assert t["grasps"] == [[100.7, 2, 0]] and t["delivered_by"] == {"0": 2}
    assert t["discs"][0]["delivered"] and t["discs_start"][0]["e_m"] == 10.0
    assert [iv[0] for iv in t["zone_intervals"]] == [1, 2] and t["zone_intervals"][0][2] == 101.25
    assert t["approaches"]["2"] and t["approaches"]["2"][0][1:] == [0, 0.6, 0.141]
    assert t["est_err_m"]["1"][0] == 0.5 and len(t["paths"]["1"]) >= 3
    assert read(tmp_path / "missing.json") is None


def ev(uav, t, kind, **data):
    return m.Event(uav=uav, stamp_s=t, kind=kind, text="", data=data)


def state(uav, t, old, new, reason=""):
    return ev(uav, t, "state", old=old, new=new, reason=reason)


def test_the_report_has_the_issues_keys_and_each_drones_picks_and_waits():
    truth = {"stamp_s": 200.0, "discs_start": [{"id": 0, "e_m": 5.0, "n_m": 5.0},
                                               {"id": 1, "e_m": -5.0, "n_m": 5.0}],
             "discs": [{"id": 0, "delivered": True}, {"id": 1, "delivered": False}],
             "grasps": [[130.0, 1, 0]], "max_in_drop_zone": 1,
             "min_separation": {"m": 2.5, "t_s": 120.0, "uavs": [1, 2]},
             "est_err_m": {"1": [0.1, 0.2, 0.3]}}
    events = [state(1, 110.0, "search", "picking", "object seen"),
              ev(1, 110.0, "detection", e_m=5.2, n_m=4.9),
              ev(2, 111.0, "detection", e_m=-4.0, n_m=9.0),  # nothing there
              ev(1, 128.5, "picked", attempts=2),
              state(1, 128.5, "picking", "go_to_drop", "picked"),
              state(1, 140.0, "go_to_drop", "waiting", "at waiting spot"),
              state(1, 146.0, "waiting", "drop", "lease granted"),
              state(2, 150.0, "search", "picking", "object seen"),
              state(2, 170.0, "picking", "return", "pick failed after 5 attempts"),
              state(2, 180.0, "go_home", "land", "at home"),
              state(2, 190.0, "land", "done", "landed")]
    r = report.build(truth, events, [1, 2], 100.0, 95.0, [2])
    assert (r["objects"], r["found"], r["picked"], r["delivered"]) == (2, 1, 1, 1)
    assert r["mission_time_s"] == 95.0 and r["landed"] == [2]
    assert r["max_in_drop_zone"] == 1 and r["min_separation_m"] == 2.5
    d1, d2 = r["drones"]["1"], r["drones"]["2"]
    assert d1["timeline"][0] == [10.0, "picking", "object seen"] and d1["zone_wait_s"] == 6.0
    assert (d1["picks_tried"], d1["picks_held"], d1["pick_attempts"]) == (1, 1, 2)
    assert d1["pick_step_s"] == [18.5] and d1["estimate_error"]["max_m"] == 0.3
    assert (d2["picks_tried"], d2["picks_failed"], d2["pick_attempts"]) == (1, 1, 5)
    assert d2["timeline"][-1][1] == "done" and d2["estimate_error"]["mean_m"] is None
    assert r["picks"] == {"attempts": 7, "held": 1, "attempts_per_delivered": 7.0,
                          "success_per_attempt": 0.143, "step_p90_s": 18.5, "step_s": [18.5]}


def test_sigterm_sigint_and_sighup_stop_the_launcher_once_then_are_ignored():
    import os
    import signal

    import pytest

    from fleet.sim.procs import Stopped, StopSignals

    before = signal.getsignal(signal.SIGHUP)
    for sig in StopSignals.SIGNALS:
        with StopSignals() as sigs:
            with pytest.raises(Stopped) as stop:
                os.kill(os.getpid(), sig)
                signal.sigtimedwait([], 0.0)  # let the handler run
            assert stop.value.signum == sig and str(stop.value) == sig.name
            os.kill(os.getpid(), sig)  # during the ordered stop: ignored
            assert sigs.received == sig
    assert signal.getsignal(signal.SIGHUP) is before
