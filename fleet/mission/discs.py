"""Who picks a disc a drone has found: the fleet's strategy (``shared``), pure.

What the study in ``docs/mission.md`` found: ``scan-first`` beat the paper's pick-at-once
because a pick in the middle of the scan costs a trip to the drop zone *and a trip back* to
where the scan stopped, and the drone still flies home from the far end of its area at the end;
a disc left for later is collected on the way in, after the scan, so the trip back and most of
the way home are saved.  So the fleet's rule (:func:`hand_on`): a disc seen farther than
``pick_now_within_m`` from the drop zone is *handed on*: the finder leaves it as a spot lane at
the end of its own list (``SharingCore.hand_over``), and the drone that collects it is the one
the assignment every drone computes alike names (:mod:`fleet.mission.spots`): the finder after
its lanes, or a drone with nothing left that claims it (the victim grants the first claim only,
so one drone picks it).  A disc this close to the zone is picked at once: the trip is short, and it spreads
the drops over the mission instead of queueing them all at the end.

Safety when a drone is lost: a handed-on spot is one of the finder's lanes, so it is in the
finder's record and the survivors split it as any other lane (the lowest survivor takes a disc
the lost drone was carrying).  Tests: ``tests/unit/test_disc_decisions.py``.
"""

from __future__ import annotations

import math

Xy = tuple[float, float]
PICK_NOW_WITHIN_M = 10.0  # measured: bench/mission.py (a) and (b), 30 layouts, 8 / 10 / 12 / 15 m (docs/mission.md)


def hand_on(pos: Xy, drop_xy: Xy, pick_now_within_m: float = PICK_NOW_WITHIN_M) -> bool:
    """Leave a disc seen here for later (a spot lane) instead of picking it at once?"""
    return math.dist((pos[0], pos[1]), drop_xy) > pick_now_within_m
