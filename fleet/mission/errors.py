"""Errors of the mission package (field files, geometry, planning)."""

from __future__ import annotations

from fleet.errors import FleetError


class MissionError(FleetError):
    """Base of every error raised on purpose by ``fleet.mission``."""


class GeometryError(MissionError):
    """A field, drop zone or partition is not what the planner can work with."""

    def __init__(self, what: str, problem: str) -> None:
        self.what = what
        self.problem = problem
        super().__init__(f"{what}: {problem}")
