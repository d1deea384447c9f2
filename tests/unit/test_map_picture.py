"""The live map's picture (fleet.gcs.picture): pure, from snapshots, events and work messages."""

from __future__ import annotations

import pymap3d

from fleet.mission import field as ffield
from fleet.mission.plan import build_plan
from fleet.gcs.picture import TRACK_S, Picture, layout
from tests.conftest import ROOT

FIELD = ffield.load(ROOT / "deploy" / "field-paper.toml")
PLAN = build_plan(FIELD, 3)


def _snap(uav: int, e: float, n: float, status: str = "alive") -> dict:
    o = FIELD.origin
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, o.lat_deg, o.lon_deg, 0.0)
    return {"fleet": "t", "drones": [{"uav": uav, "status": status, "state": "search",
                                       "lat_deg": lat, "lon_deg": lon, "alt_m": 3.0}]}


def test_layout_has_the_field_zone_partitions_and_every_lane():
    lay = layout(FIELD, PLAN)
    assert len(lay["area"]) == 4 and len(lay["drop_zones"]) == 1
    assert [u["uav"] for u in lay["uavs"]] == [1, 2, 3]
    assert sum(len(u["lanes"]) for u in lay["uavs"]) == sum(len(p.lanes) for p in PLAN.uavs)


def test_positions_are_in_the_field_frame_with_a_track_and_a_course():
    pic = Picture(FIELD, PLAN)
    pic.frame(_snap(1, 0.0, 0.0), 0.0)
    d = pic.frame(_snap(1, 0.0, 2.0), 1.0)["drones"][0]
    assert abs(d["e_m"]) < 0.01 and abs(d["n_m"] - 2.0) < 0.01
    assert d["course_deg"] == 0.0 and len(d["track"]) == 2
    d = pic.frame(_snap(1, 2.0, 2.0), 2.0)["drones"][0]
    assert d["course_deg"] == 90.0


def test_the_track_forgets_what_is_older_than_its_window_and_a_lost_drone_adds_nothing():
    pic = Picture(FIELD, PLAN)
    pic.frame(_snap(1, 0.0, 0.0), 0.0)
    pic.frame(_snap(1, 5.0, 0.0), 1.0)
    d = pic.frame(_snap(1, 9.0, 0.0, status="lost"), TRACK_S + 0.5)["drones"][0]
    assert d["track"] == [[5.0, 0.0]] and d["status"] == "lost"


def test_sightings_of_one_disc_are_one_disc_picked_then_delivered():
    pic = Picture(FIELD, PLAN)
    pic.on_event(2, "detection", "", {"e_m": 5.0, "n_m": 5.0, "color": "red"}, 10.0)
    pic.on_event(2, "detection", "", {"e_m": 5.3, "n_m": 4.8}, 11.0)
    pic.on_event(1, "detection", "", {"e_m": -8.0, "n_m": 3.0}, 11.5)
    assert [d["status"] for d in pic.discs] == ["found", "found"]
    pic.on_event(2, "picked", "", {"e_m": 5.1, "n_m": 5.0}, 12.0)
    assert pic.frame(_snap(2, 5.0, 5.0), 12.0)["drones"][0]["holding"] is True
    pic.on_event(2, "delivered", "", {}, 20.0)
    assert pic.discs[0] == {"e_m": 5.0, "n_m": 5.0, "color": "red", "status": "delivered",
                            "found_by": 2, "by": 2}
    assert pic.discs[1]["status"] == "found"
    assert pic.frame(_snap(2, 0.0, -15.0), 21.0)["drones"][0]["holding"] is False


def test_lanes_taken_over_are_those_owned_that_the_plan_gave_to_another():
    pic = Picture(FIELD, PLAN)
    mine = [ln.id for ln in PLAN.for_uav(1).lanes]
    theirs = [ln.id for ln in PLAN.for_uav(2).lanes][:2]
    pic.on_work(1, tuple(mine + theirs), ())
    d = pic.frame(_snap(1, 0.0, 0.0), 0.0)["drones"][0]
    assert d["taken_over"] == sorted(theirs) and set(d["lanes"]) == set(mine + theirs)
