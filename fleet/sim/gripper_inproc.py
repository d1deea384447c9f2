"""The simulated gripper backend, in-process: the magnet physics of :mod:`fleet.sim.magnet`
applied to a shared :class:`~fleet.sim.world.World` at the pose that ``pose_enu`` returns
(the drone's feet, ENU metres).  ``held()`` first brings the physics up to date, so it
reports what really happened at the present pose, never what was asked for."""

from __future__ import annotations

from collections.abc import Callable

from fleet.sim import magnet
from fleet.sim.world import World


class SimGripper:
    def __init__(self, world: World, uav: int, pose_enu: Callable[[], tuple[float, float, float]],
                 spec: magnet.MagnetSpec = magnet.MagnetSpec(), seed: int = 0) -> None:
        self.magnet = magnet.Magnet(world, uav, pose_enu, spec, seed)

    @property
    def state(self) -> magnet.MagnetState:
        return self.magnet.state

    def update(self) -> None:
        """Apply the physics at the present pose (call it as often as the drone moves)."""
        self.magnet.update()

    def grab(self) -> None:
        self.magnet.grab()

    def release(self) -> None:
        self.magnet.release()

    def held(self) -> bool:
        self.magnet.update()
        return self.magnet.button == 1

    def close(self) -> None:
        pass
