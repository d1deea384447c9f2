"""The simulated gripper backend, in-process: the magnet physics of :mod:`fleet.sim.magnet`
applied to a shared :class:`~fleet.sim.world.World` at the pose that ``pose_enu`` returns
(the drone's feet, ENU metres).  ``held()`` first brings the physics up to date, so it
reports what really happened at the present pose, never what was asked for."""

from __future__ import annotations

import random
from collections.abc import Callable

from fleet.sim import magnet
from fleet.sim.world import World


class SimGripper:
    def __init__(self, world: World, uav: int, pose_enu: Callable[[], tuple[float, float, float]],
                 spec: magnet.MagnetSpec = magnet.MagnetSpec(), seed: int = 0) -> None:
        self.world = world
        self.uav = uav
        self.pose_enu = pose_enu
        self.spec = spec
        self.rng = random.Random(seed)
        self.state = magnet.MagnetState()

    def update(self) -> None:
        """Apply the physics at the present pose (call it as often as the drone moves)."""
        e, n, u = self.pose_enu()
        self.state = magnet.update(self.state, self.world, self.uav, e, n, u, self.rng, self.spec)

    def grab(self) -> None:
        self.state = magnet.grab(self.state)
        self.update()

    def release(self) -> None:
        e, n, _ = self.pose_enu()
        self.state = magnet.release(self.state, self.world, self.uav, e, n)

    def held(self) -> bool:
        self.update()
        return self.state.button == 1

    def close(self) -> None:
        pass
