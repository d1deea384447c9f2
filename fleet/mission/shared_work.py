"""One drone's :class:`~fleet.mission.claims.SharingCore` in the plan's terms; pure.

The glue that the fast simulator (:mod:`fleet.fastsim.strategy`) and the worker
(:mod:`fleet.worker.sharing`) share, so that both drive the core the same way:

* :func:`sharing_inputs` - the core's ``lanes_of`` and ``lane_ends`` from the common plan, keyed
  by the drones' real ids (plan uav ``i`` is the ``i``-th drone of the sorted roster);
* :class:`SharedWork` - the mission FSM's ``LaneDone`` and ``HandOver`` into the core, the core's
  ``Work`` into the FSM's ``WorkUpdate`` (spot lanes and adopted spots become hovering spot
  searches), and :func:`busy_s`, the time a drone expects to spend off its lanes;
* :data:`RETIRED` - the FSM modes after which the core is told to ``retire`` (the FSM takes no
  work in them, so the drone hands its lanes back).

No clock, no I/O: every call takes ``now`` and returns the core's effects.
"""

from __future__ import annotations

import math
from typing import Sequence

from fleet.mission import fsm
from fleet.mission.claims import SPOT_BASE, Effect, SharingCore, Work
from fleet.mission.commands import HandOver, LaneDone, WorkUpdate
from fleet.mission.coverage import Lane
from fleet.mission.plan import Plan

Xy = tuple[float, float]
RETIRED = ("go_home", "land", "done", "aborted")
SPOT_DWELL_S = 3.0  # a spot search hovers this long over the disc's last known position


def sharing_inputs(plan: Plan, ids: Sequence[int] | None = None
                   ) -> tuple[dict[int, tuple[int, ...]], dict[int, tuple[Xy, Xy]]]:
    """``lanes_of`` (drone id -> its lane ids, in flying order) and ``lane_ends`` (lane id ->
    start, end).  ``ids`` are the drones' ids in plan order (default: the plan's 1..n)."""
    ids = list(ids) if ids is not None else [u.uav for u in plan.uavs]
    lanes_of = {ids[i]: tuple(ln.id for ln in u.lanes) for i, u in enumerate(plan.uavs)}
    ends = {ln.id: (ln.start, ln.end) for u in plan.uavs for ln in u.lanes}
    return lanes_of, ends


def busy_s(state: fsm.MissionState, pos: Xy, cfg: fsm.MissionConfig) -> float:
    """How long a drone expects to be off its lanes: a disc to pick and deliver, then back (to
    where it left its plan lanes; with none left, a spot is flown from the zone: no way back)."""
    if state.mode in ("picking", "go_to_drop", "waiting", "drop", "return"):
        lanes_left = any(0 <= ln.id < SPOT_BASE for ln in state.lanes)
        back = (state.resume_xy or pos) if lanes_left else cfg.wait_xy
        trip = math.dist(pos, cfg.wait_xy) + math.dist(cfg.wait_xy, back)
        return trip / cfg.speed_m_s + (15.0 if state.mode == "picking" else 5.0)
    return 0.0


def _nudge(xy: Xy) -> Xy:
    return (xy[0] + 1e-3, xy[1])


def spot_lane(lane_id: int, xy: Xy) -> Lane:
    return Lane(lane_id, xy, _nudge(xy), dwell_s=SPOT_DWELL_S)


class SharedWork:
    """A core plus the plan it names lanes of.  ``spots`` maps the FSM lane ids given to adopted
    spots (negative: they are not the core's lanes) to their positions."""

    def __init__(self, plan: Plan, core: SharingCore) -> None:
        self.plan, self.core = plan, core
        self.spots: dict[int, Xy] = {}

    def command(self, c, now: float) -> list[Effect]:
        """Feed one command of the mission FSM; the ones that are not the core's are ignored."""
        if isinstance(c, LaneDone):
            if c.lane_id in self.spots:
                self.core.spot_done(self.spots.pop(c.lane_id))
                return []
            return self.core.lane_done(c.lane_id, now)
        if isinstance(c, HandOver):
            return self.core.hand_over((c.x_m, c.y_m), now)
        return []

    def update(self, w: Work) -> WorkUpdate:
        """The FSM's input for the core's ``Work``: plan lanes, spot lanes, then adopted spots."""
        ends = self.core.lane_ends
        lanes = [self.plan.lane(i) if i < SPOT_BASE else spot_lane(i, ends[i][0]) for i in w.lanes]
        self.spots = {-1000 - k: s for k, s in enumerate(w.spots)}
        lanes += [spot_lane(i, s) for i, s in self.spots.items()]
        return WorkUpdate(tuple(lanes))
