"""Who picks a disc that a drone has found (pure decisions of the fleet's strategy)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Policy:
    pick_now_within_m: float = 20.0
