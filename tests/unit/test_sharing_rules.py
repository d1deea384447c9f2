"""The worker's loss, minority and rejoin rules (fleet.worker.sharing_rules) under a fake clock:
``now`` is a plain float, and each decision is shown on both sides of its time boundary."""

from __future__ import annotations

import ast
from pathlib import Path

from fleet.wire import messages as m
from fleet.fastsim.strategy import Sim
from fleet.mission import fsm
from fleet.mission.field import field_from_enu, rectangle
from fleet.mission.plan import build_plan, mission_config
from fleet.wire.work import Progress
from fleet.worker import sharing, sharing_rules
from fleet.worker.sharing_rules import (DETACH_MARGIN_S, LOST_CONFIRM_S, MINORITY_WAIT_S,
                                        WORKER_GRACE_S, KeptLanes, Lost, MinorityBegan, Rejoin,
                                        SharingRules, restart_verdict)

ROSTER = [1, 2, 3, 4, 5]  # a majority is 3


def view(status: dict[int, str] | None = None, worker: dict[int, bool] | None = None,
         attached_s: float = 0.0, attaches: int = 0, detached_s: float = 0.0) -> m.FleetView:
    """Drone 1's daemon's view: every drone ``alive`` with its worker, but as given."""
    status, worker = status or {}, worker or {}
    return m.FleetView(uav=1, stamp_s=0.0, members=[
        m.MemberView(uav=u, status=status.get(u, "alive"), worker_alive=worker.get(u, True))
        for u in ROSTER], worker_attached_mono_s=attached_s, worker_attaches=attaches,
        worker_detached_s=detached_s)


def losses(rules: SharingRules, v: m.FleetView, now: float) -> list[int]:
    return [d.uav for d in rules.gone(v, now) if isinstance(d, Lost)]


# -- a peer lost ------------------------------------------------------------------------------
def test_a_lost_daemon_counts_after_the_confirmation_time_and_once():
    rules = SharingRules(1, ROSTER)
    lost = view({5: "lost"}, {5: False})
    assert losses(rules, lost, 100.0) == [], "the first lost view starts the count"
    assert losses(rules, lost, 100.0 + LOST_CONFIRM_S - 0.25) == []
    assert rules.gone(lost, 100.0 + LOST_CONFIRM_S) == [Lost(5, "lost")]
    assert losses(rules, lost, 100.0 + LOST_CONFIRM_S + 5.0) == [], "once per loss"
    assert rules.lost == {5}


def test_a_daemon_back_before_the_confirmation_time_restarts_the_count():
    rules = SharingRules(1, ROSTER)
    losses(rules, view({5: "lost"}), 10.0)
    losses(rules, view(), 11.0)  # back (a flapping link)
    assert losses(rules, view({5: "lost"}), 11.5) == []
    assert losses(rules, view({5: "lost"}), 11.5 + LOST_CONFIRM_S - 0.25) == []
    assert losses(rules, view({5: "lost"}), 11.5 + LOST_CONFIRM_S) == [5]


def test_a_worker_gone_counts_after_the_grace_period_and_only_once_seen_alive():
    rules = SharingRules(1, ROSTER)
    assert losses(rules, view(worker={4: False, 5: True}), 0.0) == []  # 4 never seen alive
    no_workers = view(worker={4: False, 5: False})
    assert losses(rules, no_workers, 2.0) == []
    assert losses(rules, no_workers, 2.0 + WORKER_GRACE_S - 0.25) == []
    assert rules.gone(no_workers, 2.0 + WORKER_GRACE_S) == [Lost(5, "without its worker for 5 s")]
    assert losses(rules, no_workers, 300.0) == [], "4's worker was never seen: not lost"


def test_a_peer_back_counts_as_lost_again_on_its_next_loss():
    rules = SharingRules(1, ROSTER)
    lost = view({5: "lost"})
    losses(rules, lost, 0.0)
    assert losses(rules, lost, LOST_CONFIRM_S) == [5]
    losses(rules, view(), 10.0)  # back with a new epoch
    assert rules.lost == set()
    losses(rules, lost, 20.0)
    assert losses(rules, lost, 20.0 + LOST_CONFIRM_S) == [5]


def test_no_view_no_decision():
    rules = SharingRules(1, ROSTER)
    assert rules.gone(None, 5.0) == [] and rules.detached(None, retired=False) is None


# -- in a minority ----------------------------------------------------------------------------
def test_a_drone_in_a_minority_takes_no_lost_daemons_lanes_until_the_wait_is_over():
    rules = SharingRules(1, ROSTER)
    cut = view({3: "lost", 4: "lost", 5: "lost"})  # 2 of 5 daemons: a minority
    assert rules.gone(cut, 10.0) == [MinorityBegan(2, 5)]
    assert losses(rules, cut, 10.0 + LOST_CONFIRM_S) == [], "confirmed, but maybe a partition"
    assert losses(rules, cut, 10.0 + MINORITY_WAIT_S - 0.25) == []
    assert losses(rules, cut, 10.0 + MINORITY_WAIT_S) == [3, 4, 5], "alone long enough: crashes"
    assert not [d for d in rules.gone(cut, 100.0) if isinstance(d, MinorityBegan)], "said once"


def test_a_stale_peer_does_not_count_for_the_majority():
    rules = SharingRules(1, ROSTER)
    assert rules.gone(view({2: "stale", 3: "stale", 4: "lost"}), 0.0) == [MinorityBegan(2, 5)]
    assert losses(rules, view({2: "stale", 3: "stale", 4: "lost"}), LOST_CONFIRM_S) == []


def test_a_majority_adopts_at_once_and_a_minority_that_ends_resets_the_wait():
    rules = SharingRules(1, ROSTER)
    two_lost = view({4: "lost", 5: "lost"})  # 3 of 5: a majority
    losses(rules, two_lost, 0.0)
    assert losses(rules, two_lost, LOST_CONFIRM_S) == [4, 5]
    rules = SharingRules(1, ROSTER)
    cut = view({3: "lost", 4: "lost", 5: "lost"})
    rules.gone(cut, 0.0)
    rules.gone(view({4: "lost", 5: "lost"}), 30.0)  # 3 is back: a majority again
    assert rules.minority_since is None
    assert rules.gone(cut, 40.0) == [MinorityBegan(2, 5)], "the wait starts over"
    assert losses(rules, cut, 40.0 + MINORITY_WAIT_S - 0.25) == []
    assert losses(rules, cut, 40.0 + MINORITY_WAIT_S) == [3]


def test_a_peer_without_its_worker_counts_even_in_a_minority():
    rules = SharingRules(1, ROSTER)
    rules.gone(view({3: "lost", 4: "lost", 5: "lost"}), 0.0)  # 2's worker seen alive
    cut = view({3: "lost", 4: "lost", 5: "lost"}, {2: False})
    assert losses(rules, cut, 1.0) == []
    assert losses(rules, cut, 1.0 + WORKER_GRACE_S - 0.25) == []
    assert losses(rules, cut, 1.0 + WORKER_GRACE_S) == [2], "its daemon is up: not a partition"


# -- this drone: detached and back, told it was lost, a restart ---------------------------------
def attached(rules: SharingRules, at_s: float = 10.5) -> None:
    assert rules.detached(view(attached_s=at_s, attaches=1), retired=False) is None
    assert rules.attached_mono_s == at_s, "its own attachment"


def test_a_detachment_rejoins_from_the_grace_period_less_the_margin():
    edge = WORKER_GRACE_S - DETACH_MARGIN_S
    for detached_s, want in [(edge - 0.25, KeptLanes(edge - 0.25)),
                             (edge, Rejoin(f"detached from its daemon for {edge:.1f} s"))]:
        rules = SharingRules(1, ROSTER, started_mono_s=10.0)
        attached(rules)
        assert rules.detached(view(attached_s=30.0, attaches=2, detached_s=detached_s),
                              retired=False) == want
        assert rules.detached(view(attached_s=30.0, attaches=2, detached_s=detached_s),
                              retired=False) is None, "once per attachment"


def test_a_view_from_before_the_worker_started_is_not_its_attachment():
    rules = SharingRules(1, ROSTER, started_mono_s=10.0)
    assert rules.detached(view(attached_s=9.75, attaches=1), retired=False) is None
    assert rules.attached_mono_s is None
    attached(rules, 10.0)  # at the start itself: its own


def test_a_daemon_restarted_under_the_worker_rejoins_however_short_the_gap():
    rules = SharingRules(1, ROSTER, started_mono_s=10.0)
    attached(rules)
    assert rules.detached(view(attached_s=20.0, attaches=1, detached_s=0.5), retired=False) \
        == Rejoin("its daemon restarted")


def test_a_detachment_that_began_before_the_last_rejoin_is_not_rejoined_again():
    rules = SharingRules(1, ROSTER, started_mono_s=10.0)
    attached(rules)
    rules.rejoined(20.0)  # told it was lost, at 20 s
    assert rules.detached(view(attached_s=25.0, attaches=2, detached_s=5.0), retired=False) \
        is None, "the detachment began at 20 s: the rejoin at 20 s covered it"
    assert rules.detached(view(attached_s=31.0, attaches=3, detached_s=5.75), retired=False) \
        == Rejoin("detached from its daemon for 5.8 s"), "began at 25.25 s: after the rejoin"


def test_a_retired_drone_never_rejoins():
    rules = SharingRules(1, ROSTER, started_mono_s=10.0)
    attached(rules)
    assert rules.detached(view(attached_s=30.0, attaches=1), retired=True) is None
    rules.hear(Progress(2, 0, 0, 1, (), lost=((1, 7),)))
    assert rules.told_lost(7, retired=True) is None


def test_told_it_was_lost_in_this_epoch_rejoins_and_an_older_report_is_ignored():
    rules = SharingRules(1, ROSTER)
    rules.hear(Progress(3, 0, 0, 5, (), lost=((1, 6),)))
    assert rules.told_lost(7, retired=False) is None, "lost in an earlier epoch"
    rules.hear(Progress(2, 0, 0, 5, (), lost=((1, 7),)))
    rules.hear(Progress(2, 0, 0, 4, ()))  # older (seq 4): kept out
    assert rules.told_lost(7, retired=False) == Rejoin("drones [2] took it for lost")


def test_rejoining_forgets_the_losses_so_the_new_core_learns_them_again():
    rules = SharingRules(1, ROSTER)
    lost = view({5: "lost"})
    losses(rules, lost, 0.0)
    assert losses(rules, lost, LOST_CONFIRM_S) == [5]
    rules.rejoined(3.0)
    assert rules.rejoined_s == 3.0 and losses(rules, lost, 3.5) == [5]


def test_a_restart_is_known_once_the_daemon_shows_this_workers_attachment():
    assert restart_verdict(None, 10.0) is None
    assert restart_verdict(view(attached_s=9.75, attaches=1), 10.0) is None, "a view from before"
    assert restart_verdict(view(attached_s=10.0, attaches=1), 10.0) is False
    assert restart_verdict(view(attached_s=10.0, attaches=2), 10.0) is True


def test_the_rules_read_no_clock():
    tree = ast.parse(Path(sharing_rules.__file__).read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not names & {"time", "fleet.clock", "datetime"}, names


# -- the shell and the fast simulator pass their own ``now`` ------------------------------------
class NoClock:
    def monotonic(self):
        raise AssertionError("the sharing shell read the clock on a tick")

    sleep = monotonic


class Client:
    def __init__(self, v: m.FleetView, inbox: list):
        self.v, self.inbox = v, inbox

    def work_nowait(self):
        out, self.inbox = self.inbox, []
        return out

    def latest_view(self):
        return self.v

    def put_work(self, msg):
        pass

    def put_event(self, kind, text="", data=None):
        pass


PLAN = build_plan(field_from_enu("small", [(0, 0), (30, 0), (30, 24), (0, 24)],
                                 rectangle(15, 2.5, 4, 4)), 3)


def test_the_worker_shell_rejoins_at_the_now_it_is_given(monkeypatch):
    monkeypatch.setattr(sharing, "time", NoClock())
    told = Progress(2, 0, 0, 9, (), lost=((1, 4),))
    ws = sharing.WorkSharing(1, PLAN, [1, 2, 3], Client(view(), [told]), mission_config(PLAN, 1),
                             epoch=4, started_mono_s=0.5)
    work, _more, _delegate = ws.inputs(fsm.MissionState(mode="search"), (0.0, 0.0, 3.0), 42.0)
    assert work is not None and work.lanes == () and ws.core.epoch == 5
    assert ws.rules.rejoined_s == 42.0 and ws.counts["rejoins"] == 1


def test_the_fast_simulator_runs_the_same_rules_in_simulated_time(monkeypatch):
    monkeypatch.setattr(sharing, "time", NoClock())
    sim = Sim(PLAN, "shared", seed=3, lose_at_s=20.0, lose_uav=3, max_time_s=40.0)
    sim.run()
    timing = sim.fleet.timing
    for a in sim.agents[:2]:
        assert isinstance(a.ws.rules, SharingRules) and a.ws.rules.lost == {3}
        first_lost = a.ws.rules.daemon_lost[3]  # the view that first showed 3's daemon lost
        assert 20.0 + timing.transport_lease_s <= first_lost \
            <= 20.0 + timing.transport_lease_s + timing.view_period_s + 0.25

