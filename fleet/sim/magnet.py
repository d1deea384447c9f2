"""Pure physics of the paper's passive magnetic gripper, for the simulator.

The pad hangs under the drone at its feet.  While the gripper is ``ready`` (commanded to grab),
a disc is caught when the pad comes down onto its top face with the pad centre within
``tolerance_m`` of the disc centre, with probability ``success_rate`` (the paper measured 97 %
for its gripper).  One contact is one try: the pad must lift clear before it can try again.
A held disc moves with the drone; ``release`` drops it on the ground below the drone.  The
push-button reads ``held`` -- what really happened, never what was asked for.

Discs are the mutable :class:`fleet.sim.world.Disc` records shared with the camera renderer;
these functions change ``held_by`` and the disc's position and nothing else.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

from fleet.sim.world import Disc, World


@dataclass(frozen=True, slots=True)
class MagnetSpec:
    # pad centre to disc centre at contact: the paper's square pad (four 6.33 mm magnets, the
    # push-button in its centre) stays wholly on a 10 cm-radius disc within 8 cm
    tolerance_m: float = 0.08
    success_rate: float = 0.97
    contact_m: float = 0.03  # pad within this of the disc's top face counts as contact
    clear_m: float = 0.15  # lift this far above the face before the next try


@dataclass(frozen=True, slots=True)
class MagnetState:
    ready: bool = False  # grab commanded, release servo retracted
    held: int | None = None  # id of the disc on the pad
    touching: int | None = None  # disc the pad is resting on (one try per contact)
    tries: int = 0
    misses: int = 0

    @property
    def button(self) -> int:
        """The push-button: 1 when a disc is pressed against the pad."""
        return 1 if self.held is not None else 0


def grab(s: MagnetState) -> MagnetState:
    return replace(s, ready=True)


def release(s: MagnetState, world: World, uav: int, e_m: float, n_m: float) -> MagnetState:
    """Push the disc off the pad: it lands on the ground under the drone."""
    if s.held is not None:
        disc = _find(world, s.held)
        if disc is not None:
            disc.held_by = None
            disc.e_m, disc.n_m, disc.u_m = e_m, n_m, 0.0
            disc.delivered = any(z.contains(e_m, n_m) for z in world.zones)
    return replace(s, ready=False, held=None, touching=None)


def update(s: MagnetState, world: World, uav: int, e_m: float, n_m: float, u_m: float,
           rng: random.Random, spec: MagnetSpec = MagnetSpec()) -> MagnetState:
    """Advance the gripper given the pad position (ENU, the drone's feet)."""
    if s.held is not None:
        disc = _find(world, s.held)
        if disc is not None:
            disc.e_m, disc.n_m, disc.u_m = e_m, n_m, u_m
        return s
    if s.touching is not None:
        disc = _find(world, s.touching)
        if disc is None or u_m > disc.u_m + spec.clear_m:
            s = replace(s, touching=None)
        return s
    if not s.ready:
        return s
    for disc in world.discs:
        if disc.held_by is not None or u_m > disc.u_m + spec.contact_m:
            continue
        if u_m < disc.u_m - 0.5:  # pad far below this face: a different disc or none
            continue
        d = math.hypot(e_m - disc.e_m, n_m - disc.n_m)
        if d > disc.radius_m + 0.15:
            continue  # nowhere near this disc
        s = replace(s, touching=disc.id, tries=s.tries + 1)
        if d <= spec.tolerance_m and rng.random() < spec.success_rate:
            disc.held_by = uav
            return replace(s, held=disc.id, touching=None)
        return replace(s, misses=s.misses + 1)
    return s


def _find(world: World, disc_id: int) -> Disc | None:
    for disc in world.discs:
        if disc.id == disc_id:
            return disc
    return None


class Magnet:
    """The mutable shell around the pure functions above, for one drone: the state, the world
    it acts on, where the pad is (``pose_enu`` returns the drone's feet, ENU metres) and its
    own seeded RNG.  Shared by the vehicle (MAV_CMD_DO_GRIPPER), the simulated serial device
    and the in-process backend, so they all see one truth."""

    def __init__(self, world: World, uav: int, pose_enu, spec: MagnetSpec = MagnetSpec(),
                 seed: int = 0) -> None:
        self.world, self.uav, self.pose_enu, self.spec = world, uav, pose_enu, spec
        self.rng = random.Random(seed)
        self.state = MagnetState()

    def update(self) -> None:
        e, n, u = self.pose_enu()
        self.state = update(self.state, self.world, self.uav, e, n, u, self.rng, self.spec)

    def grab(self) -> None:
        self.state = grab(self.state)
        self.update()

    def release(self) -> None:
        e, n, _ = self.pose_enu()
        self.state = release(self.state, self.world, self.uav, e, n)

    @property
    def button(self) -> int:
        return self.state.button
