"""One drone's whole lease core: a voter and a requester for every zone, one HLC (pure).

``DroneCore`` is what the zenoh shell owns.  It decodes payloads (a bad one is counted and
dropped, never raised), routes each event to the zone it names and returns effects.  It never
reads a clock, sleeps or does I/O: every call takes ``now``.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable

from fleet.clock import HybridClock
from fleet.wire.zone import Ask, Clear, Held, Released, Vote, Yielded, ZoneMsg, decode
from fleet.consensus.requester import LeaseStatus, Requester
from fleet.consensus.types import (
    AskReceived, ClearReceived, ConsensusError, Effect, Event, LeaseConfig, NoteReceived, Now,
    Occupancy, VoteReceived,
)
from fleet.consensus.voter import Voter
from fleet.errors import DecodeError
from fleet.wire.checks import Freshness


class DroneCore:
    def __init__(
        self, uav: int, roster: Iterable[int], zones: Iterable[str], now: Now,
        cfg: LeaseConfig | None = None,
    ) -> None:
        self.uav = uav
        self.roster = frozenset(roster)
        if uav not in self.roster:
            raise ConsensusError(f"uav {uav} is not in the roster {sorted(self.roster)}")
        self.cfg = cfg or LeaseConfig()
        self.hlc = HybridClock()
        self.hlc.now(now.wall_s)
        self.voters = {z: Voter(uav, z, self.roster, self.cfg, self.hlc, now) for z in zones}
        self.requesters = {z: Requester(uav, z, self.roster, self.cfg, self.hlc) for z in zones}
        if not self.voters:
            raise ConsensusError("at least one zone is needed")
        self.stats: Counter[str] = Counter()
        self._freshness = Freshness(self.roster, self.cfg.max_ahead_s)

    # ---- the worker's API (through the shell) ------------------------------------------

    def request(self, zone: str, now: Now) -> list[Effect]:
        return self._requester(zone).request(now)

    def release(self, zone: str, now: Now) -> list[Effect]:
        return self._requester(zone).release(now)

    def abandon(self, zone: str) -> None:
        self._requester(zone).abandon()

    def status(self, zone: str, now: Now) -> LeaseStatus:
        return self._requester(zone).status(now)

    # ---- events and time -------------------------------------------------------------------

    def handle(self, event: Event, now: Now) -> list[Effect]:
        if isinstance(event, Occupancy):
            voter = self.voters.get(event.zone)
            if voter is None:
                self.stats["unknown_zone"] += 1
            else:
                voter.on_occupancy(event.uav, event.inside, event.stamp)
            return []
        self.stats["in"] += 1  # every message event, whatever becomes of it
        msg = self._decode(event.payload)
        if msg is None or not self._fresh(event, msg, now):
            return []
        zone = msg.zone
        if zone not in self.voters:
            self.stats["unknown_zone"] += 1
            return []
        if isinstance(event, AskReceived) and isinstance(msg, Ask):
            return list(self.voters[zone].on_ask(event.query_id, event.sender_uav, msg, now))
        if isinstance(event, VoteReceived) and isinstance(msg, Vote):
            return self.requesters[zone].on_vote(event.sender_uav, msg, now)
        if isinstance(event, NoteReceived) and isinstance(msg, (Held, Released, Yielded)):
            self.voters[zone].on_note(event.sender_uav, msg, now)
            if event.sender_uav != msg.uav:
                return []
            return self.requesters[zone].on_note(msg, now)
        if isinstance(event, ClearReceived) and isinstance(msg, Clear):
            self.voters[zone].on_clear(msg, now)
            return []
        self.stats["wrong_key_for_type"] += 1
        return []

    def tick(self, now: Now) -> list[Effect]:
        """Call at least every 50 ms: expiries, renewals, retries and MustExit happen here."""
        out: list[Effect] = []
        for zone, voter in self.voters.items():
            voter.tick(now)
            out += self.requesters[zone].tick(now)
        return out

    def statistics(self) -> dict[str, int]:
        """Counters: bad payloads, spoofed senders, stale epochs, grants, yields, ..."""
        total: Counter[str] = Counter(self.stats)
        for zone in self.voters:
            for k, v in self.voters[zone].stats.items():
                total[f"voter.{k}"] += v
            for k, v in self.requesters[zone].stats.items():
                total[f"requester.{k}"] += v
        return dict(total)

    def _fresh(self, event: Event, msg: ZoneMsg, now: Now) -> bool:
        """The replay and clock check every family gets (:class:`fleet.wire.checks.Freshness`):
        a stamp more than ``max_ahead_s`` ahead of this drone's wall clock is refused
        (``future_stamp``; the HLC would adopt it), and so is one not after the last taken from
        the same sender and kind (``replay``): every message takes a fresh stamp of its
        sender's HLC, which never goes back, so an old ask, vote, note or clear sent again is
        caught here.  The sender is the key's drone (votes, notes) or the message's (asks;
        clears: 0, the operator); a stranger's is not remembered (the voter or requester
        counts it as spoofed)."""
        sender = getattr(event, "sender_uav", None)
        stale = self._freshness.check(msg, msg.uav if sender is None else sender, now.wall_s)
        if stale is not None:
            self.stats["future_stamp" if stale == "future" else "replay"] += 1
            return False
        return True

    def _decode(self, payload: bytes) -> ZoneMsg | None:
        try:
            return decode(payload)
        except DecodeError:
            self.stats["bad_payload"] += 1
            return None

    def _requester(self, zone: str) -> Requester:
        try:
            return self.requesters[zone]
        except KeyError:
            raise ConsensusError(f"unknown zone {zone!r}; zones are {sorted(self.voters)}") from None
