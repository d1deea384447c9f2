"""fleet.consensus: the drop-zone lease protocol, a pure core; its zenoh shell is fleet.peer.zone.

The protocol is written down in ``docs/zone-lease.md``.  This docstring is the contract between
the pure core (:class:`DroneCore`, one per drone, all zones) and the zenoh shell that runs it in
the peer daemon (``fleet/peer/zone.py``).

Construction
    ``core = DroneCore(uav, roster, zones, Now(clock.monotonic(), clock.wall()), LeaseConfig())``
    ``roster`` is the CONFIGURED roster (all uav ids of the fleet file), not the live set: the
    quorum is ``len(roster) // 2 + 1``.  A freshly built core's voters answer ``recovering`` for
    ``lease_s`` (they may have granted before a crash; waiting one lease is what makes forgetting
    safe).  Every call takes ``now = Now(mono_s, wall_s)``; the core never reads a clock.

Events the shell feeds in, ``core.handle(event, now) -> list[Effect]`` (owner thread only):
    ``AskReceived(query_id, sender_uav, payload)``
        a query on the voter queryable ``fleet/<fleet>/zone/<zone>/vote/<own uav>`` (one
        queryable per zone, declared on the concrete key).  Keep the ``Query`` object in a table
        under ``query_id`` and reply from the owner thread when the ``Reply`` effect comes;
        drop the query (finalise it) if no Reply comes from this call.  ``sender_uav`` is the
        authenticated identity of the querier if the shell has one, else ``None``.  Includes
        queries from this drone's own requester (zenoh delivers a session's get to its own
        queryable; if yours does not, feed it directly).
    ``VoteReceived(sender_uav, payload)``
        each reply to our get; ``sender_uav`` parsed from the reply's key
        ``.../vote/<uav>`` (pinned by access control).  Error replies are dropped by the shell.
    ``NoteReceived(sender_uav, payload)``
        each sample on ``fleet/<fleet>/zone/*/lease/*`` INCLUDING this drone's own puts;
        ``sender_uav`` parsed from the last key chunk.
    ``ClearReceived(payload)``
        an operator ``Clear`` from the ground-station command key (for example
        ``fleet/<fleet>/gcs/command/zone/clear``); the shell forwards it to every zone's core.
    ``Occupancy(zone, uav, inside, stamp)``
        from each drone's state stream (``fleet/<fleet>/uav/<uav>/state``, uav from the key):
        is its position inside the zone rectangle (with a margin)?  ``stamp``: an increasing
        number per sender (its HLC stamp or sequence).  Feed at least every state sample that
        changes ``inside`` and one per second otherwise.  A drone whose last known position is
        inside blocks every grant to others until it reports outside or the operator clears it.
    Payloads are bytes as received; bad ones are counted in ``statistics()`` and dropped.

Time, ``core.tick(now) -> list[Effect]``
    at least every 50 ms (20 Hz), and right after any handle.  ``exit_lead_s`` (0.5 s) must
    exceed the tick period plus the worker's reaction time.

Effects the shell executes, in list order:
    ``QueryVoters(zone, ask, timeout_s)``: ``session.get("fleet/<fleet>/zone/<zone>/vote/*",
        payload=effect.payload, target=QueryTarget.ALL, consolidation=ConsolidationMode.NONE,
        timeout=effect.timeout_s, allowed_destination=Locality.REMOTE)``; every reply becomes
        a ``VoteReceived``.  The same Ask goes to this drone's own voter in-process
        (``AskReceived``), and its ``Reply`` straight back as ``VoteReceived(own uav)``.
    ``Reply(query_id, zone, vote)``: ``query.reply("fleet/<fleet>/zone/<zone>/vote/<own uav>",
        effect.payload)`` then finalise the query.
    ``Publish(zone, key_suffix, msg)``: ``session.put(f"fleet/<fleet>/zone/<zone>/{key_suffix}",
        effect.payload)``; ``key_suffix`` is ``lease/<own uav>`` so access control can pin it.
    ``Entered(zone, epoch, deadline_mono_s)``, ``Renewed(...)``, ``MustExit(zone, epoch,
        deadline_mono_s, reason)``: forward to the worker over the local link.  The worker may
        enter after Entered and must be out of the zone before the deadline (a monotonic time of
        THIS host, so the worker can fence itself even if the daemon dies); MustExit means "leave
        now".  Publish is never needed for the worker.

Requester API, called by the shell on behalf of the worker (also owner thread):
    ``core.request(zone, now)``, ``core.release(zone, now)`` (after the worker is OUT), and
    ``core.status(zone, now) -> LeaseStatus(zone, phase, holding, remaining_s, epoch,
    queue_position, votes)``; ``remaining_s`` already includes the self-fencing margins.
    A lost lease (MustExit) returns the requester to idle: the worker requests again if it
    still wants the zone.  ``core.statistics()`` gives counters (spoofed, stale_epoch, ...).

Also here: :mod:`fleet.consensus.simnet` (seeded in-process network) and
:mod:`fleet.consensus.simcheck` (the inside-interval checker, reusable by process tests).
"""

from fleet.consensus.node import DroneCore
from fleet.consensus.requester import LeaseStatus
from fleet.consensus.types import (
    AskReceived, ClearReceived, ConsensusError, Entered, LeaseConfig, MustExit, NoteReceived, Now,
    Occupancy, Publish, QueryVoters, Renewed, Reply, VoteReceived,
)

__all__ = [
    "AskReceived", "ClearReceived", "ConsensusError", "DroneCore", "Entered", "LeaseConfig",
    "LeaseStatus", "MustExit", "NoteReceived", "Now", "Occupancy", "Publish", "QueryVoters",
    "Renewed", "Reply", "VoteReceived",
]
