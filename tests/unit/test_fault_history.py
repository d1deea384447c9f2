"""The fault campaign's checker on histories it is given (tests/faults/history.py)."""

from __future__ import annotations

from tests.faults import history


def rec(t, ev, uav=None, proc=None, **kw):
    r = {"t": t, "ev": ev, **kw}
    if uav is not None:
        r["uav"] = uav
        r["proc"] = proc or f"hold{uav}"
    return r


def cycle(uav, t_req, t_in, t_out, fence_t=None, how="exit"):
    return [rec(t_req, "request", uav), rec(t_in, "enter", uav, epoch=1,
                                           fence_t=fence_t or t_in + 1.3),
            rec(t_out, how, uav)]


def test_disjoint_history_passes_and_counts_per_fault():
    recs = cycle(1, 0.0, 0.1, 0.3) + cycle(2, 0.05, 0.35, 0.6) + cycle(3, 0.2, 0.65, 0.9)
    recs.append({"t": 0.0, "ev": "fault", "kind": "loss_10", "start": 0.0, "end": 0.5})
    res = history.check(recs, 3, 1.5)
    assert not res.problems() and res.entries == 3 and res.inversions == 0
    s = history.summary(res)
    assert s["by_fault"]["loss_10"]["cycles"] == 2
    assert s["by_fault"]["loss_10"]["entries_per_min"] == 240.0


def test_an_overlap_fails_with_the_events_around_it():
    recs = cycle(1, 0.0, 0.1, 0.5) + cycle(2, 0.05, 0.4, 0.6)
    recs.append(rec(0.2, "kill", 3, proc="peer3_1", what="daemon", holder=False))
    res = history.check(recs, 3, 1.5)
    assert len(res.overlaps) == 1
    msg = res.overlaps[0]
    assert "uav 1 inside [0.100, 0.500]" in msg and "uav 2 from 0.400" in msg
    assert "0.200 kill" in msg and "0.400 enter" in msg


def test_an_abort_or_a_killed_worker_counts_as_inside_until_its_fence():
    # drone 1 aborts at 0.3 but may physically stay until its fence at 1.0: drone 2 at 0.8
    recs = cycle(1, 0.0, 0.1, 0.3, fence_t=1.0, how="abort") + cycle(2, 0.05, 0.8, 0.9)
    assert len(history.check(recs, 3, 1.5).overlaps) == 1
    # a worker killed inside: its interval ends at its fence, not at the kill
    recs = [rec(0.0, "request", 1), rec(0.1, "enter", 1, fence_t=1.0),
            rec(0.2, "kill", 1, what="worker", holder=True, kind="kill_holder_worker")]
    recs += cycle(2, 0.05, 0.9, 1.1)
    res = history.check(recs, 3, 1.5)
    assert len(res.overlaps) == 1 and "killed" in res.overlaps[0]
    assert res.takeovers["kill_holder_worker"] == [0.9 - 0.2]
    recs[-2]["t"] = 1.05  # after the fence: fine
    assert not history.check(recs, 3, 1.5).overlaps


def test_minority_entries_and_fcfs_inversions():
    cut = {"t": 1.0, "ev": "net", "drop": [[1, 2], [1, 3], [2, 1], [3, 1]]}
    recs = [cut] + cycle(1, 2.0, 2.7, 2.8)  # cut off 1.7 s > 1.2 leases, then enters
    recs += cycle(2, 1.0, 1.5, 1.6) + cycle(3, 1.4, 1.45, 1.48)  # 3 asked after 2, went first
    res = history.check(recs, 3, 1.0)
    assert len(res.minority) == 1 and "uav 1 entered at 2.700" in res.minority[0]
    assert res.inversions == 1
    healed = {"t": 2.5, "ev": "net", "drop": []}
    assert not history.check(recs + [healed], 3, 1.0).minority
    # one way: 1 hears nobody (it drops from 2 and 3): it is cut off too
    deaf = {"t": 1.0, "ev": "net", "drop": [[1, 2], [1, 3]]}
    assert len(history.check([deaf] + cycle(1, 2.0, 2.7, 2.8), 3, 1.0).minority) == 1


def test_history_file_round_trip(tmp_path):
    recs = cycle(2, 0.5, 0.6, 0.7) + cycle(1, 0.0, 0.1, 0.2)
    history.write(tmp_path / "h.jsonl", recs)
    back = history.read(tmp_path / "h.jsonl")
    assert [r["t"] for r in back] == sorted(r["t"] for r in recs)


def takeover_history(step_s: float | None) -> list[dict]:
    """Drone 1 holds from 10.0 and its daemon is killed at 10.1; drone 2 waits and enters at
    13.2 (after the restarted voter 1 recovered); drone 3's clock was stepped ``step_s`` ahead
    from 5.0 to 9.0 (or never)."""
    recs = cycle(1, 9.9, 10.0, 10.1, fence_t=11.3, how="abort") + cycle(2, 9.95, 13.2, 13.3)
    recs += [{"t": 10.1, "ev": "kill", "what": "daemon", "uav": 1, "proc": "peer1_1",
              "holder": True, "kind": "kill_holder_daemon"},
             {"t": 10.12, "ev": "restart", "uav": 1, "proc": "peer1_2"}]
    if step_s is not None:
        recs += [{"t": 5.0, "ev": "clock", "uav": 3, "offset_s": step_s},
                 {"t": 9.0, "ev": "clock", "uav": 3, "offset_s": 0.0}]
    return recs


def test_a_takeover_while_another_clock_is_out_of_bounds_is_compound():
    """Drone 3's clock went 20 s ahead and back: its hybrid clock stays ahead until real time
    catches up (29.0, less the 0.5 s bound), so at the promises' expiry (11.6) only drone 2 of the three could
    vote: that takeover waits for the holder's restarted voter and is reported apart."""
    out = history.clock_out(takeover_history(20.0))
    assert out(3, 11.6) and out(3, 28.4) and not out(3, 28.6) and not out(2, 11.6)
    s = history.summary(history.check(takeover_history(20.0), 3, 1.5))
    assert s["takeovers"] == 0 and s["takeover_p99_s"] is None
    assert s["takeover_compound"]["kill_holder_daemon"] == {"n": 1, "p50_s": 3.1, "max_s": 3.1}
    # a step of 0.3 s is within the bound: the same slow takeover counts, and misses the bound
    s = history.summary(history.check(takeover_history(0.3), 3, 1.5))
    assert s["takeovers"] == 1 and s["takeover_p99_s"] == 3.1 and s["takeover_compound"] == {}
    assert history.summary(history.check(takeover_history(None), 3, 1.5))["takeovers"] == 1


def test_a_clock_far_behind_is_out_while_it_lasts():
    recs = [{"t": 1.0, "ev": "clock", "uav": 2, "offset_s": -3.0},
            {"t": 4.0, "ev": "clock", "uav": 2, "offset_s": 0.0}]
    out = history.clock_out(recs)
    assert not out(2, 0.5) and out(2, 2.0) and not out(2, 4.1)
