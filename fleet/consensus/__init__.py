"""fleet.consensus: the drop-zone lease protocol, a pure core; its zenoh shell is fleet.peer.zone.

The protocol is written down in ``docs/zone-lease.md``.  This docstring is the contract between
the pure core (:class:`DroneCore`, one per drone, all zones) and the zenoh shell that runs it in
the peer daemon (``fleet/peer/zone.py``).

The contract itself (construction, the events in, the effects out, the requester API) is
written down in ``docs/zone-lease.md``, "The core's contract".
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
