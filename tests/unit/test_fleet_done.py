"""The fleet decides when it is done (``--discs-known``): the worker's tally of the deliveries
the fleet itself reported, the mission FSM going home on it (searching and empty-handed only),
and each drone's own altitude layer."""

from __future__ import annotations

import msgspec

from fleet.wire import messages as m
from fleet.mission import fsm
from fleet.mission.commands import Inputs, StateChanged
from fleet.mission.coverage import Lane
from fleet.peer.view import View
from fleet.worker.fleetsense import Tally

CFG = fsm.MissionConfig(wait_xy=(6.0, 0.0), drop_xy=(0.0, 0.0), home_xy=(10.0, 5.0),
                        keep_out=(-2.0, -2.0, 2.0, 2.0), fence=(-50.0, -50.0, 50.0, 50.0))
LANES = (Lane(0, (10.0, 10.0), (30.0, 10.0)),)


def view(**delivered: int) -> m.FleetView:
    return m.FleetView(uav=1, stamp_s=0.0, members=[
        m.MemberView(uav=int(k[1:]), status="alive", delivered=v) for k, v in delivered.items()])


def test_the_tally_adds_up_the_fleets_reports_and_never_counts_down():
    t = Tally(1, expected=4)
    assert t.update(None, 0) == 0 and not t.done
    assert t.update(view(u1=0, u2=1, u3=1), 1) == 3 and not t.done  # its own count is newer
    assert t.update(view(u1=1, u2=0, u3=1), 1) == 3, "a restarted daemon's 0 lowers nothing"
    assert t.update(view(u1=1, u2=2, u3=1), 1) == 4 and t.done
    unknown = Tally(1)
    assert unknown.update(view(u2=9), 0) == 9 and not unknown.done, "none expected: never done"


def test_the_daemons_view_carries_each_drones_reported_deliveries():
    v = View([1, 2], stale_after_s=2.0)
    v.on_telemetry(m.Telemetry(uav=2, stamp_s=0.0, delivered=3), 0.0)
    assert [mv.delivered for mv in v.snapshot(0.0)] == [0, 3]
    back = m.decode(m.encode(m.FleetView(uav=1, stamp_s=0.0, members=v.snapshot(0.0))),
                    m.FleetView)
    assert back.members[1].delivered == 3


def _search() -> fsm.MissionState:
    return msgspec.structs.replace(fsm.initial(LANES), mode="search", lane_phase=1,
                                   anchor=(10.0, 5.0, 3.0))


def test_a_searching_drone_goes_home_when_the_fleet_is_done():
    s, cmds = fsm.step(_search(), Inputs((20.0, 10.0, 3.0), fleet_done=True), 1.0, CFG)
    assert s.mode == "go_home" and StateChanged("search", "go_home",
                                                "the fleet delivered every disc expected") in cmds


def test_a_drone_carrying_a_disc_delivers_it_first():
    s = msgspec.structs.replace(_search(), mode="go_to_drop", carrying=True)
    s, _ = fsm.step(s, Inputs((20.0, 10.0, 3.0), fleet_done=True), 1.0, CFG)
    assert s.mode == "go_to_drop"
    s, _ = fsm.step(_search(), Inputs((20.0, 10.0, 3.0)), 1.0, CFG)
    assert s.mode == "search", "not done: it searches on"


def test_each_drone_of_a_layered_plan_flies_at_its_own_altitude():
    from fleet.mission import field as mfield, plan as mplan

    plan = mplan.build_plan(mfield.load("deploy/field-paper.toml"), 3)
    alts = [mplan.mission_config(plan, u, layered=True).search_alt_m for u in (1, 2, 3)]
    assert alts == [3.0, 3.0 + mplan.LAYER_M, 3.0 + 2 * mplan.LAYER_M]
    assert mplan.mission_config(plan, 3).search_alt_m == 3.0
    assert mplan.mission_config(plan, 3, layered=True).pick.top_alt_m == 3.0


class _Client:
    def __init__(self, view):
        self.view = view

    def latest_view(self):
        return self.view


def test_a_disc_another_drone_is_picking_is_not_mine_and_the_lower_id_keeps_it():
    import pymap3d

    from fleet.worker.fleetsense import Taken

    lat0, lon0 = 22.305, 39.103
    lat, lon, _ = pymap3d.enu2geodetic(6.2, 6.6, 0.0, lat0, lon0, 0.0)
    picking = m.MemberView(uav=2, status="alive", state=m.MissionState.PICKING,
                           lat_deg=float(lat), lon_deg=float(lon))
    searching = msgspec.structs.replace(picking, uav=3, state=m.MissionState.SEARCH)
    client = _Client(m.FleetView(uav=1, stamp_s=0.0, members=[picking, searching]))
    mine_3 = Taken(3, client, lat0, lon0)
    assert mine_3.by_other(6.3, 6.5, picking=False) and mine_3.by_other(6.3, 6.5, picking=True)
    assert not mine_3.by_other(12.0, 6.5, picking=False), "far from the picker"
    mine_1 = Taken(1, client, lat0, lon0)
    assert mine_1.by_other(6.3, 6.5, picking=False)
    assert not mine_1.by_other(6.3, 6.5, picking=True), "both picking it: uav 1 keeps it"
    assert not Taken(2, client, lat0, lon0).by_other(6.3, 6.5, picking=True), "its own"


def test_both_picking_one_disc_the_drone_further_down_keeps_it():
    """bench/mission_sim.py, seed 3: uav 2 had been picking a disc for 6 s when uav 1 saw it
    2.1 m from uav 2 (each estimate biased by a metre or two), came down onto it as the lower
    id, and uav 2 gave up at 0.5 m under it: the two were 0.075 m apart.  Now a disc 3 m from
    a picker is the picker's, and of two drones picking one disc the lower keeps it."""
    import pymap3d

    from fleet.worker.fleetsense import Taken

    lat0, lon0 = 22.305, 39.103
    lat, lon, _ = pymap3d.enu2geodetic(12.5, -0.7, 0.0, lat0, lon0, 0.0)
    low = m.MemberView(uav=2, status="alive", state=m.MissionState.PICKING, lat_deg=float(lat),
                       lon_deg=float(lon), alt_m=488.5)
    mine_1 = Taken(1, _Client(m.FleetView(uav=1, stamp_s=0.0, members=[low])), lat0, lon0)
    assert mine_1.by_other(13.4, -2.7, picking=False), "2.2 m off: the same disc, uav 2's"
    assert not mine_1.by_other(12.5, 3.0, picking=False), "3.7 m off: another disc"
    assert mine_1.by_other(12.6, -0.8, picking=True, alt_m=491.0), "uav 2 is 2.5 m lower"
    assert mine_1.kept_by == (2, "2.5 m lower")
    assert not mine_1.by_other(12.6, -0.8, picking=True, alt_m=488.0), "uav 1 is lower"
    assert not mine_1.by_other(12.6, -0.8, picking=True, alt_m=489.2), "level: the lower id"
    assert not mine_1.by_other(12.6, -0.8, picking=True), "no altitude: the lower id"
    mine_3 = Taken(3, _Client(m.FleetView(uav=3, stamp_s=0.0, members=[low])), lat0, lon0)
    assert mine_3.by_other(12.6, -0.8, picking=True, alt_m=489.2), "level: uav 2 keeps it"
    assert not mine_3.by_other(12.6, -0.8, picking=True, alt_m=487.0), "uav 3 is 1.5 m lower"
