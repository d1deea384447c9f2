"""The live map's picture of the mission: drones with tracks, discs, lanes, zone, alerts.

:class:`Picture` folds what the ground station hears (its observer's snapshots, the drones'
events and work messages) into one JSON-ready dict per call of :meth:`Picture.frame`, in the
field's own ENU frame (metres east and north of the field file's origin).  Pure: data and ``now``
in, data out; the web server (:mod:`fleet.gcs.serve`) does the I/O.  The field and plan part
(:func:`layout`) is computed once from the field file, as every drone computes its own plan.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import pymap3d

from fleet.mission.field import Field
from fleet.mission.plan import Plan

TRACK_S = 180.0  # how much of each drone's path the map keeps
TRACK_STEP_M = 0.25  # a new track point only after this much motion
SAME_DISC_M = 1.5  # sightings closer than this are one disc
EVENTS_KEPT = 200


def layout(field: Field, plan: Plan | None) -> dict[str, Any]:
    """The static part of the map: field, drop zone, partitions, lanes, waiting spots, homes."""

    def ring(poly) -> list[list[float]]:
        return [[round(x, 3), round(y, 3)] for x, y in list(poly.exterior.coords)[:-1]]

    out: dict[str, Any] = {"name": field.name, "area": ring(field.area),
                           "drop_zones": [ring(field.drop_zone)], "uavs": []}
    if plan is not None:
        for p in plan.uavs:
            out["uavs"].append({
                "uav": p.uav, "partition": ring(p.partition),
                "lanes": [{"id": ln.id, "start": list(ln.start), "end": list(ln.end)}
                          for ln in p.lanes],
                "wait": list(p.wait_xy), "home": list(p.home_xy)})
    return out


class Picture:
    """What the map shows, updated from snapshots, events and work messages."""

    def __init__(self, field: Field | None, plan: Plan | None = None) -> None:
        self.field = field
        self.plan = plan
        self._planned = ({ln.id: p.uav for p in plan.uavs for ln in p.lanes} if plan else {})
        self.tracks: dict[int, deque[tuple[float, float, float]]] = {}
        self.lanes: dict[int, tuple[int, ...]] = {}  # uav -> lanes it owns now (its Progress)
        self.flown: dict[int, tuple[int, ...]] = {}
        self.discs: list[dict[str, Any]] = []
        self.events: deque[dict[str, Any]] = deque(maxlen=EVENTS_KEPT)
        self._carrying: dict[int, int] = {}  # uav -> index in discs of the disc it picked

    # ---- inputs -------------------------------------------------------------------------

    def on_event(self, uav: int, kind: str, text: str, data: dict[str, Any], stamp_s: float) -> None:
        self.events.append({"uav": uav, "kind": kind, "text": text, "stamp_s": round(stamp_s, 3)})
        if kind in ("detection", "picked") and "e_m" in data and "n_m" in data:
            i = self._disc_at(float(data["e_m"]), float(data["n_m"]), data.get("color", ""))
            self.discs[i]["found_by"] = self.discs[i]["found_by"] or uav
            if kind == "picked":
                self.discs[i]["status"] = "picked"
                self.discs[i]["by"] = uav
                self._carrying[uav] = i
        elif kind == "delivered" and uav in self._carrying:
            d = self.discs[self._carrying.pop(uav)]
            d["status"] = "delivered"
            d["by"] = uav

    def on_work(self, uav: int, lanes: tuple[int, ...], flown: tuple[int, ...]) -> None:
        """A drone's ``Progress``: the lanes it owns now and the foreign lanes it has flown."""
        self.lanes[uav] = tuple(lanes)
        self.flown[uav] = tuple(flown)

    def _disc_at(self, e: float, n: float, color: str) -> int:
        for i, d in enumerate(self.discs):
            if d["status"] != "delivered" and math.dist((d["e_m"], d["n_m"]), (e, n)) < SAME_DISC_M:
                if color and not d["color"]:
                    d["color"] = color
                return i
        self.discs.append({"e_m": round(e, 2), "n_m": round(n, 2), "color": color,
                           "status": "found", "found_by": None, "by": None})
        return len(self.discs) - 1

    # ---- output -------------------------------------------------------------------------

    def enu_of(self, lat_deg: float | None, lon_deg: float | None) -> tuple[float, float] | None:
        if self.field is None or lat_deg is None or lon_deg is None:
            return None
        o = self.field.origin
        e, n, _ = pymap3d.geodetic2enu(lat_deg, lon_deg, 0.0, o.lat_deg, o.lon_deg, 0.0)
        return float(e), float(n)

    def frame(self, snap: dict[str, Any], now_s: float) -> dict[str, Any]:
        """One feed frame from an observer snapshot (``Observer.snapshot()``) at ``now_s``."""
        drones = []
        for d in snap.get("drones", []):
            uav = d["uav"]
            pos = self.enu_of(d.get("lat_deg"), d.get("lon_deg"))
            track = self.tracks.setdefault(uav, deque())
            if pos is not None and d.get("status") == "alive":
                if not track or math.dist(track[-1][1:], pos) >= TRACK_STEP_M:
                    track.append((now_s, *pos))
            while track and now_s - track[0][0] > TRACK_S:
                track.popleft()
            drones.append({
                "uav": uav, "status": d.get("status"), "age_s": d.get("age_s"),
                "state": d.get("state"), "worker_alive": d.get("worker_alive"),
                "e_m": None if pos is None else round(pos[0], 2),
                "n_m": None if pos is None else round(pos[1], 2),
                "alt_m": d.get("alt_m"), "battery_pct": d.get("battery_pct"),
                "course_deg": _course_deg(track),
                "holding": uav in self._carrying,
                "track": [[round(e, 2), round(n, 2)] for _, e, n in track],
                "lanes": list(self.lanes.get(uav, ())),
                "taken_over": sorted(i for i in self.lanes.get(uav, ())
                                     if self._planned.get(i) not in (None, uav)),
            })
        return {"fleet": snap.get("fleet"), "stamp_s": snap.get("stamp_s"), "drones": drones,
                "zones": snap.get("zones", {}), "alerts": snap.get("alerts", []),
                "discs": list(self.discs), "events": list(self.events)[-30:]}


def _course_deg(track) -> float | None:
    """Course over ground from the last track points (degrees from north, clockwise)."""
    if len(track) < 2:
        return None
    (_, e0, n0), (_, e1, n1) = track[-2], track[-1]
    return round(math.degrees(math.atan2(e1 - e0, n1 - n0)), 1) % 360.0
