"""The mission plan: for each drone its partition, lanes, waiting spot, drop spot and home.

``build_plan(field, n)`` is deterministic: every drone (and the fast simulator) computes the same
plan from the same field file and roster size, so lane ids can name work across the fleet.
Uav ids are 1..n; partition i (counter-clockwise from the first cut) goes to uav i+1.
"""

from __future__ import annotations

import math

import msgspec
from shapely.geometry import Polygon

from fleet.mission import coverage, partition
from fleet.mission.coverage import Lane, Xy
from fleet.mission.errors import GeometryError
from fleet.mission.field import Field, footprint_m


MIN_GAP_M = 2.5  # waiting spots and homes at least this far apart


class UavPlan(msgspec.Struct, frozen=True):
    uav: int
    partition: Polygon
    lanes: tuple[Lane, ...]
    wait_xy: Xy  # on the drop zone's perimeter (wait_offset_m outside it), facing the partition
    home_xy: Xy
    start_xy: Xy  # first point of the first lane


class Plan(msgspec.Struct, frozen=True):
    field: Field
    uavs: tuple[UavPlan, ...]
    drop_xy: Xy  # the drop spot: the drop zone's centre
    footprint_m: float
    cut_angles_rad: tuple[float, ...]

    def for_uav(self, uav: int) -> UavPlan:
        for p in self.uavs:
            if p.uav == uav:
                return p
        raise GeometryError("uav", f"no uav {uav} in a plan for {len(self.uavs)} uavs")

    def lane(self, lane_id: int) -> Lane:
        for p in self.uavs:
            for ln in p.lanes:
                if ln.id == lane_id:
                    return ln
        raise GeometryError("lane", f"no lane {lane_id} in this plan")


def build_plan(field: Field, n_uavs: int) -> Plan:
    pieces, cuts = partition.equal_area(field.area, field.drop_zone, n_uavs)
    if field.homes_enu and len(field.homes_enu) != n_uavs:
        raise GeometryError("homes", f"{len(field.homes_enu)} homes given for {n_uavs} uavs")
    fp = footprint_m(field)
    m = field.mission
    avoid = field.drop_zone.buffer(0.5, join_style="mitre")
    uavs = []
    next_id = 0
    mids = [(cuts[i] + cuts[i + 1]) / 2 for i in range(n_uavs)]
    waits = partition.spots_around(field.area, field.drop_zone, mids, m.wait_offset_m, MIN_GAP_M)
    homes = (list(field.homes_enu) if field.homes_enu else
             partition.spots_around(field.area, field.drop_zone, mids, m.wait_offset_m + m.home_offset_m,
                                    MIN_GAP_M))
    for i, piece in enumerate(pieces):
        wait, home = waits[i], homes[i]
        lanes = coverage.lanes(piece, fp, m.overlap, first_id=next_id, start_near=wait,
                               max_lane_m=m.max_lane_m, avoid=avoid, fence=field.area)
        next_id += len(lanes)
        start = lanes[0].start if lanes else wait
        uavs.append(UavPlan(i + 1, piece, tuple(lanes), wait, home, start))
    c = field.drop_zone.centroid
    return Plan(field, tuple(uavs), (c.x, c.y), fp, tuple(cuts))


def area_of(plan: Plan) -> list[float]:
    return [p.partition.area for p in plan.uavs]


def heading_rad(a: Xy, b: Xy) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


LAYER_M = 0.8  # drone k (1..n) searches and transits at search altitude + (k - 1) layers


def mission_config(plan: Plan, uav: int, layered: bool = False):
    """The mission FSM's configuration for ``uav`` (see :mod:`fleet.mission.fsm`).

    ``layered`` (the worker): each drone flies at its own altitude, ``LAYER_M`` above the one
    before, so drones whose paths cross (transits, and lanes of neighbouring partitions, which
    may pass half a spacing beyond their edge) pass above one another; the lanes' spacing was
    chosen for the lowest, so higher layers only see more.  Picks start from the field's search
    altitude (the picking FSM's top) and drops from the release altitude, one drone at a time.
    The strategy simulator's point drones cannot collide and fly without."""
    from fleet.mission.fsm import MissionConfig

    u = plan.for_uav(uav)
    m = plan.field.mission
    alt = m.search_alt_m + (LAYER_M * (u.uav - 1) if layered else 0.0)
    return MissionConfig(u.wait_xy, plan.drop_xy, u.home_xy, alt, m.release_alt_m,
                         m.speed_m_s, keep_out=plan.field.drop_zone.bounds,
                         fence=plan.field.area.bounds)
