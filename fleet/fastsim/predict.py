"""The fast simulator's prediction of a full-stack mission (``fleet sim mission``).

:func:`predict` runs :class:`fleet.fastsim.strategy.Sim` on the layout the full stack flies (the
same field, roster size and disc positions), as ``fleet sim mission`` runs it: the worker's
layered altitudes, the start-up before the drones are at search altitude, and (with
``home_when_delivered=False``, as ``fleet sim mission`` now flies) nobody sending go_home: the
fleet searches its whole area.  It runs ``runs`` seeds (the noise of detection, picks and wind;
the layout stays) and returns the medians, to print beside the full stack's own figures with
the ratio (``bench/mission_sim.py``).

What it takes from the full stack is in one table, :mod:`fleet.fastsim.calibration` (each
figure with its source): the vehicle's gains and limits, the weather with its drag and gusts,
the worker's carrot and wind trim, the camera's recall and error, the gripper's success per
descent and radius, the start-up.  The real lease core with the fleet file's timing and the
worker's own sharing and loss rules are :mod:`strategy`'s.  Nothing in it is fitted to a
mission time.
"""

from __future__ import annotations

import statistics
from dataclasses import asdict
from typing import Sequence

from fleet.fastsim import calibration
from fleet.fastsim.simkin import SimParams
from fleet.fastsim.strategy import Sim
from fleet.mission.field import Field
from fleet.mission.plan import build_plan


def predict(field: Field, discs_layout: Sequence[tuple[float, float]], n_uavs: int, seed: int = 0,
            runs: int = 5, strategy: str = "shared", wind_m_s: float = 3.0,
            wind_gust_m_s: float = 1.0, gust_m_s2: float = 0.0,
            params: SimParams | None = None, lose_at_s: float | None = None,
            lose_uav: int | None = None, max_time_s: float = 2400.0,
            home_when_delivered: bool = True,
            start_up_s: float = calibration.START_UP_S) -> dict:
    """``discs_layout``: the discs' ENU positions in the field frame (metres); the weather is
    ``fleet sim mission``'s flags.  Returns ``mission_s`` (median time until every live drone
    landed), ``all_delivered_s`` (median time of the last delivery), ``all_delivered_rate`` and
    each run's figures."""
    plan = build_plan(field, n_uavs)
    p = params or calibration.full_stack(wind_m_s, wind_gust_m_s, gust_m_s2)
    rows = []
    for k in range(runs):
        r = Sim(plan, strategy, seed + k, layout=list(discs_layout), params=p, lose_at_s=lose_at_s,
                lose_uav=lose_uav, max_time_s=max_time_s, home_when_delivered=home_when_delivered,
                layered=True, start_s=start_up_s).run()
        rows.append({"seed": seed + k, "mission_s": round(r.time_s, 1), "delivered": r.delivered,
                     "all_delivered_s": None if r.all_delivered_s is None else round(r.all_delivered_s, 1),
                     "completed": r.completed})
    done = [x["all_delivered_s"] for x in rows if x["all_delivered_s"] is not None]
    return {"strategy": strategy, "uavs": n_uavs, "discs": len(discs_layout),
            "mission_s": round(statistics.median(x["mission_s"] for x in rows), 1),
            "all_delivered_s": round(statistics.median(done), 1) if done else None,
            "all_delivered_rate": round(len(done) / len(rows), 3), "runs": rows,
            "params": asdict(p)}
