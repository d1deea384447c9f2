"""fleet.worker: the worker process of one drone (``fleet worker``, :mod:`.cli`).

Offers the owner loop :class:`~fleet.worker.shell.Worker` (camera, vision, mission FSM, PX4
link, gripper, lease through the peer daemon) and its pure parts: :mod:`.lease` (the lease
fence), :mod:`.perception` (detections to the FSM's sighting), :mod:`.frames` (local/field ENU,
the speed carrot); :mod:`.execute` runs the FSM's commands; :mod:`.camera` holds the camera
backends; :mod:`.sharing` runs the work-sharing core through the daemon (``--strategy
shared``).  See docs/worker.md.
"""
