"""One drone's voter for one zone: a promise with an expiry, a queue, occupancy (pure).

Rules (docs/zone-lease.md section 3):

- the voter promises its vote to at most one request at a time, for ``lease_s`` on its own
  monotonic clock from the moment it grants (renewed on every Ask of that same request);
- a free voter grants only to the earliest pending request it knows, ``(stamp, uav)``;
- it grants only at an epoch above every epoch it has granted before (the same request may
  re-ask at the same epoch or upgrade to a higher one);
- it grants nothing while a drone other than the asker is last known inside the zone;
- after a (re)start it is silent for ``recovery_s``: every promise it may have made before has
  expired by then, so forgetting them is safe;
- messages whose sender does not match the key they came on, or senders outside the roster, are
  dropped and counted; so are stale epochs and stale requests.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from fleet.clock import Hlc, HybridClock
from fleet.wire.zone import Ask, Clear, Held, Released, ReqRef, Vote, Yielded
from fleet.consensus.types import LeaseConfig, Now, Reply


@dataclass
class Promise:
    req: ReqRef
    epoch: int
    expires_mono_s: float
    round: int = 0  # the ask round it was (last) granted for


class Voter:
    def __init__(
        self, uav: int, zone: str, roster: frozenset[int], cfg: LeaseConfig, hlc: HybridClock,
        now: Now,
    ) -> None:
        self.uav, self.zone, self.roster, self.cfg, self.hlc = uav, zone, roster, cfg, hlc
        self.ready_mono_s = now.mono_s + cfg.recovery_s
        self.promise: Promise | None = None
        self.epoch = 0  # the highest epoch promised (or seen held)
        self.epoch_req: ReqRef | None = None  # the request that epoch belongs to
        self.pending: dict[int, tuple[ReqRef, float]] = {}  # uav -> (request, last asked)
        self.inside: dict[int, tuple[bool, int]] = {}  # uav -> (inside?, report stamp)
        self.stats: Counter[str] = Counter()

    # ---- queries ------------------------------------------------------------------------

    def on_ask(self, query_id: int, sender: int | None, ask: Ask, now: Now) -> list[Reply]:
        if ask.uav not in self.roster or (sender is not None and sender != ask.uav):
            self.stats["spoofed"] += 1
            return []
        self.hlc.observe(Hlc.unpack(ask.stamp), now.wall_s)
        self._expire(now)
        known = self.pending.get(ask.uav)
        if known is not None and ask.req < known[0]:
            self.stats["stale_request"] += 1
            return [self._reply(query_id, ask, False, "stale_request", now)]
        self.pending[ask.uav] = (ask.req, now.mono_s)
        if now.mono_s < self.ready_mono_s:
            return [self._reply(query_id, ask, False, "recovering", now)]
        granted, reason = self._decide(ask, now)
        if reason == "stale_epoch":
            self.stats["stale_epoch"] += 1
        self.stats["granted" if granted else "refused"] += 1
        return [self._reply(query_id, ask, granted, reason, now)]

    def _decide(self, ask: Ask, now: Now) -> tuple[bool, str]:
        p = self.promise
        if p is not None and p.req == ask.req:
            if ask.epoch == p.epoch or (ask.epoch > p.epoch and ask.epoch > self.epoch):
                self._grant(ask, now)
                return True, "granted"
            return False, "stale_epoch"
        if p is not None:
            return False, "busy"
        if any(inside for u, (inside, _) in self.inside.items() if u != ask.uav):
            return False, "occupied"
        if self.head() != ask.req:
            return False, "not_first"
        if ask.epoch < self.epoch or (ask.epoch == self.epoch and self.epoch_req != ask.req):
            return False, "stale_epoch"
        self._grant(ask, now)
        return True, "granted"

    def _grant(self, ask: Ask, now: Now) -> None:
        self.promise = Promise(ask.req, ask.epoch, now.mono_s + self.cfg.lease_s, ask.round)
        self.epoch, self.epoch_req = ask.epoch, ask.req

    def _reply(self, query_id: int, ask: Ask, granted: bool, reason: str, now: Now) -> Reply:
        p = self.promise
        free_at = max(p.expires_mono_s if p else 0.0, self.ready_mono_s)
        vote = Vote(
            zone=self.zone, uav=self.uav, epoch=self.epoch, stamp=self.hlc.now(now.wall_s).pack(),
            to_uav=ask.uav, round=ask.round, req=ask.req, granted=granted, reason=reason,
            promised=p.req if p else None, promised_epoch=p.epoch if p else 0, head=self.head(),
            occupied=tuple(sorted(u for u, (inside, _) in self.inside.items() if inside)),
            free_in_s=round(max(0.0, free_at - now.mono_s), 4),
        )
        return Reply(query_id, self.zone, vote)

    # ---- lease notes, occupancy, operator ------------------------------------------------

    def on_note(self, sender: int, note: Held | Released | Yielded, now: Now) -> None:
        if note.uav not in self.roster or sender != note.uav or note.req.uav != note.uav:
            self.stats["spoofed"] += 1
            return
        self.hlc.observe(Hlc.unpack(note.stamp), now.wall_s)
        p = self.promise
        mine = p is not None and p.req == note.req
        if mine and isinstance(note, Yielded) and p.round > note.round:
            mine = False  # a later ask overtook this note: that promise stands (found by SPIN)
            self.stats["late_yield"] += 1
        if isinstance(note, Held):
            if note.epoch > self.epoch:
                self.epoch, self.epoch_req = note.epoch, note.req
            return
        if not mine and note.epoch < self.epoch:
            self.stats["stale_epoch"] += 1
        if mine:
            self.promise = None
        if isinstance(note, Released):
            known = self.pending.get(note.uav)
            if known is not None and known[0] <= note.req:
                del self.pending[note.uav]
            self.on_occupancy(note.uav, False, note.stamp)

    def on_occupancy(self, uav: int, inside: bool, stamp: int) -> None:
        last = self.inside.get(uav)
        if last is None or stamp >= last[1]:
            self.inside[uav] = (inside, stamp)

    def on_clear(self, clear: Clear, now: Now) -> None:
        """The operator says ``target_uav`` is lost and out of the zone: forget its claim."""
        self.stats["cleared"] += 1
        t = clear.target_uav
        if self.promise is not None and self.promise.req.uav == t:
            self.promise = None
        self.pending.pop(t, None)
        self.inside[t] = (False, max(clear.stamp, self.inside.get(t, (False, 0))[1]))

    # ---- time ---------------------------------------------------------------------------

    def tick(self, now: Now) -> None:
        self._expire(now)

    def _expire(self, now: Now) -> None:
        if self.promise is not None and now.mono_s >= self.promise.expires_mono_s:
            self.promise = None
        ttl = self.cfg.pending_ttl_s
        for u in [u for u, (_, seen) in self.pending.items() if now.mono_s - seen > ttl]:
            del self.pending[u]

    def head(self) -> ReqRef | None:
        return min((r for r, _ in self.pending.values()), default=None)
