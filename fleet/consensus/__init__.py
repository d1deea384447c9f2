"""fleet.consensus: the drop-zone lease (placeholder docstring, contract follows)."""

from fleet.consensus.node import DroneCore
from fleet.consensus.requester import LeaseStatus
from fleet.consensus.types import LeaseConfig, Now

__all__ = ["DroneCore", "LeaseConfig", "LeaseStatus", "Now"]
