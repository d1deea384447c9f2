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
