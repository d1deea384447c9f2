"""fleet.px4: the MAVLink link to PX4.  NED exists only inside this package.

Offers :class:`Px4Link` (commands, setpoint stream, telemetry, events), the pure packet
builders in :mod:`fleet.px4.packets`, frame conversions in :mod:`fleet.px4.frames` and PX4's
flight modes in :mod:`fleet.px4.modes`.
"""

from fleet.px4.errors import CommandRejected, CommandTimeout, NotConnected, Px4Error, StateError
from fleet.px4.link import Px4Link
from fleet.px4.telemetry import Event, Telemetry

__all__ = ["CommandRejected", "CommandTimeout", "Event", "NotConnected", "Px4Error", "Px4Link",
           "StateError", "Telemetry"]
