"""The report of a simulated mission (``report.json``), from the simulator's truth and the fleet's
own events.  Pure: data in, a dict out.

Top-level keys, from the truth (:mod:`fleet.sim.truth`) unless said otherwise:

* ``objects`` discs on the field; ``found`` of them detected by the fleet (a detection event
  within ``FOUND_M`` of a disc's starting place); ``picked`` ever held by a magnet;
  ``delivered`` lying in a drop zone;
* ``mission_time_s`` from the launcher's start to the last drone landed (None: not all landed);
* ``landed``: drone ids whose worker reported the mission done (landed);
* ``max_in_drop_zone`` and ``min_separation_m`` (between two airborne vehicles);
* ``drones``: per drone, its timeline of states (``[t_s, state, reason]``, from its events),
  the time spent waiting for the zone, picks tried, held and failed, descents (pick attempts),
  each pick's step time (start of the descent to the confirmed grasp) and the error of its
  position estimate (mean, p95, max, m);
* ``picks``: attempts per delivered disc, success per attempt, pick step p90.

Times are seconds from the launcher's start.
"""

from __future__ import annotations

import math
import re

FOUND_M = 1.5
_FAILED = re.compile(r"pick failed after (\d+) attempts")


def _pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, max(0, math.ceil(q * len(v)) - 1))]


def drone_summary(events: list, t0: float, end_s: float) -> dict:
    """One drone's events (msgspec ``Event`` s, in order) -> timeline, zone wait, picks."""
    timeline, wait_s, waiting_since = [], 0.0, None
    tried = held = failed = descents = 0
    steps: list[float] = []
    step_descents: list[list] = []  # [step_s, descents] per pick held
    pick_since = None
    fail_why: list[list] = []  # [t_s, why] per failed attempt (the worker's own words)
    for ev in events:
        t = round(ev.stamp_s - t0, 2)
        if ev.kind == "state":
            new, reason = ev.data.get("new", "?"), ev.data.get("reason", "")
            timeline.append([t, new, reason])
            if waiting_since is not None:
                wait_s += t - waiting_since
                waiting_since = None
            if new == "waiting":
                waiting_since = t
            if new == "picking":
                tried += 1
                pick_since = t
            fail = _FAILED.search(reason)
            if ev.data.get("old") == "picking" and fail:
                failed += 1
                descents += int(fail.group(1))
                pick_since = None
        elif ev.kind == "pick_attempt_failed":
            fail_why.append([t, ev.text])
        elif ev.kind == "picked":
            held += 1
            descents += int(ev.data.get("attempts", 1))
            if pick_since is not None:
                steps.append(round(t - pick_since, 2))
                step_descents.append([round(t - pick_since, 2), int(ev.data.get("attempts", 1))])
            pick_since = None
    if waiting_since is not None:
        wait_s += end_s - waiting_since
    return {"timeline": timeline, "zone_wait_s": round(wait_s, 1), "picks_tried": tried,
            "picks_held": held, "picks_failed": failed, "pick_attempts": descents,
            "pick_step_s": steps, "pick_step_descents": step_descents,
            "pick_attempts_failed": fail_why}


def est_error(samples: list[float]) -> dict:
    if not samples:
        return {"mean_m": None, "p95_m": None, "max_m": None}
    return {"mean_m": round(sum(samples) / len(samples), 3), "p95_m": _pct(samples, 0.95),
            "max_m": max(samples)}


def build(truth: dict | None, events: list, roster: list[int], t0: float,
          landed_s: float | None, landed: list[int]) -> dict:
    truth = truth or {}
    start = truth.get("discs_start", [])
    found = set()
    for ev in events:
        if ev.kind == "detection" and "e_m" in ev.data:
            for d in start:
                if math.hypot(d["e_m"] - ev.data["e_m"], d["n_m"] - ev.data["n_m"]) <= FOUND_M:
                    found.add(d["id"])
    picked = {g[2] for g in truth.get("grasps", [])}
    found |= picked  # a disc picked was found, wherever the drone's drifting estimate put it
    delivered = sum(1 for d in truth.get("discs", []) if d["delivered"])
    end_s = (truth.get("stamp_s") or t0) - t0
    drones = {}
    for u in roster:
        d = drone_summary([e for e in events if e.uav == u], t0, end_s)
        d["estimate_error"] = est_error(truth.get("est_err_m", {}).get(str(u), []))
        drones[str(u)] = d
    attempts = sum(d["pick_attempts"] for d in drones.values())
    held = sum(d["picks_held"] for d in drones.values())
    steps = [s for d in drones.values() for s in d["pick_step_s"]]
    sep = truth.get("min_separation")
    return {
        "objects": len(start), "found": len(found), "picked": len(picked),
        "delivered": delivered,
        "mission_time_s": None if landed_s is None else round(landed_s, 1),
        "landed": sorted(landed),
        "max_in_drop_zone": truth.get("max_in_drop_zone"),
        "min_separation_m": None if sep is None else sep["m"],
        "min_separation": sep,
        "drones": drones,
        "picks": {"attempts": attempts, "held": held,
                  "attempts_per_delivered": round(attempts / delivered, 2) if delivered else None,
                  "success_per_attempt": round(held / attempts, 3) if attempts else None,
                  "step_p90_s": _pct(steps, 0.9), "step_s": sorted(steps)},
    }
