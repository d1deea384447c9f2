"""The work-sharing core, :class:`SharingCore`: one drone's lanes and its claims on live peers.

Work is counted in lanes of the common plan (``build_plan`` gives every drone the same lane ids)
plus *spot lanes* (ids from ``uav * SPOT_BASE``): a disc seen and left for later, or handed to an
idle peer.  Each drone owns an ordered list of remaining lanes; only the owner hands a lane to
someone else, so a lane has one owner at a time and no lane is flown twice on purpose.  This
module is the live drones' side: each drone's ``Progress``, a finished drone's ``Claim`` on the
tail of the busiest peer's list, the victim's ``ClaimReply``, hand-overs and retirement.  The
records of gone drones and how their lanes are split: :mod:`fleet.mission.gone`; the core keeps
one and takes its share.  Pure: data and ``now`` in, effects (``Send``, ``Work``) out.

The protocol and what it asks of its transport: ``docs/mission.md``, "The work-sharing protocol
core".
"""

from __future__ import annotations

import math

import msgspec

from fleet.mission import spots as spot_plan
from fleet.mission.gone import Grant, RecordKey, Records
from fleet.wire.work import SPOT_BASE, Adopt, Claim, ClaimReply, Message, Progress, Xy

__all__ = ["SPOT_BASE", "Adopt", "Claim", "ClaimReply", "Effect", "Message", "Progress", "Send",
           "SharingCore", "Work"]


class Send(msgspec.Struct, frozen=True):
    """Publish ``msg`` to every peer (an effect of the core, never itself sent)."""

    msg: Message


class Work(msgspec.Struct, frozen=True):
    """My remaining lanes are now ``lanes`` (in order), then the ``spots`` (spot searches)."""

    lanes: tuple[int, ...]
    spots: tuple[Xy, ...] = ()


Effect = Send | Work


class SharingCore:
    """One drone's side of the protocol.  ``lanes_of[uav]`` is the plan's initial assignment."""

    def __init__(self, me: int, lanes_of: dict[int, tuple[int, ...]],
                 lane_ends: dict[int, tuple[Xy, Xy]], epoch: int = 0,
                 claim_timeout_s: float = 3.0, speed_m_s: float = 2.0,
                 rejoin: bool = False, drop_xy: Xy = (0.0, 0.0)) -> None:
        self.me = me
        self.epoch = epoch
        self.version = 0
        self.rejoin = rejoin  # a restart: no lanes of my own, my previous epoch's are the others'
        self.own: list[int] = [] if rejoin else list(lanes_of[me])
        self.spots: list[Xy] = []
        self.lane_ends = dict(lane_ends)
        self.spot_cost_s = 40.0  # what a handed-over disc costs its courier, for the estimates
        self.seq = 0
        self.views = {u: Progress(u, 0, 0, 0, tuple(ls)) for u, ls in lanes_of.items()}
        self.live = set(lanes_of)
        self.records = Records(me, rejoin)  # the gone drones: lost or retired, and who came back
        self.planned = frozenset() if rejoin else frozenset(lanes_of[me])
        # my share of the records' lanes, as last computed: (lane, (uav, epoch) of its record)
        self.adopted: tuple[tuple[int, RecordKey], ...] = ()
        self.adopted_spots: tuple[Xy, ...] = ()
        self.grants: dict[int, set[Grant]] = {u: set() for u in lanes_of}
        self.done: set[int] = set()
        self.given_to: dict[int, int] = {}  # lane -> the drone I last granted it to
        self.pending: tuple[Claim, float] | None = None
        self._spot_wish: tuple[int, tuple[int, ...]] | None = None  # the assignment's claim
        self.claim_timeout_s = claim_timeout_s
        self.speed_m_s = speed_m_s
        self.drop_xy = drop_xy  # where every spot is delivered (the plan's drop_xy)
        self.busy_s = 0.0
        self.spot_seq = 0
        self.pos: Xy = (0.0, 0.0)
        self.carrying = False
        self.retired = False  # gone home (or landed): hands its lanes back, claims nothing
        self.stats = {"claims": 0, "granted": 0, "refused": 0, "stale": 0, "late": 0}

    # ---- local side -------------------------------------------------------------------
    def length_m(self, lanes) -> float:
        return sum(math.dist(*self.lane_ends[ln]) for ln in lanes if ln in self.lane_ends)

    def _progress(self) -> Send:
        self.seq += 1
        spots = tuple((ln, *self.lane_ends[ln][0]) for ln in self.own
                      if ln >= SPOT_BASE and ln in self.lane_ends)
        lost = self.records.lost(self.live)
        p = Progress(self.me, self.epoch, self.version, self.seq, tuple(self.own), self.pos[0],
                     self.pos[1], self.carrying, self.busy_s, spots, self.retired,
                     tuple(sorted(self.done - self.planned)), self.rejoin, lost)
        self.views[self.me] = p
        return Send(p)

    def lane_done(self, lane_id: int, now: float) -> list[Effect]:
        """The mission FSM reported ``LaneDone``."""
        self.done.add(lane_id)
        out: list[Effect] = []
        if lane_id in self.own and not self.retired:
            self.own.remove(lane_id)
            self.version += 1
            if lane_id < SPOT_BASE and self.own and all(ln >= SPOT_BASE for ln in self.own):
                out = self._spots_in_order(True)  # the search is over: which spot first
        return out + [self._progress()] + self.tick(now)

    def report(self, pos: Xy, carrying: bool, now: float, busy_s: float = 0.0) -> list[Effect]:
        """Where the drone is, whether it carries a disc and how long it expects to be busy off its
        lanes; the shell calls this about once a second."""
        self.pos, self.carrying, self.busy_s = pos, carrying, busy_s
        return [self._progress()] + self.tick(now)

    def retire(self, now: float) -> list[Effect]:
        """The FSM has left the search for good (going home, landing, landed, aborted): hand the
        lanes left back to the survivors.  Final for this epoch; calling it again does nothing."""
        if self.retired:
            return []
        self.retired = True
        self.pending = None
        self.version += 1
        return [self._progress()]

    def survivors(self) -> list[int]:
        """The drones the records' lanes go to (:meth:`Records.survivors` of the active ones)."""
        return self.records.survivors(self.active())

    def active(self) -> set[int]:
        """Live drones that may still fly lanes (me included unless I retired)."""
        out = self.live - set(self.records.retired_of)
        return out - {self.me} if self.retired else out

    @property
    def rejoined(self) -> set[int]:
        """The drones back from the dead (a new epoch after a loss; me, when I am a restart)."""
        return self.records.rejoined

    def spot_done(self, spot: Xy) -> None:
        if spot in self.spots:
            self.spots.remove(spot)

    def hand_over(self, xy: Xy, now: float) -> list[Effect]:
        """A disc this drone saw and leaves for later: a spot lane at the end of its own list,
        which an idle peer may claim first.  If nobody does, this drone collects it itself when
        its lanes are done."""
        if self.retired:
            return []
        self.spot_seq += 1
        sid = self.me * SPOT_BASE + self.spot_seq
        self.lane_ends[sid] = (xy, xy)
        first_spot = next((i for i, ln in enumerate(self.own) if ln >= SPOT_BASE), len(self.own))
        self.own.insert(max(first_spot, min(1, len(self.own))), sid)  # newest first: nearest
        self.version += 1
        return [self._progress(), Work(tuple(self.own), tuple(self.spots))]

    def idle_peers(self) -> int:
        """Live peers with nothing to do, less the spots already waiting for one: a disc seen now
        is worth handing over when this is positive."""
        active = self.active()
        idle = sum(1 for u in active if u != self.me and not self.views[u].lanes
                   and not self.views[u].carrying and self.views[u].busy_s == 0.0)
        waiting = sum(len(self.views[u].spots) for u in active | {self.me})
        return idle - waiting

    def more_work_expected(self) -> bool:
        """True while some other active drone still has lanes (so work may still come to me); the
        frozen list of a retired drone is not its work but the survivors'."""
        return any(self.views[u].lanes for u in self.active() if u != self.me) \
            or self.pending is not None

    def tick(self, now: float) -> list[Effect]:
        if self.pending is not None and now - self.pending[1] > self.claim_timeout_s:
            self.pending = None
        if self.spots or self.pending is not None or self.retired \
                or any(ln < SPOT_BASE for ln in self.own[1:]):  # still searching
            return []
        out = self._spots_in_order(False)
        claim = self._choose_claim()
        if claim is None:
            return out
        self.pending = (claim, now)
        self.stats["claims"] += 1
        return out + [Send(claim)]

    def _spots_in_order(self, first_open: bool) -> list[Effect]:
        """Order my open spots by the common assignment (:func:`spot_plan.plan`): mine first,
        the peers' last; keep the claim it gives me for :meth:`_choose_claim`."""
        me = Progress(self.me, self.epoch, self.version, self.seq, tuple(self.own), self.pos[0],
                      self.pos[1], self.carrying, self.busy_s)
        first_open = first_open or spot_plan.open_from(self.own, self.carrying) == 0
        peers = [self.views[u] for u in sorted(self.active() - {self.me})]
        self._spot_wish, order = spot_plan.plan(me, peers, self.lane_ends, self.drop_xy,
                                                self.speed_m_s, self.spot_cost_s, first_open)
        if not order or tuple(ln for ln in self.own if ln in order) == order:
            return []
        k = 0 if first_open else 1
        self.own = self.own[:k] + [ln for ln in self.own[k:] if ln not in order] + list(order)
        return [self._progress(), Work(tuple(self.own), tuple(self.spots))]

    def _finish_s(self, v: Progress) -> float:
        return v.busy_s + self.length_m(v.lanes) / self.speed_m_s + self.spot_cost_s * len(v.spots)

    def _choose_claim(self) -> Claim | None:
        if self.own:  # only a drone with nothing left claims: no spot is traded back and forth
            return None
        peers = sorted(self.active() - {self.me})
        if self._spot_wish is not None:  # the spots the common assignment gives me
            victim, take = self._spot_wish
            return Claim(self.me, self.epoch, victim, self.views[victim].version, take)
        best = None
        for u in peers:
            v = self.views[u]
            if len([ln for ln in v.lanes[1:] if ln < SPOT_BASE]) < 1:
                continue
            left = self._finish_s(v)
            if best is None or left > best[0] + 1e-9:
                best = (left, v)
        if best is None:
            return None
        total, v = best
        tail = [ln for ln in v.lanes[1:] if ln < SPOT_BASE]  # spots: the assignment's
        take: list[int] = []
        v_s = total
        while tail:
            cand = [tail[-1]] + take
            far = self.lane_ends[cand[-1]][1]
            mine = self.busy_s + (math.dist(self.pos, far) + self.length_m(cand)) / self.speed_m_s
            theirs = v_s - self.length_m([tail[-1]]) / self.speed_m_s
            if mine > theirs and take:
                break
            if mine >= total:  # not even one lane is worth flying over for
                return None
            take = cand
            v_s = theirs
            tail.pop()
        if not take:
            return None
        return Claim(self.me, self.epoch, v.uav, v.version, tuple(take))

    # ---- messages ----------------------------------------------------------------------
    def receive(self, msg: Message, now: float) -> list[Effect]:
        if isinstance(msg, Progress):
            return self._on_progress(msg, now)
        if isinstance(msg, Claim):
            return self._on_claim(msg, now)
        if isinstance(msg, ClaimReply):
            return self._on_reply(msg, now)
        if isinstance(msg, Adopt):
            return self._on_adopt(msg, now)
        return []

    def _on_progress(self, p: Progress, now: float) -> list[Effect]:
        if p.uav == self.me or p.uav not in self.views:
            return []
        old = self.views[p.uav]
        if (p.epoch, p.seq) <= (old.epoch, old.seq):
            self.stats["stale"] += 1
            return []
        out: list[Effect] = []
        recs = self.records
        k = recs.gone.get(p.uav)
        if p.rejoined and p.epoch > old.epoch and (k is None or k.epoch < old.epoch):
            out = self.peer_lost(p.uav, now)  # its previous epoch is gone: a record, as if lost
        k = recs.gone.get(p.uav)
        news: set[int] = set()
        if k is not None and p.epoch > k.epoch:
            self.live.add(p.uav)  # restarted (a new epoch): live again, its old work stays adopted
            recs.back(p.uav)
        elif k is not None and p.uav not in self.live:
            return []  # lost: what it says now is not heard by all, its record stands
        self.views[p.uav] = p
        for sid, x, y in p.spots:
            self.lane_ends[sid] = ((x, y), (x, y))
        if p.retired and p.uav not in recs.rejoined:
            if recs.mark_retired(p.uav, p.epoch, self.views, self.live, self.grants):
                news.add(p.uav)
            if recs.late_grant(p):  # a grant that reached it after it retired, handed back
                news.add(p.uav)
        if news:
            return out + self._reassign(news) + self.tick(now)
        return out + self.tick(now)

    def _on_claim(self, c: Claim, now: float) -> list[Effect]:
        if c.victim != self.me:
            return []
        rest = set(self.own[spot_plan.open_from(self.own, self.carrying):])
        ok = (not self.retired and c.victim_version == self.version and c.claimer in self.active()
              and len(c.lanes) > 0 and all(ln in rest for ln in c.lanes))
        if not ok:
            self.stats["refused"] += 1
            return [Send(ClaimReply(self.me, self.version, c.claimer, c.lanes, False))]
        self.own = [ln for ln in self.own if ln not in c.lanes]
        self.version += 1
        self.stats["granted"] += 1
        self.grants[self.me].add((self.version, c.lanes))
        self.given_to.update(dict.fromkeys(c.lanes, c.claimer))
        return [Send(ClaimReply(self.me, self.version, c.claimer, c.lanes, True)), self._progress(),
                Work(tuple(self.own), tuple(self.spots))]

    def _on_reply(self, r: ClaimReply, now: float) -> list[Effect]:
        if r.accepted and r.victim in self.grants:
            self.grants[r.victim].add((r.version, r.lanes))
        if r.claimer != self.me:
            return []
        claim = self.pending[0] if self.pending is not None else None
        if claim is not None and claim.victim == r.victim and claim.lanes == r.lanes:
            self.pending = None
        elif r.accepted:
            return self._late_grant(r)
        else:
            return []
        if not r.accepted:
            return []
        lanes = list(r.lanes)
        if lanes and self.lane_ends and all(ln < SPOT_BASE for ln in lanes):  # spots: in the
            first, last = self.lane_ends[lanes[0]][0], self.lane_ends[lanes[-1]][1]  # plan's order
            if math.dist(self.pos, last) < math.dist(self.pos, first):
                lanes.reverse()  # start from the end nearest to me
        # own is empty when claiming; lanes adopted meanwhile (a loss) stay, first
        self.own = [ln for ln in self.own if ln not in lanes] + lanes
        self.version += 1
        return [self._progress(), Work(tuple(self.own), tuple(self.spots))]

    def _late_grant(self, r: ClaimReply) -> list[Effect]:
        """A grant that comes after its claim timed out (a slow link): the victim has given the
        lanes away to me, so they are mine, or nobody would fly them.  Lanes done or granted on
        by me since (a duplicate of an old reply) are not taken again."""
        given = {ln for _v, lanes in self.grants[self.me] for ln in lanes}
        new = [ln for ln in r.lanes if ln not in self.own and ln not in self.done
               and ln not in given]
        if not new:
            return []
        self.stats["late"] += 1
        self.own += new
        self.version += 1
        return [self._progress(), Work(tuple(self.own), tuple(self.spots))]

    # ---- gone drones: lost or retired (their records: fleet.mission.gone) -------------------
    def peer_lost(self, uav: int, now: float) -> list[Effect]:
        if uav == self.me or uav not in self.live:
            return []
        self.live.discard(uav)
        if self.pending is not None and self.pending[0].victim == uav:
            self.pending = None
        if not self.records.lose(self.views[uav], self.grants[uav]):
            return self.tick(now)  # retired before: its record stands, the same survivors
        return self._reassign({uav}) + self.tick(now)

    def _on_adopt(self, a: Adopt, now: float) -> list[Effect]:
        if a.lost in self.grants:
            self.grants[a.lost] |= set(a.grants)
        news, answer = self.records.hear(a, self.views, self.live, self.grants)
        if news:
            return self._reassign(news)
        return [Send(self._adopt(a.lost))] if answer else []  # the sender knows less: tell it

    def _adopt(self, uav: int) -> Adopt:
        return self.records.adopt(uav, self.epoch if self.retired else None)

    def shares(self) -> tuple[dict[int, tuple[int, ...]], list[tuple[int, Xy]]]:
        """Who owns the lanes of the records (survivor -> lanes) and their spots (survivor, spot),
        from this drone's knowledge alone."""
        owners, spots = self._shares()
        return {u: tuple(ln for ln, _ in ls) for u, ls in owners.items()}, spots

    def _shares(self):
        taken = set(self.done).union(*(v.flown for v in self.views.values()))
        return self.records.shares(self.survivors(), sorted(self.views), taken, self.length_m)

    def _reassign(self, news: set[int]) -> list[Effect]:
        """Announce the records in ``news`` and take my share of all records' lanes (a retired
        drone takes none: its list stays frozen, the others route it)."""
        out: list[Effect] = [Send(self._adopt(g)) for g in sorted(news)]
        if self.retired:
            return out
        owners, spot_list = self._shares()
        share = owners.get(self.me, ())
        share_lanes = {ln for ln, _ in share}
        spots = tuple(s for u, s in spot_list if u == self.me)
        old, old_spots = set(self.adopted), set(self.adopted_spots)
        old_lanes = {ln for ln, _ in old}
        kept = [ln for ln in self.own if ln not in old_lanes or ln in share_lanes]
        # a lane adopted before, then granted away, and now in a newer record is mine again;
        # so is one I granted to a drone now gone that no live drone reports holding (its
        # records route it to me: nobody else takes it)
        held = {ln for u in self.live if u != self.me for ln in self.views[u].lanes}
        self.own = kept + [ln for ln, key in share if ln not in self.done and ln not in kept and (
            (ln, key) not in old or (self.given_to.get(ln, self.me) not in self.live
                                     and ln not in held))]
        unplaced = [ln for ln in self.own if ln >= SPOT_BASE and ln not in self.lane_ends]
        if unplaced:  # a gone drone's spot lane named by an Adopt before its Progress reached me
            self.stats["unplaced"] = self.stats.get("unplaced", 0) + len(unplaced)
            self.own = [ln for ln in self.own if ln not in unplaced]
        self.spots = [s for s in self.spots if s not in old_spots or s in spots] + \
            [s for s in spots if s not in old_spots]
        self.adopted, self.adopted_spots = tuple(share), spots
        self.version += 1
        return out + [self._progress(), Work(tuple(self.own), tuple(self.spots))]
