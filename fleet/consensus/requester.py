"""One drone's requester for one zone: asks, counts votes, self-fences, renews, yields (pure).

Rules (docs/zone-lease.md section 4):

- a request is ``ReqRef(stamp, uav)`` with the HLC stamp taken at :meth:`request`; it keeps that
  stamp (and so its place in every queue) until it is released or lost;
- each Ask is a numbered round; a granted Vote answering round ``r`` is good until
  ``sent[r] + lease_s * (1 - drift) - margin_s`` on this drone's clock, before the voter's own
  expiry (the voter started its timer after we sent);
- it holds while a majority of the roster has good votes at its epoch; it enters only with
  ``min_enter_s`` left and only when no voter reports another drone inside; it renews below
  ``renew_below_s`` and says MustExit ``exit_lead_s`` before its own expiry;
- not holding at the end of a round, it yields its votes when a voter knows an earlier request,
  and proposes a higher epoch when a voter answered ``stale_epoch``;
- waiting, it asks every ``retry_s``, and sooner on the *expiry edge*: when a quorum of voters
  will be free by what they said (``Vote.free_in_s``), so a takeover after a holder's crash
  costs the lease plus about one round trip, not plus a retry period.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from fleet.clock import Hlc, HybridClock
from fleet.wire.zone import Ask, Held, Released, ReqRef, Vote, Yielded
from fleet.consensus.types import Effect, Entered, LeaseConfig, MustExit, Now, Publish
from fleet.consensus.types import QueryVoters, Renewed

EDGE_S = 0.002  # ask this long after the edge (voters expire their promise on their own clock)


@dataclass(frozen=True)
class LeaseStatus:
    zone: str
    phase: str  # idle | want | hold
    holding: bool
    remaining_s: float  # until this drone's own (self-fenced) expiry; 0 unless holding
    epoch: int
    queue_position: int  # earlier requests known from the last votes; 0 = first
    votes: int


class Requester:
    def __init__(
        self, uav: int, zone: str, roster: frozenset[int], cfg: LeaseConfig, hlc: HybridClock
    ) -> None:
        self.uav, self.zone, self.roster, self.cfg, self.hlc = uav, zone, roster, cfg, hlc
        self.quorum = len(roster) // 2 + 1
        self.phase = "idle"
        self.req: ReqRef | None = None
        self.epoch = 0
        self.max_epoch = 0
        self.round = 0
        self.stats: Counter[str] = Counter()
        self._reset()

    def _reset(self) -> None:
        self.sent: dict[int, float] = {}  # round -> when asked, for the votes that may count
        self.asked: dict[int, float] = {}  # the same, kept across a Yielded (for the edge)
        self.latest: dict[int, int] = {}
        self.views: dict[int, Vote] = {}
        self.votes: dict[int, tuple[int, float]] = {}  # voter -> (epoch, good until)
        self.fence = 0.0
        self.next_ask = float("inf")
        self.round_until = float("-inf")
        self.closed = True
        self.answered: set[int] = set()
        self.yield_flag = self.bump_flag = False
        self.free_at: dict[int, float] = {}  # voter -> when it said it may vote again
        self.edge = False  # next_ask is an expiry edge
        self.stale = False  # a voter has an epoch at or above mine for someone else
        self.last_sent = float("-inf")

    # ---- the worker's API -----------------------------------------------------------------

    def request(self, now: Now) -> list[Effect]:
        if self.phase != "idle":
            return []
        self._reset()
        self.phase = "want"
        self.req = ReqRef(self.hlc.now(now.wall_s).pack(), self.uav)
        self.epoch = self.max_epoch + 1
        return self._ask(now)

    def release(self, now: Now) -> list[Effect]:
        """The worker is out of the zone (or no longer wants it): free the votes."""
        if self.phase == "idle" or self.req is None:
            return []
        msg = Released(self.zone, self.uav, self.epoch, self.hlc.now(now.wall_s).pack(), self.req)
        self.phase, self.req = "idle", None
        self._reset()
        return [Publish(self.zone, f"lease/{self.uav}", msg)]

    def abandon(self) -> None:
        """Stop wanting or renewing without a Released: the worker is gone and may still be
        inside, so the voters' promises must run out on their own (as after a MustExit)."""
        if self.phase != "idle":
            self.stats["abandoned"] += 1
        self.phase, self.req = "idle", None
        self._reset()

    def status(self, now: Now) -> LeaseStatus:
        holding = self.phase == "hold" and now.mono_s < self.fence - self.cfg.exit_lead_s
        earlier: set[ReqRef] = set()
        if self.req is not None and self.phase == "want":
            for v in self.views.values():
                earlier |= {r for r in (v.head, v.promised) if r is not None and r < self.req}
        return LeaseStatus(
            self.zone, self.phase, holding, max(0.0, self.fence - now.mono_s) if holding else 0.0,
            self.epoch, len(earlier), len(self._good_bounds(now)),
        )

    # ---- events ---------------------------------------------------------------------------

    def on_vote(self, sender: int, v: Vote, now: Now) -> list[Effect]:
        if sender not in self.roster or sender != v.uav:
            self.stats["spoofed"] += 1
            return []
        if self.phase == "idle" or v.to_uav != self.uav or v.req != self.req or v.round not in self.sent:
            self.stats["unexpected_vote"] += 1
            return []
        self.hlc.observe(Hlc.unpack(v.stamp), now.wall_s)
        self.max_epoch = max(self.max_epoch, v.epoch, v.promised_epoch)
        if v.round == self.round:
            self.answered.add(sender)
        if v.round < self.latest.get(sender, 0):
            self.stats["late_vote"] += 1
            return []
        self.latest[sender] = v.round
        self.views[sender] = v
        # free for me from when I asked (granted or free), or from when it said its promise
        # to someone else (or its recovery) ends
        self.free_at[sender] = (self.sent[v.round] if v.granted or v.free_in_s <= 0.0
                                else now.mono_s + v.free_in_s)
        if self.phase == "want" and (v.epoch > self.epoch or (
                v.promised not in (None, self.req) and v.promised_epoch >= self.epoch)):
            self.stale = True  # this voter would say stale_epoch when free: propose higher
        if v.granted:
            self.votes[sender] = (v.promised_epoch, self.sent[v.round] + self.cfg.good_s)
        else:
            self.votes.pop(sender, None)
            self.bump_flag |= v.reason == "stale_epoch"
        assert self.req is not None
        if any(r is not None and r < self.req for r in (v.head, v.promised)):
            self.yield_flag = True
        return self._evaluate(now)

    def on_note(self, note: Held | Released | Yielded, now: Now) -> list[Effect]:
        self.hlc.observe(Hlc.unpack(note.stamp), now.wall_s)
        self.max_epoch = max(self.max_epoch, note.epoch)
        if isinstance(note, Released) and self.phase == "want" and note.uav != self.uav:
            self.next_ask = now.mono_s  # the zone may be free: ask again at once
            return self.tick(now)
        return []

    def tick(self, now: Now) -> list[Effect]:
        t = now.mono_s
        if self.phase == "hold":
            if t >= self.fence - self.cfg.exit_lead_s:
                out: list[Effect] = [MustExit(self.zone, self.epoch, self.fence, "lease_lost")]
                self.stats["lost"] += 1
                self.phase, self.req = "idle", None  # no Released: let voters' promises run out
                self._reset()
                return out
            if self.fence - t < self.cfg.renew_below_s and self._round_closed(t) and t >= self.next_ask:
                return self._ask(now)
            return []
        if self.phase != "want":
            return []
        out = []
        if self._round_closed(t) and not self.closed:
            self.closed = True
            if self.bump_flag and self.max_epoch >= self.epoch:
                self.epoch = self.max_epoch + 1
                self.next_ask = t
            elif self.yield_flag and self.votes:
                assert self.req is not None
                stamp = self.hlc.now(now.wall_s).pack()
                out.append(Publish(self.zone, f"lease/{self.uav}",
                                   Yielded(self.zone, self.uav, self.epoch, stamp, self.req,
                                           self.round)))
                self.votes.clear()
                # Votes still in flight answer rounds sent before the Yielded: the voters take
                # them back when it arrives, so they must not count (found by SPIN).
                self.sent.clear()
                self.stats["yielded"] += 1
            self.bump_flag = self.yield_flag = False
        edge = self._edge(t)
        if edge is not None and edge + EDGE_S < self.next_ask:
            self.next_ask = edge + EDGE_S  # the expiry edge comes before the next retry
            self.edge = True
            self.stats["edge_asks"] += 1
        # an edge ask does not wait for the round to close: with a voter dead (the crashed
        # holder's own) no round closes before round_s; rounds may overlap, each counts alone
        if (self._round_closed(t) or self.edge) and t >= self.next_ask:
            out += self._ask(now)
        return out

    # ---- internals --------------------------------------------------------------------------

    def _round_closed(self, t: float) -> bool:
        return t >= self.round_until or len(self.answered) >= len(self.roster)

    def _ask(self, now: Now) -> list[Effect]:
        assert self.req is not None
        t = now.mono_s
        if self.phase == "want" and self.stale:
            # ask above the epochs the voters told of, or the first ask after their promise
            # runs out is refused stale_epoch and the bump waits for the round's end
            self.epoch, self.stale = max(self.epoch, self.max_epoch + 1), False
            self.stats["early_bumps"] += 1
        self.round += 1
        self.sent = {r: s for r, s in self.sent.items() if s > t - self.cfg.lease_s}
        self.sent[self.round] = t
        self.asked = {r: s for r, s in self.asked.items() if s > t - self.cfg.lease_s}
        self.asked[self.round] = t
        self.round_until, self.closed, self.answered = t + self.cfg.round_s, False, set()
        self.next_ask = t + self.cfg.retry_s
        self.edge = False
        self.last_sent = t
        ask = Ask(self.zone, self.uav, self.epoch, self.hlc.now(now.wall_s).pack(), self.req,
                  self.round)
        self.stats["asks"] += 1
        return [QueryVoters(self.zone, ask, self.cfg.round_s)]

    def _edge(self, t: float) -> float | None:
        """When a quorum of voters will be free by their answers, if that is after my last ask;
        else None.  A voter counts by its answer to my last ask, or, when that one is missing
        (lost, or late on a loaded machine), by an earlier answer of the last lease that said it
        would be free only after my last ask (so one lost vote does not put a takeover off to
        the next retry).  A voter that did not answer an ask it should have been free for (dead,
        perhaps the crashed holder's own) does not count as ever free."""
        def free_at(u: int) -> float:
            r = self.latest.get(u)
            if u not in self.free_at or r not in self.asked:
                return float("inf")
            if r == self.round or self.free_at[u] > self.last_sent:
                return self.free_at[u]
            return float("inf")

        times = sorted(free_at(u) for u in self.roster)
        edge = times[self.quorum - 1]
        return edge if self.last_sent < edge < float("inf") else None

    def _occupants(self, now: Now) -> set[int]:
        """Drones that a voter reports inside, from answers to recent asks only."""
        recent = now.mono_s - self.cfg.pending_ttl_s
        return {u for v in self.views.values() if self.sent.get(v.round, recent - 1) > recent
                for u in v.occupied if u != self.uav}

    def _good_bounds(self, now: Now) -> list[float]:
        return sorted((b for e, b in self.votes.values() if e == self.epoch and b > now.mono_s),
                      reverse=True)

    def _evaluate(self, now: Now) -> list[Effect]:
        bounds = self._good_bounds(now)
        if len(bounds) < self.quorum:
            return []
        good = bounds[self.quorum - 1]
        if self.phase == "want":
            others = self._occupants(now)
            if good - now.mono_s < self.cfg.min_enter_s or others:
                return []
            self.phase, self.fence = "hold", good
            assert self.req is not None
            self.stats["entered"] += 1
            held = Held(self.zone, self.uav, self.epoch, self.hlc.now(now.wall_s).pack(), self.req,
                        round(good - now.mono_s, 3))
            # Held goes to observers only (``held/<uav>``: the daemons do not subscribe to it;
            # no voter needs it, SPIN's model has none), so an acquisition costs 3(N-1)
            # messages on the fleet network: N-1 asks, N-1 votes, N-1 Released.
            return [Entered(self.zone, self.epoch, good),
                    Publish(self.zone, f"held/{self.uav}", held)]
        if self.phase == "hold" and good > self.fence:
            self.fence = good
            return [Renewed(self.zone, self.epoch, good)]
        return []
