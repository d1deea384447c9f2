"""Errors of the PX4 link.  Refusals name the command, the result and what we were doing."""

from __future__ import annotations

from fleet.errors import FleetError, LinkError


class Px4Error(FleetError):
    """Base of everything the PX4 link raises on purpose."""


class CommandRejected(Px4Error):
    """PX4 answered a COMMAND_LONG with a result other than ACCEPTED."""

    def __init__(self, command: str, result: str, doing: str) -> None:
        self.command = command
        self.result = result
        self.doing = doing
        super().__init__(f"{command} rejected: {result} (while {doing})")


class CommandTimeout(Px4Error, LinkError):
    """No COMMAND_ACK came back after every retry."""

    def __init__(self, command: str, attempts: int, timeout_s: float, doing: str) -> None:
        self.command = command
        self.attempts = attempts
        super().__init__(f"{command}: no COMMAND_ACK after {attempts} attempts of {timeout_s:g} s"
                         f" (while {doing})")


class NotConnected(Px4Error, LinkError):
    """No autopilot heartbeat arrived within the deadline, or it stopped."""


class StateError(Px4Error):
    """A request the vehicle cannot carry out in its present state (checked before sending)."""
