"""The fast simulator's prediction of a full-stack mission (``fleet sim mission``).

:func:`predict` runs :class:`fleet.fastsim.strategy.Sim` on the layout the full stack flies (the
same field, roster size and disc positions), as ``fleet sim mission`` runs it: the operator
sends ``go_home`` to every drone once every disc is delivered, the mission ends when all have
landed.  It runs ``runs`` seeds (the noise of detection, picks and gusts; the layout stays) and
returns the medians (``home_when_delivered=False``: nobody sends go_home, the fleet searches
its whole area, as ``fleet sim mission`` now flies), to print beside the full stack's own figures with the ratio
(``bench/mission_sim.py``).

What it takes from the full stack (``docs/worker.md``, ``fleet/sim``): the real lease core with
the fleet file's timing and the worker's own sharing and loss rules (:mod:`strategy`), the 6 cm
magnet (``grip_radius_m``) and, per wind, the lateral error near the disc as the fast
simulator's gusts: calm air (``fleet sim mission``'s default, ``--gust-m-s2 0``: EKF noise of
3 cm only) or the vehicle simulator's default gusts (0.4 m/s^2: 5-10 cm near the disc, several
attempts per pick).  These are the documented figures, not a fit: compare, then calibrate
``params`` from the ratio.
"""

from __future__ import annotations

import statistics
from dataclasses import asdict
from typing import Sequence

from fleet.mission.field import Field
from fleet.mission.plan import build_plan
from fleet.fastsim.simkin import SimParams
from fleet.fastsim.strategy import Sim

FULL_STACK_CALM = SimParams(grip_radius_m=0.08, gust_m_s=0.03)
FULL_STACK_GUSTS = SimParams(grip_radius_m=0.08, gust_m_s=0.08)


def params_for(gust_m_s2: float) -> SimParams:
    """The preset for ``fleet sim mission --gust-m-s2`` (0: calm, else the default gusts)."""
    return FULL_STACK_CALM if gust_m_s2 <= 0.0 else FULL_STACK_GUSTS


def predict(field: Field, discs_layout: Sequence[tuple[float, float]], n_uavs: int, seed: int = 0,
            runs: int = 5, strategy: str = "shared", gust_m_s2: float = 0.0,
            params: SimParams | None = None, lose_at_s: float | None = None,
            lose_uav: int | None = None, max_time_s: float = 2400.0,
            home_when_delivered: bool = True) -> dict:
    """``discs_layout``: the discs' ENU positions in the field frame (metres).  Returns
    ``mission_s`` (median time until every live drone landed), ``all_delivered_s`` (median time
    of the last delivery), ``all_delivered_rate`` and each run's figures."""
    plan = build_plan(field, n_uavs)
    p = params or params_for(gust_m_s2)
    rows = []
    for k in range(runs):
        r = Sim(plan, strategy, seed + k, layout=list(discs_layout), params=p, lose_at_s=lose_at_s,
                lose_uav=lose_uav, max_time_s=max_time_s,
                home_when_delivered=home_when_delivered).run()
        rows.append({"seed": seed + k, "mission_s": round(r.time_s, 1), "delivered": r.delivered,
                     "all_delivered_s": None if r.all_delivered_s is None else round(r.all_delivered_s, 1),
                     "completed": r.completed})
    done = [x["all_delivered_s"] for x in rows if x["all_delivered_s"] is not None]
    return {"strategy": strategy, "uavs": n_uavs, "discs": len(discs_layout),
            "mission_s": round(statistics.median(x["mission_s"] for x in rows), 1),
            "all_delivered_s": round(statistics.median(done), 1) if done else None,
            "all_delivered_rate": round(len(done) / len(rows), 3), "runs": rows,
            "params": asdict(p)}
