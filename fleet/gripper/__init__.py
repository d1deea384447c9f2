"""fleet.gripper: the paper's magnetic gripper behind one interface (``grab``, ``release``,
``held``), with a serial backend for its Arduino (:mod:`.serial_backend`, protocol in
:mod:`.protocol`); the simulator's in-process one is :mod:`fleet.sim.gripper_inproc`."""

from fleet.gripper.base import Gripper, GripperError

__all__ = ["Gripper", "GripperError"]
