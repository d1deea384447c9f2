"""fleet.worker: the worker process of one drone (``fleet worker``, :mod:`.cli`).

Offers the owner loop :class:`~fleet.worker.shell.Worker` (camera, vision, mission FSM, PX4
link, gripper, lease through the peer daemon) and its pure parts: :mod:`.lease` (the lease
fence), :mod:`.perception` (detections to the FSM's sighting), :mod:`.frames` (local/field ENU,
the speed carrot), :mod:`.pose_history` (the pose at a frame's capture instant);
:mod:`.execute` runs the FSM's commands; :mod:`.camera` is the camera contract (``sim:`` over
:mod:`.camera_socket` and :mod:`.camera_wire`); :mod:`.vision_loop` is the vision thread;
:mod:`.sharing` runs the work-sharing core through the daemon (``--strategy
shared``).  See docs/worker.md.
"""
