"""The pure lease core, message by message: grants, queue order, fencing, epochs, spoofing."""

from __future__ import annotations

from fleet.consensus import DroneCore, LeaseConfig, Now
from fleet.wire.zone import Ask, Released, ReqRef, Vote, decode, encode
from fleet.consensus.types import (
    AskReceived, ClearReceived, Entered, MustExit, NoteReceived, Occupancy, Publish, QueryVoters,
    Renewed, Reply, VoteReceived,
)
from fleet.wire.zone import Clear

ROSTER = (1, 2, 3)
CFG = LeaseConfig()


def at(t: float) -> Now:
    return Now(t, 1.7e9 + t)


class Net:
    """Three cores, perfect network, synchronous delivery; ``down`` drops a drone's traffic."""

    def __init__(self, t0: float = 10.0) -> None:
        self.t = t0
        self.cores = {u: DroneCore(u, ROSTER, ["z"], at(0.0), CFG) for u in ROSTER}
        self.down: set[int] = set()
        self.seen: dict[int, list] = {u: [] for u in ROSTER}

    def run(self, src: int, effects: list) -> None:
        for e in effects:
            self.seen[src].append(e)
            if isinstance(e, QueryVoters):
                for v, core in self.cores.items():
                    if v in self.down or src in self.down:
                        continue
                    for r in core.handle(AskReceived(7, src, e.payload), at(self.t)):
                        self.run(src, self.cores[src].handle(VoteReceived(v, r.payload), at(self.t)))
            elif isinstance(e, Publish):
                for v, core in self.cores.items():
                    if v not in self.down and src not in self.down:
                        self.run(v, core.handle(NoteReceived(src, e.payload), at(self.t)))

    def step(self, dt: float) -> None:
        end = self.t + dt
        while self.t < end - 1e-9:
            self.t += 0.05
            for u, core in self.cores.items():
                self.run(u, core.tick(at(self.t)))


def test_uncontended_request_enters_with_self_fenced_deadline() -> None:
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    entered = [e for e in net.seen[1] if isinstance(e, Entered)]
    assert entered and entered[0].deadline_mono_s == net.t + CFG.good_s
    st = net.cores[1].status("z", at(net.t))
    assert st.holding and st.epoch == 1 and abs(st.remaining_s - CFG.good_s) < 1e-9


def test_second_requester_waits_then_enters_after_release() -> None:
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    net.run(2, net.cores[2].request("z", at(net.t)))
    assert net.cores[2].status("z", at(net.t)).phase == "want"
    assert net.cores[2].status("z", at(net.t)).queue_position == 1
    net.step(0.5)
    net.run(1, net.cores[1].release("z", at(net.t)))
    net.step(0.3)
    st = net.cores[2].status("z", at(net.t))
    assert st.holding and st.epoch == 2


def test_holder_renews_and_keeps_the_zone() -> None:
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    net.step(10.0)
    assert net.cores[1].status("z", at(net.t)).holding
    assert any(isinstance(e, Renewed) for e in net.seen[1])


def test_partitioned_holder_must_exit_before_voters_expire() -> None:
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    granted_at = net.t
    net.run(2, net.cores[2].request("z", at(net.t)))
    net.down = {1}
    net.step(4.0)
    exits = [e for e in net.seen[1] if isinstance(e, MustExit)]
    assert exits and exits[0].deadline_mono_s < granted_at + CFG.lease_s
    # uav 1 reported nothing inside, so uav 2 gets the zone once every promise to 1 has expired
    assert net.cores[2].status("z", at(net.t)).holding


def test_voter_is_silent_for_one_lease_after_start() -> None:
    core = DroneCore(2, ROSTER, ["z"], at(100.0), CFG)
    ask = Ask("z", 1, 1, 1, ReqRef(1, 1), 1)
    (reply,) = core.handle(AskReceived(1, 1, encode(ask)), at(100.0 + CFG.lease_s - 0.01))
    assert isinstance(reply, Reply) and reply.vote.reason == "recovering"
    again = Ask("z", 1, 1, 2, ReqRef(1, 1), 2)  # a requester stamps every ask afresh
    (reply,) = core.handle(AskReceived(2, 1, encode(again)), at(100.0 + CFG.lease_s))
    assert reply.vote.granted


def test_voter_grants_earliest_pending_and_rejects_stale_epoch() -> None:
    core = DroneCore(3, ROSTER, ["z"], at(0.0), CFG)
    late = Ask("z", 2, 1, 50, ReqRef(50, 2), 1)
    early = Ask("z", 1, 1, 40, ReqRef(40, 1), 1)
    core.handle(AskReceived(1, 1, encode(early)), at(5.0))  # granted to 1 at epoch 1
    (r,) = core.handle(AskReceived(2, 2, encode(late)), at(5.1))
    assert r.vote.reason == "busy" and r.vote.promised == ReqRef(40, 1)
    core.handle(NoteReceived(1, encode(Released("z", 1, 1, 60, ReqRef(40, 1)))), at(5.2))
    (r,) = core.handle(AskReceived(3, 2, encode(Ask("z", 2, 1, 55, ReqRef(50, 2), 1))), at(5.3))
    assert r.vote.reason == "stale_epoch" and r.vote.epoch == 1
    (r,) = core.handle(AskReceived(4, 2, encode(Ask("z", 2, 2, 61, ReqRef(50, 2), 2))), at(5.4))
    assert r.vote.granted and r.vote.promised_epoch == 2
    assert core.statistics()["voter.stale_epoch"] == 1


def test_spoofed_sender_and_garbage_are_counted_not_raised() -> None:
    core = DroneCore(3, ROSTER, ["z"], at(0.0), CFG)
    ask = Ask("z", 1, 1, 40, ReqRef(40, 1), 1)
    assert core.handle(AskReceived(1, 2, encode(ask)), at(5.0)) == []
    vote = Vote("z", 2, 1, 1, 3, 1, ReqRef(1, 3), True, "granted")
    assert core.handle(VoteReceived(1, encode(vote)), at(5.0)) == []
    assert core.handle(NoteReceived(1, b"\xff\x00"), at(5.0)) == []
    stats = core.statistics()
    assert stats["voter.spoofed"] == 1 and stats["requester.spoofed"] == 1
    assert stats["bad_payload"] == 1


def test_drone_last_known_inside_blocks_until_operator_clear() -> None:
    core = DroneCore(3, ROSTER, ["z"], at(0.0), CFG)
    core.handle(Occupancy("z", 1, True, 10), at(5.0))
    ask = Ask("z", 2, 1, 50, ReqRef(50, 2), 1)
    (r,) = core.handle(AskReceived(1, 2, encode(ask)), at(5.0))
    assert r.vote.reason == "occupied" and r.vote.occupied == (1,)
    core.handle(ClearReceived(encode(Clear("z", 0, 0, 11, 1))), at(6.0))
    (r,) = core.handle(AskReceived(2, 2, encode(Ask("z", 2, 1, 51, ReqRef(50, 2), 2))), at(6.0))
    assert r.vote.granted


def test_zones_are_independent() -> None:
    core = DroneCore(1, ROSTER, ["a", "b"], at(0.0), CFG)
    ea = core.request("a", at(5.0))
    eb = core.request("b", at(5.0))
    assert [e.zone for e in ea + eb] == ["a", "b"]
    assert decode(ea[0].payload).zone == "a"


def test_replayed_lease_messages_and_future_stamps_are_refused_and_counted() -> None:
    core = DroneCore(3, ROSTER, ["z"], at(0.0), CFG)
    ask = Ask("z", 1, 1, 40, ReqRef(40, 1), 1)
    (r,) = core.handle(AskReceived(1, 1, encode(ask)), at(5.0))
    assert r.vote.granted
    assert core.handle(AskReceived(2, 1, encode(ask)), at(5.1)) == []  # the same ask again
    released = Released("z", 1, 1, 60, ReqRef(40, 1))
    core.handle(NoteReceived(1, encode(released)), at(5.2))
    assert core.voters["z"].promise is None
    # drone 1 asks again; an old Released of it, sent again, must not free the new promise
    (r,) = core.handle(AskReceived(3, 1, encode(Ask("z", 1, 2, 70, ReqRef(70, 1), 2))), at(5.3))
    assert r.vote.granted
    core.handle(NoteReceived(1, encode(released)), at(5.4))
    assert core.voters["z"].promise is not None and core.voters["z"].promise.req == ReqRef(70, 1)
    clear = Clear("z", 0, 0, 80, 1)
    core.handle(ClearReceived(encode(clear)), at(5.5))
    core.handle(ClearReceived(encode(clear)), at(5.6))
    # a stamp an hour ahead of this drone's clock (HLC: physical milliseconds << 16)
    hour = int((at(5.7).wall_s + 3600) * 1000) << 16
    future = Ask("z", 2, 1, hour, ReqRef(hour, 2), 1)
    assert core.handle(AskReceived(4, 2, encode(future)), at(5.7)) == []
    assert core.hlc.last.physical_ms < hour >> 16  # not adopted by this drone's clock
    stats = core.statistics()
    assert stats["replay"] == 3 and stats["future_stamp"] == 1, stats
    # a requester's votes: an old vote sent again is refused too
    req = DroneCore(1, ROSTER, ["z"], at(0.0), CFG)
    (q, *_) = req.request("z", at(10.0))
    a = decode(q.payload)
    vote = Vote("z", 2, 1, 90, 1, a.round, a.req, True, "granted")
    req.handle(VoteReceived(2, encode(vote)), at(10.01))
    req.handle(VoteReceived(2, encode(vote)), at(10.02))
    assert req.statistics()["replay"] == 1


def test_waiter_asks_on_the_expiry_edge_after_a_holder_crash() -> None:
    """Voters say when their promise runs out (``free_in_s``); a waiter asks again right then,
    not at its next retry, so a takeover costs the lease plus one tick here."""
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    expiry = net.t + CFG.lease_s  # every voter granted uav 1 now
    net.step(0.1)
    net.run(2, net.cores[2].request("z", at(net.t)))  # retries at +0.25 k: none near the expiry
    net.down = {1}  # the holder's daemon dies, without a Released
    entered_at = None
    for _ in range(100):
        net.step(0.05)
        if net.cores[2].status("z", at(net.t)).holding:
            entered_at = net.t
            break
    assert entered_at is not None
    assert expiry <= entered_at < expiry + 0.06, (entered_at, expiry)
    assert net.cores[2].statistics().get("requester.edge_asks", 0) >= 1, net.cores[2].statistics()


def test_vote_says_when_the_voter_is_free_again() -> None:
    core = DroneCore(2, ROSTER, ["z"], at(0.0), CFG)
    t = CFG.lease_s + 1.0
    a1, a3 = Ask("z", 1, 1, 1, ReqRef(1, 1), 1), Ask("z", 3, 1, 2, ReqRef(2, 3), 1)
    (r1,) = core.handle(AskReceived(1, 1, encode(a1)), at(t))
    (r3,) = core.handle(AskReceived(2, 3, encode(a3)), at(t + 1.0))
    assert r1.vote.granted and r3.vote.reason == "busy"
    assert abs(r3.vote.free_in_s - (CFG.lease_s - 1.0)) < 1e-6
    (rec,) = DroneCore(3, ROSTER, ["z"], at(0.0), CFG).handle(AskReceived(3, 1, encode(a1)),
                                                               at(1.0))
    assert rec.vote.reason == "recovering" and abs(rec.vote.free_in_s - (CFG.lease_s - 1.0)) < 1e-6


def test_the_edge_waits_for_the_voters_that_answer_not_for_a_dead_one() -> None:
    """With the holder's own voter dead, the quorum is the two others: the later of their two
    expiries is the edge (a dead voter is not counted as free)."""
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    net.step(0.05)
    net.cores[3].voters["z"].promise.expires_mono_s += 0.08  # voter 3 granted a little later
    expiry_3 = net.cores[3].voters["z"].promise.expires_mono_s
    net.step(0.05)
    net.run(2, net.cores[2].request("z", at(net.t)))
    del net.cores[1]  # the holder's daemon, and with it its voter, is gone
    entered_at = None
    for _ in range(100):
        net.step(0.05)
        if net.cores[2].status("z", at(net.t)).holding:
            entered_at = net.t
            break
    assert entered_at is not None and expiry_3 <= entered_at < expiry_3 + 0.06, \
        (entered_at, expiry_3)


def test_the_edge_keeps_a_voters_last_answer_when_one_ask_went_unanswered() -> None:
    """A voter whose answer to the latest ask is missing (lost, or slow on a loaded machine)
    still counts by its previous answer: the waiter asks on the expiry edge, not at the retry
    after it (the campaign saw one takeover of 2.38 s for a 1.5 s lease)."""
    net = Net()
    net.run(1, net.cores[1].request("z", at(net.t)))
    expiry = net.t + CFG.lease_s
    net.step(0.1)
    net.run(2, net.cores[2].request("z", at(net.t)))
    del net.cores[1]  # the holder's daemon, and with it its voter, is gone
    req, dropped, entered_at = net.cores[2].requesters["z"], False, None
    for _ in range(200):
        due = req.next_ask
        if not dropped and net.t < due <= net.t + 0.05 and due < expiry < due + CFG.retry_s - 0.1:
            net.down, dropped = {3}, True  # voter 3 misses this one ask, the last before expiry
        net.step(0.05)
        net.down = set()
        if net.cores[2].status("z", at(net.t)).holding:
            entered_at = net.t
            break
    assert dropped and entered_at is not None
    assert expiry <= entered_at < expiry + 0.06, (entered_at, expiry)



def test_the_edge_outlives_a_yield() -> None:
    """A waiter granted by its own voter while another voter still holds the crashed holder's
    promise yields its vote when the round closes; that voter's answer said when it is free,
    and the waiter must still ask right then, not at its next retry (before, the yield forgot
    every answer, and with them the edge)."""
    from dataclasses import replace

    from fleet.clock import HybridClock
    from fleet.consensus.requester import EDGE_S, Requester

    cfg = replace(CFG, retry_s=0.5)  # a retry well after the round's end, so a missed edge shows
    hlc = HybridClock()
    req = Requester(2, "z", frozenset(ROSTER), cfg, hlc)
    (ask_fx,) = req.request(at(0.0))
    ask = decode(ask_fx.payload)
    holder = ReqRef(1, 1)  # the crashed holder's request, earlier than ours

    def vote(uav: int, granted: bool, free_in_s: float) -> Vote:
        return Vote("z", uav, ask.epoch, hlc.now(1.7e9).pack(), 2, ask.round, ask.req, granted,
                    "granted" if granted else "busy", ask.req if granted else holder,
                    ask.epoch if granted else ask.epoch - 1, holder, (), free_in_s)

    req.on_vote(2, vote(2, True, CFG.lease_s), at(0.001))  # our own voter: its promise ran out
    req.on_vote(3, vote(3, False, 0.09), at(0.19))  # voter 3: free at 0.28; voter 1 is dead
    out = req.tick(at(0.2))  # the round closes: an earlier request is known, so we yield
    assert any(isinstance(e, Publish) and e.key_suffix == "lease/2" for e in out)
    assert req.stats["yielded"] == 1
    asks = [t / 1000 for t in range(201, 500)
            if any(isinstance(e, QueryVoters) for e in req.tick(at(t / 1000)))]
    assert asks and 0.28 + EDGE_S <= asks[0] < 0.29, asks[:3]
