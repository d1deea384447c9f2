"""The simulator's truth for the mission report, written by ``fleet sim world`` to one JSON file.

:class:`TruthRecorder` is stepped by the simulator's runner after the vehicles (it has no
socket) and samples, at ``sample_hz``, every vehicle's true pad position in the world frame:

* ``max_in_drop_zone``: the most vehicles ever over a drop zone at once (above 0.2 m);
* ``min_separation_m``: the smallest 3-D distance between two airborne vehicles (both above
  ``airborne_m``), with when and which;
* ``paths``: each vehicle's track at ``path_hz`` (``[t_s, e, n, u]``);
* ``approaches``: near a free disc (within ``approach_m`` horizontally, below 3.5 m), the
  altitude and horizontal distance to it over time (``[t_s, disc, u, dist]``): the pick plots;
* ``est_err``: the horizontal error of each vehicle's position estimate (its ``est_err``);
* ``zone_intervals``: ``[uav, enter_s, exit_s]`` over a drop zone (open: ``exit_s`` None);
* discs (true position, holder, delivered), who picked (``grasps``: ``[t_s, uav, disc]``) and
  who delivered what.

Times are seconds of the simulator's wall clock.  The file is replaced atomically every
``write_period_s`` and on :meth:`close`, so a reader never sees half of it.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path


class TruthRecorder:
    sock = None  # the runner steps it like a vehicle without a socket
    gripper = None

    def __init__(self, world, vehicles: dict, path: str | Path, sample_hz: float = 20.0,
                 path_hz: float = 2.0, write_period_s: float = 1.0, airborne_m: float = 0.5,
                 approach_m: float = 1.5, wall=time.time) -> None:
        self.world, self.vehicles, self.path, self.wall = world, vehicles, Path(path), wall
        self.sample_dt, self.path_dt, self.write_dt = 1.0 / sample_hz, 1.0 / path_hz, write_period_s
        self.airborne_m, self.approach_m = airborne_m, approach_m
        self._next_sample = self._next_path = self._next_write = 0.0
        self.max_in_zone = 0
        self.min_sep: dict | None = None
        self.paths: dict[int, list] = {u: [] for u in vehicles}
        self.approaches: dict[int, list] = {u: [] for u in vehicles}
        self.est_err: dict[int, list] = {u: [] for u in vehicles}
        self.grasps: list = []
        self.delivered_by: dict[int, int] = {}
        self._holder = {d.id: d.held_by for d in world.discs}
        self.discs_start = [{"id": d.id, "color": d.color, "e_m": round(d.e_m, 2),
                             "n_m": round(d.n_m, 2)} for d in world.discs]
        self.poses: dict[int, tuple[float, float, float]] = {}
        self.intervals: list[list] = []  # [uav, enter_s, exit_s | None] over a drop zone
        self._inside: dict[int, list] = {}

    def on_readable(self, now: float) -> None:
        pass

    def send_due(self, now: float) -> None:
        pass

    def step(self, now: float, dt: float) -> None:
        if now < self._next_sample - 1e-6:
            return
        self._next_sample = now + self.sample_dt
        t = round(self.wall(), 2)
        self.poses = {u: v.world_pose() for u, v in self.vehicles.items()}
        self._discs(t)
        zones = self.world.zones
        inside = 0
        for uav, (e, n, u) in self.poses.items():
            now_in = u > 0.2 and any(z.contains(e, n) for z in zones)
            inside += now_in
            if now_in and uav not in self._inside:
                self._inside[uav] = rec = [uav, t, None]
                self.intervals.append(rec)
            elif not now_in and uav in self._inside:
                self._inside.pop(uav)[2] = t
        self.max_in_zone = max(self.max_in_zone, inside)
        air = [(u, p) for u, p in self.poses.items() if p[2] > self.airborne_m]
        for i, (a, pa) in enumerate(air):
            for b, pb in air[i + 1:]:
                d = math.dist(pa, pb)
                if self.min_sep is None or d < self.min_sep["m"]:
                    self.min_sep = {"m": round(d, 3), "t_s": t, "uavs": [a, b]}
        for u, (e, n, z) in self.poses.items():
            free = [d for d in self.world.discs if d.held_by is None and not d.delivered]
            near = min(free, key=lambda d: math.hypot(d.e_m - e, d.n_m - n), default=None)
            if near is not None and z < 3.5:
                dist = math.hypot(near.e_m - e, near.n_m - n)
                if dist <= self.approach_m:
                    self.approaches[u].append([t, near.id, round(z, 3), round(dist, 3)])
        if now >= self._next_path:
            self._next_path = now + self.path_dt
            for u, (e, n, z) in self.poses.items():
                self.paths[u].append([t, round(e, 2), round(n, 2), round(z, 2)])
                err = getattr(self.vehicles[u], "est_err", None)
                if err is not None:
                    self.est_err[u].append(round(math.hypot(err.e, err.n), 3))
        if now >= self._next_write:
            self._next_write = now + self.write_dt
            self.write()

    def _discs(self, t: float) -> None:
        for d in self.world.discs:
            before = self._holder.get(d.id)
            if d.held_by is not None and before is None:
                self.grasps.append([t, d.held_by, d.id])
            elif d.held_by is None and before is not None and d.delivered:
                self.delivered_by.setdefault(d.id, before)
            self._holder[d.id] = d.held_by

    def summary(self) -> dict:
        return {
            "stamp_s": round(self.wall(), 2),
            "max_in_drop_zone": self.max_in_zone,
            "min_separation": self.min_sep,
            "poses": {str(u): [round(c, 2) for c in p] for u, p in self.poses.items()},
            "discs": [{"id": d.id, "color": d.color, "e_m": round(d.e_m, 2), "n_m": round(d.n_m, 2),
                       "held_by": d.held_by, "delivered": d.delivered} for d in self.world.discs],
            "zones": [{"name": z.name, "e_m": z.e_m, "n_m": z.n_m, "width_m": z.width_m,
                       "length_m": z.length_m} for z in self.world.zones],
            "discs_start": self.discs_start,
            "zone_intervals": self.intervals,
            "grasps": self.grasps,
            "delivered_by": {str(k): v for k, v in self.delivered_by.items()},
            "paths": {str(u): p for u, p in self.paths.items()},
            "approaches": {str(u): a for u, a in self.approaches.items()},
            "est_err_m": {str(u): e for u, e in self.est_err.items()},
        }

    def write(self) -> None:
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.summary()))
        os.replace(tmp, self.path)

    def statistics(self) -> dict[str, int]:
        return {"max_in_drop_zone": self.max_in_zone}

    def close(self) -> None:
        self.write()


def read(path: str | Path) -> dict | None:
    """The last truth written, or None when there is none yet (or it cannot be read)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
