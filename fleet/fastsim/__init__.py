"""fleet.fastsim: the fast strategy simulator, thousands of missions a minute.

It flies the real mission and picking FSMs (:mod:`fleet.mission`) with simple kinematics
(:mod:`.simkin`), the real lease core on a delayed in-process bus (:mod:`.lease_net`) and the
worker's own work-sharing shell over a simulated daemon link (:mod:`.simworker`), so that its
predictions can be held against the full stack (:mod:`.predict`).  :mod:`.strategy` holds the
simulator and the strategies it compares (``bench/mission.py``).  It sits above the worker in
docs/architecture.md because it runs the worker's own rules.
"""
