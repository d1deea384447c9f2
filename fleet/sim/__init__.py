"""fleet.sim: the simulated PX4 vehicles and their world.

``fleet sim vehicle(s)`` (:mod:`.cli`) runs :class:`.vehicle.SimVehicle` objects, stepped by one
:class:`.runner.Runner` thread; their pure cores are :mod:`.physics`, :mod:`.sensors`,
:mod:`.autopilot` (PX4 commander behaviour), :mod:`.streams`, :mod:`.params` and :mod:`.magnet`
(the gripper); :mod:`.gripper_device` serves the gripper Arduino's protocol on a pty;
:mod:`.world` holds the discs and drop zones; :mod:`.camera` (with :mod:`.texture`) renders
the downward camera; :mod:`.process` starts a sim as a child process.
"""
