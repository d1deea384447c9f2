"""Errors of the vision package: bad thresholds files, bad calibration tables, bad images."""

from __future__ import annotations

from fleet.errors import FleetError


class VisionError(FleetError):
    """Base of every error the vision package raises on purpose."""


class CalibrationError(VisionError):
    """A calibration table or a calibration point cannot be used; says which and why."""

    def __init__(self, what: str, problem: str) -> None:
        self.what = what
        self.problem = problem
        super().__init__(f"calibration {what}: {problem}")
