"""The gripper interface every backend offers: ``grab()``, ``release()``, ``held()``."""

from __future__ import annotations

from typing import Protocol

from fleet.errors import FleetError


class GripperError(FleetError):
    """The gripper did not answer, refused a command, or its button state is stale."""


class Gripper(Protocol):
    def grab(self) -> None:
        """Make the gripper ready to take an object (the magnet picks it on contact)."""

    def release(self) -> None:
        """Let go of the object (the servo pushes it off the magnet)."""

    def held(self) -> bool:
        """Whether the push-button says an object is held, right now."""

    def close(self) -> None: ...
