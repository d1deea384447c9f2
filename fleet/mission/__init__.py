"""fleet.mission: the pure mission logic (data and ``now`` in, commands out).

- ``field``: field files (TOML) to local ENU; ``plan.build_plan(field, n)``: partitions, lanes,
  waiting spots, drop spot, homes; ``plan.mission_config(plan, uav)`` for the FSM.
- ``fsm.step(state, inputs, now, cfg)``: the mission state machine; ``picking``: the descending cone;
  ``commands``: its inputs and commands.
- ``claims``: the work-sharing protocol core (each drone's lanes, claims among live drones);
  ``gone``: its records of gone drones and how their lanes are split (what its transport
  carries: :mod:`fleet.wire.work`); ``shared_work``: the core in the plan's terms (simulator and
  worker).
- ``discs``: who picks a found disc (the hand-on rule); ``oracle``: the lower bound's assignment;
  ``plot.draw``: a plan as a PNG; ``cli``: ``fleet mission plan|sim``.  The fast strategy
  simulator that flies these is :mod:`fleet.fastsim`.
"""
