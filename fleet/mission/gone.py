"""The records of gone drones and how their lanes are split: a part of the sharing core, pure.

A drone is *gone* when it is lost (its transport says so) or retired (it says so itself).
:class:`Records` keeps one :class:`Record` per gone drone and epoch (what it left: its last
reported lanes and version, the grants it made after, a disc it carried), who retired in which
epoch and who came back with a new epoch; it merges the ``Adopt`` messages of the peers and says
who owns the records' lanes (:meth:`Records.shares`, with :func:`route` and
:func:`split_by_length`): a function of that knowledge alone, so survivors that know the same
agree.  :class:`~fleet.mission.claims.SharingCore` owns one and takes its share of the lanes.

The rules and their reasons: ``docs/mission.md``, "The work-sharing protocol core".
"""

from __future__ import annotations

from dataclasses import dataclass

from fleet.wire.work import Adopt, Progress

Xy = tuple[float, float]
Grant = tuple[int, tuple[int, ...]]  # (the victim's version after the grant, the lanes granted)
RecordKey = tuple[int, int]  # (uav, epoch)


@dataclass(slots=True)
class Record:
    """What one gone drone left in one epoch, as this drone knows it (merged from Adopts)."""

    epoch: int
    base_version: int  # the version of ``base``: the highest known wins
    base: tuple[int, ...]  # its last reported lanes
    grants: set[Grant]  # the grants it is known to have made (from its accepted replies)
    spot: Xy | None = None  # where a lost drone carrying a disc went down
    retired: bool = False  # retired (it said so), not lost

    @classmethod
    def of(cls, view: Progress, grants: set[Grant], spot: Xy | None, retired: bool) -> Record:
        return cls(view.epoch, view.version, view.lanes, set(grants), spot, retired)


class Records:
    """One drone's knowledge of the gone drones (``me`` is that drone)."""

    def __init__(self, me: int, rejoin: bool = False) -> None:
        self.me = me
        self.gone: dict[int, Record] = {}  # lost or retired uav -> its newest record
        self.past: dict[RecordKey, Record] = {}  # the records before a drone's newest
        self.retired_of: dict[int, int] = {}  # peers known retired -> the epoch they retired in
        # gone, then back with a new epoch: given no record lanes (me too, when I am a restart)
        self.rejoined: set[int] = {me} if rejoin else set()

    def survivors(self, active: set[int]) -> list[int]:
        """The drones the records' lanes go to, of the ``active`` ones: not back from the dead;
        when every active one is back from the dead (all rejoined, e.g. after a partition that
        cut off each drone), those: nobody else can be flying the records' lanes."""
        return sorted(active - self.rejoined or active)

    def lost(self, live: set[int]) -> tuple[RecordKey, ...]:
        """(uav, epoch) of the drones taken for lost (not retired, not live again)."""
        return tuple(sorted((u, k.epoch) for u, k in self.gone.items()
                            if u not in live and not k.retired))

    def back(self, uav: int) -> None:
        """``uav`` is back with a new epoch: live again, without a share of the records."""
        self.rejoined.add(uav)
        self.retired_of.pop(uav, None)

    def mark_retired(self, uav: int, epoch: int, views: dict[int, Progress], live: set[int],
                     grants: dict[int, set[Grant]]) -> bool:
        """``uav`` said it retired in ``epoch`` (itself or through a peer's Adopt); True if
        that is news."""
        if uav == self.me or uav not in live or uav in self.rejoined \
                or self.retired_of.get(uav, -1) >= epoch or epoch < views[uav].epoch:
            return False
        self.retired_of[uav] = epoch
        if uav not in self.gone:
            self.gone[uav] = Record.of(views[uav], grants[uav], None, retired=True)
        return True

    def late_grant(self, p: Progress) -> bool:
        """A retired drone's ``Progress`` whose frozen list grew (a grant that reached it after
        it retired): its record takes the list; True if it did."""
        k = self.gone.get(p.uav)
        if k is not None and k.retired and p.epoch == k.epoch and p.version > k.base_version:
            k.base_version, k.base = p.version, p.lanes
            return True
        return False

    def lose(self, view: Progress, grants: set[Grant]) -> bool:
        """The drone of ``view`` (its last Progress) is lost: a record of it, unless it retired
        in that epoch (its record stands, the same survivors); True if a record was made."""
        k = self.gone.get(view.uav)
        if k is not None:
            if view.epoch <= k.epoch:
                return False
            self.past[(view.uav, k.epoch)] = k  # lost again after a rejoin: a record per epoch
        spot = (view.x_m, view.y_m) if view.carrying else None
        self.gone[view.uav] = Record.of(view, grants, spot, retired=False)
        return True

    def hear(self, a: Adopt, views: dict[int, Progress], live: set[int],
             grants: dict[int, set[Grant]]) -> tuple[set[int], bool]:
        """Merge a peer's ``Adopt``: (the drones whose records changed, whether to answer with
        my own Adopt of that record: the sender knows less and nothing changed here)."""
        news = {u for u, epoch in a.retired if self.mark_retired(u, epoch, views, live, grants)}
        k = self.gone.get(a.lost)
        current = k is not None and a.lost_epoch in (-1, k.epoch)
        if k is not None and not current:
            k = self.past.get((a.lost, a.lost_epoch))  # an earlier record (or one I lack)
        if k is not None:
            if a.base_version > k.base_version:
                k.base_version, k.base = a.base_version, a.base
                if not k.retired:
                    k.spot = a.spot
                news.add(a.lost)
            new_grants = set(a.grants) - k.grants
            if new_grants:
                k.grants |= new_grants
                news.add(a.lost)
        if news:
            return news, False
        behind = k is not None and (a.base_version < k.base_version
                                    or not k.grants <= set(a.grants))
        return news, current and (behind or not set(self.retired_of.items()) <= set(a.retired))

    def adopt(self, uav: int, my_retired_epoch: int | None) -> Adopt:
        """My knowledge of ``uav``'s newest record, with every retirement I know (mine too, in
        ``my_retired_epoch``, if I retired)."""
        k = self.gone[uav]
        retired = dict(self.retired_of)
        if my_retired_epoch is not None:
            retired[self.me] = my_retired_epoch
        return Adopt(self.me, uav, k.base_version, tuple(k.base), tuple(sorted(k.grants)),
                     k.spot, tuple(sorted(retired.items())), k.epoch)

    def in_order(self) -> list[tuple[RecordKey, Record]]:
        """Every record, by uav, and of one uav the newest epoch first (its lanes win)."""
        out = []
        for g in sorted(self.gone):
            k = self.gone[g]
            out.append(((g, k.epoch), k))
            out += sorted(((key, r) for key, r in self.past.items() if key[0] == g),
                          key=lambda kr: -kr[0][1])
        return out

    def shares(self, survivors: list[int], roster: list[int], taken: set[int], length_m
               ) -> tuple[dict[int, tuple[tuple[int, RecordKey], ...]], list[tuple[int, Xy]]]:
        """Who owns the records' lanes: survivor -> ((lane, key of its record), ...), and the
        spots (survivor, spot).  A lane in ``taken`` (done or flown) goes to nobody; a lane in
        several records goes with the first of them in :meth:`in_order`."""
        owners: dict[int, tuple[tuple[int, RecordKey], ...]] = {}
        spots: list[tuple[int, Xy]] = []
        taken = set(taken)
        for key, k in self.in_order():
            g = key[0]
            granted = {ln for ver, lanes in k.grants if ver > k.base_version for ln in lanes}
            todo = [ln for ln in k.base if ln not in granted]
            cands = [u for u in roster if u != g]
            for u, lanes in route(todo, cands, survivors, length_m).items():
                owners[u] = owners.get(u, ()) + tuple((ln, key) for ln in lanes if ln not in taken)
            taken |= set(todo)
            if k.spot is not None and survivors:
                spots.append((survivors[0], k.spot))
        return owners, spots


def route(lanes: list[int], cands: list[int], survivors, length_m) -> dict[int, tuple[int, ...]]:
    """Split ``lanes`` over ``cands`` (sorted) with :func:`split_by_length`; the chunk of a
    candidate that is not in ``survivors`` is routed the same way over the other candidates."""
    if not any(c in survivors for c in cands):
        return {}
    out: dict[int, tuple[int, ...]] = {}
    for c, chunk in split_by_length(lanes, cands, length_m).items():
        if not chunk:
            continue
        sub = {c: chunk} if c in survivors else route(list(chunk), [x for x in cands if x != c],
                                                       survivors, length_m)
        for u, ls in sub.items():
            out[u] = out.get(u, ()) + ls
    return out


def split_by_length(lanes: list[int], owners: list[int], length_m) -> dict[int, tuple[int, ...]]:
    """Cut ``lanes`` (in order) into contiguous chunks of about equal length, one per owner."""
    if not owners:
        return {}
    total = length_m(lanes)
    out: dict[int, list[int]] = {u: [] for u in owners}
    acc, i = 0.0, 0
    for ln in lanes:
        mid = acc + length_m([ln]) / 2
        while i < len(owners) - 1 and mid > total * (i + 1) / len(owners):
            i += 1
        out[owners[i]].append(ln)
        acc += length_m([ln])
    return {u: tuple(v) for u, v in out.items()}
