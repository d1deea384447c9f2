"""The simulated world's objects, shared by the camera renderer, the gripper physics and the
simulator: discs and drop zones in the local ENU frame (metres, origin at the field's reference
point, z up).  Data only; physics and rendering live in their own modules.
"""

from __future__ import annotations

from dataclasses import dataclass, field

COLORS: tuple[str, ...] = ("red", "green", "blue", "yellow", "orange")


@dataclass
class Disc:
    """A ferrous disc.  ``u_m`` is the height of its top face above the ground (0.3 m stands in
    the paper's tests, 0 when lying on the ground); ``held_by`` is the uav id carrying it."""

    id: int
    color: str
    e_m: float
    n_m: float
    u_m: float = 0.0
    radius_m: float = 0.10
    held_by: int | None = None
    delivered: bool = False


@dataclass(frozen=True)
class DropZone:
    """An axis-aligned rectangle on the ground, given by its centre and size (ENU metres)."""

    name: str
    e_m: float
    n_m: float
    width_m: float  # along east
    length_m: float  # along north

    def contains(self, e_m: float, n_m: float, margin_m: float = 0.0) -> bool:
        return (abs(e_m - self.e_m) <= self.width_m / 2 + margin_m
                and abs(n_m - self.n_m) <= self.length_m / 2 + margin_m)


CLUTTER_KINDS: tuple[str, ...] = ("tarp", "jacket", "strap", "line", "lid")


@dataclass(frozen=True)
class Clutter:
    """Something on the ground of a disc's colour that is not a disc (``fleet.sim.clutter``):
    a ``tarp``, a ``jacket``, a ``strap`` or a painted ``line`` (``length_m`` along ``yaw_rad``
    by ``width_m``), or a round ``lid`` of the wrong size (``length_m`` across)."""

    kind: str
    color: str
    e_m: float
    n_m: float
    length_m: float
    width_m: float
    yaw_rad: float = 0.0


@dataclass
class World:
    discs: list[Disc] = field(default_factory=list)
    zones: list[DropZone] = field(default_factory=list)
    clutter: list[Clutter] = field(default_factory=list)
