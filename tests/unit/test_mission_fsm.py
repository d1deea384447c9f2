"""The mission state machine: every transition, the failure ones, and lease use."""

from __future__ import annotations

import msgspec
import pytest

from fleet.mission import fsm, picking
from fleet.mission.commands import (Delivered, GotoEnu, Grip, HandOver, Inputs, Land, LaneDone, LeaseStatus,
                                    Picked, Release, ReleaseLease, RenewLease, RequestLease, Sighting,
                                    StateChanged,
                                    WorkUpdate)
from fleet.mission.coverage import Lane

CFG = fsm.MissionConfig(wait_xy=(6.0, 0.0), drop_xy=(0.0, 0.0), home_xy=(10.0, 5.0),
                        keep_out=(-2.0, -2.0, 2.0, 2.0), fence=(-50.0, -50.0, 50.0, 50.0))
LANES = (Lane(0, (10.0, 10.0), (30.0, 10.0)), Lane(1, (30.0, 14.0), (10.0, 14.0)))
GRANTED = LeaseStatus("granted", 30.0)


def inp(x, y, z, **kw) -> Inputs:
    kw.setdefault("drop_xy", CFG.drop_xy)  # the zone in sight, where it was surveyed
    return Inputs((x, y, z), **kw)


def state(mode: str, **kw) -> fsm.MissionState:
    return msgspec.structs.replace(fsm.initial(LANES), mode=mode, anchor=(10.0, 5.0, 3.0), **kw)


def changes(cmds) -> list[tuple[str, str]]:
    return [(c.old, c.new) for c in cmds if isinstance(c, StateChanged)]


def setpoint(cmds) -> GotoEnu:
    gs = [c for c in cmds if isinstance(c, GotoEnu)]
    assert gs, f"no set-point in {cmds}"
    return gs[-1]


def test_takeoff_climbs_in_place_then_goes_to_the_start():
    s = fsm.initial(LANES)
    s, cmds = fsm.step(s, inp(10, 5, 0.0), 0.0, CFG)
    assert s.mode == "takeoff" and setpoint(cmds) == GotoEnu(10, 5, 3.0, 2.0)
    s, cmds = fsm.step(s, inp(10, 5, 2.8), 3.0, CFG)
    assert changes(cmds) == [("takeoff", "go_to_start")] and any(isinstance(c, Grip) for c in cmds)
    s, cmds = fsm.step(s, inp(10, 5, 3.0), 3.1, CFG)
    assert setpoint(cmds) == GotoEnu(10, 10, 3.0, 2.0)
    s, cmds = fsm.step(s, inp(10.2, 10, 3.0), 9.0, CFG)
    assert ("go_to_start", "search") in changes(cmds) and s.mode == "search"


def test_search_flies_the_lanes_in_order_and_reports_each_done():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3), 0.0, CFG)
    assert setpoint(cmds) == GotoEnu(30, 10, 3.0, 2.0)
    s, cmds = fsm.step(s, inp(30, 10, 3), 1.0, CFG)
    assert LaneDone(0) in cmds and [ln.id for ln in s.lanes] == [1] and setpoint(cmds).y_m == 14.0
    s, cmds = fsm.step(s, inp(30, 14, 3), 2.0, CFG)
    s, cmds = fsm.step(s, inp(10, 14, 3), 3.0, CFG)
    assert LaneDone(1) in cmds and changes(cmds) == [("search", "go_home")]


def test_area_done_with_more_work_expected_waits_above_home_then_takes_new_work():
    s = state("search", lanes=(), lane_phase=0)
    s, cmds = fsm.step(s, inp(20, 10, 3, more_work_expected=True), 0.0, CFG)
    assert changes(cmds) == [("search", "await_work")]
    s, cmds = fsm.step(s, inp(20, 10, 3, more_work_expected=True), 1.0, CFG)
    assert setpoint(cmds) == GotoEnu(10, 5, 3.0, 2.0)
    s2, cmds = fsm.step(s, inp(20, 10, 3, more_work_expected=True, work=WorkUpdate(LANES[1:])), 2.0, CFG)
    assert changes(cmds) == [("await_work", "go_to_start")] and s2.lanes == LANES[1:]
    s3, cmds = fsm.step(s, inp(20, 10, 3, more_work_expected=False), 2.0, CFG)
    assert changes(cmds) == [("await_work", "go_home")]


def test_work_update_keeps_the_current_lane_when_it_is_still_first():
    s = state("search", lane_phase=1)
    s, _ = fsm.step(s, inp(20, 10, 3, work=WorkUpdate(LANES[:1])), 0.0, CFG)
    assert s.lanes == LANES[:1] and s.lane_phase == 1
    s, _ = fsm.step(s, inp(20, 10, 3, work=WorkUpdate(LANES[1:])), 0.1, CFG)
    assert s.lanes == LANES[1:] and s.lane_phase == 0


def test_an_object_seen_starts_picking_and_a_pick_goes_to_drop():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(20.5, 10.2)), 0.0, CFG)
    assert changes(cmds) == [("search", "picking")] and s.resume_xy == (20, 10)
    assert setpoint(cmds).x_m == 20.5
    done = msgspec.structs.replace(s.pick, phase="press", pressed=True, since_s=0.0,
                                   target_z_m=0.25)
    s = msgspec.structs.replace(s, pick=done)
    s, cmds = fsm.step(s, inp(20.5, 10.2, 0.3, gripper_picked=True), 0.6, CFG)
    assert ("picking", "go_to_drop") in changes(cmds) and s.carrying
    assert any(isinstance(c, Picked) for c in cmds)


def test_a_failed_pick_returns_where_it_was_found_skips_that_object_and_resumes():
    s = state("picking", resume_xy=(20.0, 10.0),
              pick=msgspec.structs.replace(picking.start((22.0, 10.0), (20, 10, 3)), phase="fallback",
                                           attempts=CFG.pick.max_attempts - 1, confidence=0.0,
                                           good=(22.0, 10.0, 3.0)))
    s, cmds = fsm.step(s, inp(22.0, 10.0, 3.0), 0.0, CFG)
    assert not changes(cmds) and s.mode == "picking", "back at the top it looks a while first"
    s, cmds = fsm.step(s, inp(22.0, 10.0, 3.0), CFG.pick.reacquire_s + 0.01, CFG)
    assert changes(cmds) == [("picking", "return")] and s.skip == ((22.0, 10.0),)
    assert setpoint(cmds) == GotoEnu(20.0, 10.0, 3.0, 2.0)
    s, cmds = fsm.step(s, inp(20.0, 10.0, 3.0, seen=True, object_xy=(22.1, 10.0)), 1.0, CFG)
    assert changes(cmds) == [("return", "search")]
    s, cmds = fsm.step(s, inp(20.0, 10.0, 3.0, seen=True, object_xy=(22.1, 10.0)), 1.1, CFG)
    assert s.mode == "search", "a given-up object is not picked again"


def to_waiting():
    s = state("go_to_drop", carrying=True, resume_xy=(20.0, 10.0))
    s, cmds = fsm.step(s, inp(15, 0, 3), 0.0, CFG)
    assert setpoint(cmds) == GotoEnu(6, 0, 3, 2.0) and s.mode == "go_to_drop"
    s, cmds = fsm.step(s, inp(6, 0, 3), 10.0, CFG)
    assert changes(cmds) == [("go_to_drop", "waiting")] and RequestLease() in cmds
    return s


def test_no_entry_without_a_grant_and_requests_are_repeated():
    s = to_waiting()
    for t, lease in [(10.5, LeaseStatus("pending")), (11.0, LeaseStatus("none")), (12.5, LeaseStatus("denied"))]:
        s, cmds = fsm.step(s, inp(6, 0, 3, lease=lease), t, CFG)
        assert s.mode == "waiting" and setpoint(cmds) == GotoEnu(6, 0, 3, 2.0), f"entered at t={t} on {lease}"
    assert RequestLease() in cmds, "asks again after lease_retry_s"


def test_a_grant_with_too_little_left_is_renewed_not_used():
    s = to_waiting()
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=LeaseStatus("granted", CFG.enter_margin_s - 1)), 13.0, CFG)
    assert s.mode == "waiting" and RenewLease() in cmds


def enter_drop():
    s = to_waiting()
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=GRANTED), 11.0, CFG)
    assert changes(cmds) == [("waiting", "drop")] and s.has_lease
    assert setpoint(cmds) == GotoEnu(0, 0, CFG.release_alt_m, 2.0)
    return s


def test_drop_releases_confirms_leaves_then_releases_the_lease_and_returns():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(0, 0, 2.0, lease=GRANTED, gripper_picked=True), 14.0, CFG)
    assert Release() in cmds and s.drop_phase == "release"
    s, cmds = fsm.step(s, inp(0, 0, 2.0, lease=GRANTED, gripper_picked=False), 14.6, CFG)
    assert Delivered() in cmds and s.delivered == 1 and not s.carrying
    assert setpoint(cmds) == GotoEnu(6, 0, 3, 2.0)
    s, cmds = fsm.step(s, inp(3, 0, 2.5, lease=GRANTED), 16.0, CFG)
    assert ReleaseLease() not in cmds, "the lease is kept until the drone is out of the zone"
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=GRANTED), 18.0, CFG)
    assert ReleaseLease() in cmds and changes(cmds) == [("drop", "return")] and not s.has_lease
    s, cmds = fsm.step(s, inp(6, 0, 3), 18.1, CFG)
    assert setpoint(cmds) == GotoEnu(20.0, 10.0, 3.0, 2.0), "back to where the object was found"
    s, cmds = fsm.step(s, inp(20, 10, 3), 30.0, CFG)
    assert changes(cmds) == [("return", "search")]


def test_the_lease_is_renewed_inside_and_the_zone_left_before_it_runs_out():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=LeaseStatus("granted", CFG.renew_below_s - 1)), 14.0, CFG)
    assert RenewLease() in cmds and s.drop_phase == "enter"
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=LeaseStatus("granted", CFG.exit_margin_s - 0.5)), 15.0, CFG)
    assert s.drop_phase == "exit" and setpoint(cmds) == GotoEnu(6, 0, 3, 2.0)
    assert Release() not in cmds
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=LeaseStatus("none")), 17.0, CFG)
    assert changes(cmds) == [("drop", "waiting")] and ReleaseLease() in cmds and RequestLease() in cmds
    assert s.carrying, "still carrying: try again"


def test_losing_the_lease_inside_leaves_at_once():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=LeaseStatus("none")), 14.0, CFG)
    assert s.drop_phase == "exit" and setpoint(cmds) == GotoEnu(6, 0, 3, 2.0)


def test_a_gripper_that_never_lets_go_is_retried_then_sends_the_drone_home():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(0, 0, 2, lease=GRANTED, gripper_picked=True), 14.0, CFG)
    s, cmds = fsm.step(s, inp(0, 0, 2, lease=GRANTED, gripper_picked=True), 14.0 + CFG.release_retry_s, CFG)
    assert Release() in cmds, "release again"
    s, cmds = fsm.step(s, inp(0, 0, 2, lease=GRANTED, gripper_picked=True), 14.0 + CFG.release_timeout_s, CFG)
    assert s.drop_phase == "exit" and s.drop_result == "gripper"
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=GRANTED), 25.0, CFG)
    assert changes(cmds) == [("drop", "go_home")] and ReleaseLease() in cmds


def test_go_home_then_land_then_done():
    s = state("go_home")
    s, cmds = fsm.step(s, inp(5, 5, 3), 0.0, CFG)
    assert setpoint(cmds) == GotoEnu(10, 5, 3, 2.0)
    s, cmds = fsm.step(s, inp(10, 5, 3), 5.0, CFG)
    assert changes(cmds) == [("go_home", "land")] and Land() in cmds
    s, cmds = fsm.step(s, inp(10, 5, 1, landed=False), 6.0, CFG)
    assert cmds == [Land()]
    s, cmds = fsm.step(s, inp(10, 5, 0, landed=True), 9.0, CFG)
    assert changes(cmds) == [("land", "done")]
    s, cmds = fsm.step(s, inp(10, 5, 0, landed=True), 10.0, CFG)
    assert cmds == []


@pytest.mark.parametrize("mode", ["go_to_start", "search", "picking", "go_to_drop", "waiting", "drop",
                                  "return", "await_work", "go_home", "takeoff"])
def test_operator_hold_and_resume_from_every_airborne_state(mode):
    pk = picking.start((20.0, 10.0), (20, 10, 3)) if mode == "picking" else None
    s = state(mode, pick=pk, resume_xy=(20.0, 10.0))
    s, cmds = fsm.step(s, inp(20, 10, 3, operator="hold"), 0.0, CFG)
    assert changes(cmds) == [(mode, "hold")] and setpoint(cmds) == GotoEnu(20, 10, 3, 2.0)
    s, cmds = fsm.step(s, inp(20, 10, 3), 5.0, CFG)
    assert s.mode == "hold" and setpoint(cmds) == GotoEnu(20, 10, 3, 2.0)
    s, cmds = fsm.step(s, inp(20, 10, 3, operator="resume"), 6.0, CFG)
    assert changes(cmds)[0] == ("hold", mode)


def test_offboard_loss_holds_without_set_points_and_resume_needs_offboard_back():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3, offboard=False), 0.0, CFG)
    assert changes(cmds) == [("search", "hold")] and s.reason == "offboard lost"
    assert not any(isinstance(c, GotoEnu) for c in cmds), "PX4 has control: no set-points"
    s, cmds = fsm.step(s, inp(20, 10, 3, offboard=False, operator="resume"), 1.0, CFG)
    assert s.mode == "hold", "cannot resume without OFFBOARD"
    s, cmds = fsm.step(s, inp(20, 10, 3, offboard=True), 2.0, CFG)
    assert s.mode == "hold" and setpoint(cmds) == GotoEnu(20, 10, 3, 2.0)
    s, cmds = fsm.step(s, inp(20, 10, 3, operator="resume"), 3.0, CFG)
    assert changes(cmds)[0] == ("hold", "search")


def test_hold_inside_the_zone_keeps_renewing_the_lease():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=GRANTED, operator="hold"), 14.0, CFG)
    assert s.mode == "hold" and s.has_lease
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=LeaseStatus("granted", 5.0)), 20.0, CFG)
    assert RenewLease() in cmds


def test_low_battery_goes_home_but_finishes_a_drop_first():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3, battery_frac=0.1), 0.0, CFG)
    assert changes(cmds) == [("search", "go_home")] and s.reason == "battery low"
    s = to_waiting()
    s, cmds = fsm.step(s, inp(6, 0, 3, battery_frac=0.1), 11.0, CFG)
    assert changes(cmds) == [("waiting", "go_home")] and ReleaseLease() in cmds, "withdraws its request"
    s = enter_drop()
    s, cmds = fsm.step(s, inp(0, 0, 2, lease=GRANTED, battery_frac=0.1, gripper_picked=True), 14.0, CFG)
    assert s.mode == "drop" and s.home_after
    s, cmds = fsm.step(s, inp(0, 0, 2, lease=GRANTED, battery_frac=0.1), 14.6, CFG)
    s, cmds = fsm.step(s, inp(6, 0, 3, lease=GRANTED, battery_frac=0.1), 18.0, CFG)
    assert changes(cmds) == [("drop", "go_home")] and ReleaseLease() in cmds


def test_operator_go_home():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3, operator="go_home"), 0.0, CFG)
    assert changes(cmds) == [("search", "go_home")]


def test_abort_lands_where_it_is_and_gives_the_lease_back():
    s = enter_drop()
    s, cmds = fsm.step(s, inp(1, 0, 2.5, lease=GRANTED, operator="abort"), 14.0, CFG)
    assert changes(cmds) == [("drop", "aborted")] and ReleaseLease() in cmds and Land() in cmds
    s, cmds = fsm.step(s, inp(1, 0, 1.0, operator="resume"), 15.0, CFG)
    assert s.mode == "aborted" and cmds == [Land()]


def test_a_peer_idle_hands_objects_over_instead_of_picking():
    s = state("search", lane_phase=1)
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(21.0, 10.0), delegate=True), 0.0, CFG)
    assert HandOver(21.0, 10.0) in cmds and s.mode == "search"
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(21.1, 10.0), delegate=False), 0.1, CFG)
    assert s.mode == "search", "an object handed over is left for its spot search"
    spot = Lane(7, (21.0, 10.0), (21.001, 10.0), dwell_s=3.0)
    s = msgspec.structs.replace(s, lanes=(spot,), lane_phase=2, since_s=0.0)
    s, cmds = fsm.step(s, inp(21, 10, 3, seen=True, object_xy=(21.1, 10.0), delegate=True), 0.5, CFG)
    assert s.mode == "picking", "a spot search picks what it came for"


def test_a_disc_seen_at_a_spot_further_down_the_list_is_not_handed_on_again():
    """A drone that holds a spot for a disc (say, adopted from a lost finder) and sees that disc
    on its way elsewhere leaves it to that spot: a second spot for it would send two drones."""
    later = Lane(1_000_001, (21.0, 10.0), (21.001, 10.0), dwell_s=3.0)
    s = msgspec.structs.replace(state("search", lane_phase=1), lanes=(LANES[0], later))
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(21.4, 10.5), delegate=True), 0.0, CFG)
    assert not any(isinstance(c, HandOver) for c in cmds) and s.mode == "search"
    assert Sighting(21.4, 10.5) in cmds  # still reported seen, once
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(21.4, 10.5), delegate=True), 0.05, CFG)
    assert not any(isinstance(c, (HandOver, Sighting)) for c in cmds)
    # a disc a metre and more from the spot is another disc: handed on as before
    s, cmds = fsm.step(s, inp(20, 10, 3, seen=True, object_xy=(22.6, 10.0), delegate=True), 0.1, CFG)
    assert HandOver(22.6, 10.0) in cmds


def _spot_pick(disc_xy):
    """A courier on a spot lane for (21, 10) (then a plan lane) that picks a disc at ``disc_xy``."""
    spot = Lane(7, (21.0, 10.0), (21.001, 10.0), dwell_s=3.0)
    s = msgspec.structs.replace(state("search", lane_phase=2, since_s=0.0),
                                lanes=(spot, LANES[1]))
    s, cmds = fsm.step(s, inp(21, 10, 3, seen=True, object_xy=disc_xy), 0.5, CFG)
    assert s.mode == "picking"
    done = msgspec.structs.replace(s.pick, phase="press", pressed=True, since_s=0.5,
                                   target_z_m=0.25)
    s, cmds = fsm.step(msgspec.structs.replace(s, pick=done),
                       inp(disc_xy[0], disc_xy[1], 0.3, gripper_picked=True), 1.1, CFG)
    assert ("picking", "go_to_drop") in changes(cmds)
    return s, cmds


def test_a_spot_picked_where_another_drones_estimate_put_it_ends_its_lane():
    # the finder's estimate and the courier's drift apart: the disc is 1.6 m from the point
    s, cmds = _spot_pick((22.3, 10.9))
    assert LaneDone(7) in cmds and [ln.id for ln in s.lanes] == [1] and s.resume_xy is None
    # after the drop it goes on to its next work, not back to where it picked
    s = msgspec.structs.replace(s, mode="return", carrying=False)
    s, cmds = fsm.step(s, inp(6, 0, 3), 20.0, CFG)  # at the waiting spot, done dropping
    assert ("return", "search") in changes(cmds)
    s, cmds = fsm.step(s, inp(6, 0, 3), 20.1, CFG)
    sp = setpoint(cmds)
    assert s.mode == "search" and (sp.x_m, sp.y_m) == LANES[1].start


def test_a_disc_picked_beyond_the_spots_radius_leaves_the_spot_open():
    s, cmds = _spot_pick((24.0, 10.0))  # 3 m off: another disc, the spot's own is still there
    assert not any(isinstance(c, LaneDone) for c in cmds) and s.lanes[0].id == 7
    assert s.resume_xy == (21, 10)


HIGH = msgspec.structs.replace(CFG, search_alt_m=4.6)  # the top layer of three drones
SPOT = Lane(7, (21.0, 10.0), (21.001, 10.0), dwell_s=3.0)


def test_a_spot_not_seen_from_its_point_is_looked_for_on_a_square_around_it_at_the_drones_layer():
    s = msgspec.structs.replace(state("search", lane_phase=0), lanes=(SPOT, LANES[1]))
    s, cmds = fsm.step(s, inp(15, 10, 4.6), 0.0, HIGH)
    assert setpoint(cmds).z_m == 4.6, "to the spot at its own layer"
    s, cmds = fsm.step(s, inp(21, 10, 4.6), 5.0, HIGH)
    assert s.lane_phase == 2 and s.since_s == 5.0 and setpoint(cmds).z_m == 4.6, "the dwell"
    s, cmds = fsm.step(s, inp(21, 10, 4.6), 7.9, HIGH)
    assert (setpoint(cmds).x_m, setpoint(cmds).y_m) == (21.001, 10.0)
    corners = [(22.501, 11.5), (19.501, 11.5), (19.501, 8.5), (22.501, 8.5)]
    for k, c in enumerate(corners):
        s, cmds = fsm.step(s, inp(*(corners[k - 1] if k else (21, 10)), 4.6), 8.1 + k, HIGH)
        sp = setpoint(cmds)
        assert (round(sp.x_m, 3), round(sp.y_m, 3), sp.z_m) == (*c, 4.6), f"corner {k}"
        assert not any(isinstance(c, LaneDone) for c in cmds)
    s, cmds = fsm.step(s, inp(*corners[-1], 4.6), 12.5, HIGH)
    assert LaneDone(7) in cmds and (setpoint(cmds).x_m, setpoint(cmds).y_m) == LANES[1].start
    # a disc seen on the square is picked: the courier picks what it came for
    s = msgspec.structs.replace(state("search", lane_phase=4), lanes=(SPOT, LANES[1]))
    s, cmds = fsm.step(s, inp(19.5, 11.5, 4.6, seen=True, object_xy=(19.0, 12.3)), 0.0, HIGH)
    assert s.mode == "picking"
    # a plan lane has no square
    s = msgspec.structs.replace(state("search", lane_phase=2, since_s=0.0), lanes=LANES)
    s, cmds = fsm.step(s, inp(30, 10, 4.6), 1.0, HIGH)
    assert LaneDone(0) in cmds


def test_a_spots_square_stays_in_the_field_and_out_of_the_drop_zone():
    from fleet.mission import aim
    by_zone = Lane(8, (3.5, 0.0), (3.501, 0.0), dwell_s=3.0)  # 1.5 m east of the zone's edge
    cs = [(round(x, 3), round(y, 3)) for x, y in aim.ring(by_zone, CFG)]
    assert cs == [(5.001, 1.5), (5.001, -1.5)], "the corners by the zone are left out"
    by_edge = Lane(9, (49.5, 0.0), (49.501, 0.0), dwell_s=3.0)
    assert all(c[0] <= 50.0 for c in aim.ring(by_edge, CFG)), "clamped to the fence"
    s = msgspec.structs.replace(state("search", lane_phase=2, since_s=0.0), lanes=(SPOT,))
    s, cmds = fsm.step(s, inp(21, 10, 3), 3.5, msgspec.structs.replace(CFG, spot_ring_m=0.0))
    assert LaneDone(7) in cmds, "no square when spot_ring_m is 0"


def test_transit_goes_around_the_drop_zone():
    s = state("go_home")
    s, cmds = fsm.step(s, inp(-10, 0, 3), 0.0, CFG)
    sp = setpoint(cmds)
    assert (sp.x_m, sp.y_m) != (10.0, 5.0) and abs(sp.y_m) > 2.0, f"flew straight over the zone: {sp}"


def test_a_lane_passed_a_metre_aside_is_flown_and_the_next_one_follows():
    from fleet.mission.coverage import Lane

    lanes = (Lane(0, (0.0, 0.0), (10.0, 0.0)), Lane(1, (10.0, 0.0), (20.0, 0.0)))  # collinear
    s = msgspec.structs.replace(fsm.initial(lanes), mode="search", lane_phase=1,
                                anchor=(0.0, 0.0, 3.0))
    # 1.5 m beyond lane 0's end and 0.8 m aside (outside arrive_tol_m): it was hovering here
    s, cmds = fsm.step(s, inp(11.5, 0.8, 3.0), 0.0, CFG)
    assert [c.lane_id for c in cmds if isinstance(c, LaneDone)] == [0]
    assert s.lanes[0].id == 1
    s = msgspec.structs.replace(fsm.initial(lanes), mode="search", lane_phase=1,
                                anchor=(0.0, 0.0, 3.0))
    s, cmds = fsm.step(s, inp(9.0, 0.8, 3.0), 0.1, CFG)  # short of the end: not flown yet
    assert not [c for c in cmds if isinstance(c, LaneDone)] and s.lanes[0].id == 0


def test_a_pick_a_peer_keeps_ends_at_once_climbing_back_without_skipping_the_disc():
    """Seed 7 (session 14): given up to the peer below, the pick went on blind for 4.5 s and
    came down from 3.8 m to 3.0 m, 0.28 m from that peer."""
    from fleet.mission import picking

    pk = picking.start((20.0, 10.0), (19.0, 10.0, 3.8))
    s = state("picking", pick=pk, resume_xy=(19.0, 10.0), lanes=LANES)
    s, cmds = fsm.step(s, inp(19.8, 10.0, 3.5, seen=False, pick_taken=True), 5.0, CFG)
    assert changes(cmds) == [("picking", "return")] and s.skip == ()
    assert setpoint(cmds).z_m == CFG.search_alt_m, "back up to its own layer"
    s, cmds = fsm.step(s, inp(19.0, 10.0, 3.0), 8.0, CFG)
    assert changes(cmds) == [("return", "search")]


def test_a_drop_without_a_fresh_sight_of_the_zone_looks_from_above_first():
    """The seed-9 drop (session 14): no sight of the zone for 72 s, the estimate 1.6 m off; it
    came straight down on the surveyed centre and let go 2.08 m from the real one, outside."""
    s = to_waiting()
    blind = dict(lease=GRANTED, gripper_picked=True, drop_xy=None)
    s, cmds = fsm.step(s, inp(6, 0, 3, **blind), 11.0, CFG)
    assert s.mode == "drop" and setpoint(cmds) == GotoEnu(0, 0, CFG.search_alt_m, 2.0), \
        "over the surveyed centre at search altitude, not down"
    s, cmds = fsm.step(s, inp(0.1, 0, 3, **blind), 13.0, CFG)
    assert s.drop_phase == "look" and Release() not in cmds
    s, cmds = fsm.step(s, inp(0, 0, 3, **blind), 13.0 + CFG.drop_look_s - 0.1, CFG)
    assert setpoint(cmds).z_m == CFG.search_alt_m, "still looking"
    seen = (1.5, -0.5)  # the camera finds the zone: down over it
    s, cmds = fsm.step(s, inp(0, 0, 3, **{**blind, "drop_xy": seen}), 14.0, CFG)
    assert setpoint(cmds) == GotoEnu(1.5, -0.5, CFG.release_alt_m, 2.0)
    fast = (1.0, 0.0, 0.0)  # at the point and height, still closing at 1 m/s: not yet
    s, cmds = fsm.step(s, inp(1.3, -0.5, 2.0, vel=fast, **{**blind, "drop_xy": seen}), 16.0, CFG)
    assert Release() not in cmds
    s, cmds = fsm.step(s, inp(1.45, -0.5, 2.0, vel=(0.2, 0.0, 0.0),
                              **{**blind, "drop_xy": seen}), 16.5, CFG)
    assert Release() in cmds and s.drop_phase == "release"


def test_a_drop_that_never_sees_the_zone_releases_over_the_surveyed_centre_after_looking():
    s = to_waiting()
    blind = dict(lease=GRANTED, gripper_picked=True, drop_xy=None)
    s, _ = fsm.step(s, inp(6, 0, 3, **blind), 11.0, CFG)
    s, _ = fsm.step(s, inp(0, 0, 3, **blind), 13.0, CFG)
    s, cmds = fsm.step(s, inp(0, 0, 3, **blind), 13.0 + CFG.drop_look_s, CFG)
    assert setpoint(cmds) == GotoEnu(0, 0, CFG.release_alt_m, 2.0), "looked long enough: down"
    s, cmds = fsm.step(s, inp(0, 0, 2.0, **blind), 18.0, CFG)
    assert Release() in cmds


def test_the_drop_aims_at_the_zone_as_the_camera_sees_it():
    s = enter_drop()
    seen = (1.2, -0.8)  # the estimate's bias puts the zone here in the drone's frame
    s, cmds = fsm.step(s, inp(0, 0, 2.0, lease=GRANTED, gripper_picked=True, drop_xy=seen), 14.0, CFG)
    assert Release() not in cmds, "over the surveyed centre is not over the zone seen"
    assert setpoint(cmds) == GotoEnu(1.2, -0.8, CFG.release_alt_m, 2.0)
    s, cmds = fsm.step(s, inp(1.1, -0.7, 2.0, lease=GRANTED, gripper_picked=True, drop_xy=seen),
                       16.0, CFG)
    assert Release() in cmds and s.drop_phase == "release"
    s, cmds = fsm.step(s, inp(1.2, -0.8, 2.0, lease=GRANTED, gripper_picked=True, drop_xy=seen),
                       16.2, CFG)
    assert setpoint(cmds) == GotoEnu(1.2, -0.8, CFG.release_alt_m, 2.0), "held over it while releasing"


def test_the_zone_and_the_waiting_spot_move_with_the_zone_as_the_camera_sees_it():
    from fleet.mission import aim
    seen = inp(6, 0, 3, drop_xy=(1.0, -0.5))  # the estimate's bias: the zone seen 1.1 m off
    assert aim.keep_out(seen, CFG) == (-1.0, -2.5, 3.0, 1.5)
    assert aim.wait_at(seen, CFG) == (7.0, -0.5)
    assert aim.keep_out(inp(6, 0, 3), CFG) == CFG.keep_out, "no fresh fix: the plan's box"
    # the lease is asked for at the moved waiting spot, not at the planned one
    s = state("go_to_drop", carrying=True)
    s, cmds = fsm.step(s, inp(6, 0, 3, drop_xy=(1.0, -0.5)), 0.0, CFG)
    assert s.mode == "go_to_drop" and (setpoint(cmds).x_m, setpoint(cmds).y_m) == (7.0, -0.5)
    s, cmds = fsm.step(s, inp(7, -0.5, 3, drop_xy=(1.0, -0.5)), 0.1, CFG)
    assert s.mode == "waiting" and RequestLease() in cmds
    # a drone west of the zone going east rounds the box as seen: its line passes north of the
    # planned box (y 2.3 with the clearance) but crosses the seen one (up to y 3.8)
    west = fsm.step(state("go_home"), inp(-3.0, 2.6, 3), 0.0, CFG)[1]
    assert (setpoint(west).x_m, setpoint(west).y_m) == CFG.home_xy, "the plan's box: straight"
    shifted = fsm.step(state("go_home"), inp(-3.0, 2.6, 3, drop_xy=(0.0, 1.5)), 0.0, CFG)[1]
    assert (setpoint(shifted).x_m, setpoint(shifted).y_m) != CFG.home_xy, "around the seen zone"


def test_a_pick_from_a_higher_layer_comes_down_only_once_over_its_disc():
    s = msgspec.structs.replace(state("search", lane_phase=1), lanes=LANES)
    s, cmds = fsm.step(s, inp(18, 10, 4.6, seen=True, object_xy=(21.0, 10.0)), 0.0, HIGH)
    assert s.mode == "picking" and setpoint(cmds).z_m == 4.6, "across at its own layer"
    s, cmds = fsm.step(s, inp(20, 10, 4.6, seen=True, object_xy=(21.0, 10.0)), 0.5, HIGH)
    assert setpoint(cmds).z_m == 4.6
    s, cmds = fsm.step(s, inp(20.7, 10, 4.6, seen=True, object_xy=(21.0, 10.0)), 1.0, HIGH)
    assert setpoint(cmds).z_m == 3.0, "over it: straight down"
    # the lowest layer (its altitude is the picking's top) is not held up
    s = msgspec.structs.replace(state("search", lane_phase=1), lanes=LANES)
    s, cmds = fsm.step(s, inp(18, 10, 3.0, seen=True, object_xy=(21.0, 10.0)), 0.0, CFG)
    assert s.mode == "picking" and setpoint(cmds).z_m == 3.0


def test_a_drone_well_below_its_layer_climbs_where_it_is_before_it_flies_on():
    s = state("go_to_drop", carrying=True)
    s, cmds = fsm.step(s, inp(20, 10, 0.5), 0.0, HIGH)  # just picked, at the disc
    sp = setpoint(cmds)
    assert (sp.x_m, sp.y_m, sp.z_m) == (20, 10, 4.6), "straight up first"
    s, cmds = fsm.step(s, inp(20, 10, 4.3), 2.0, HIGH)
    sp = setpoint(cmds)
    assert (sp.x_m, sp.y_m) != (20, 10) and sp.z_m == 4.6, "within 0.4 m of its layer: on its way"


def test_a_lane_point_in_the_zone_as_seen_is_flown_just_outside_it():
    from fleet.mission import aim
    seen = (1.2, 0.4)  # the zone seen 1.2 m east of where the plan has it
    lane = Lane(0, (10.0, 0.0), (3.0, 0.0))  # ends 1 m off the surveyed zone, in the seen one
    assert aim.reach(inp(10, 0, 3, drop_xy=seen), lane.end, CFG) == pytest.approx((3.55, 0.0))
    assert aim.reach(inp(10, 0, 3), lane.end, CFG) == lane.end, "no fresh fix: the plan's"
    s = msgspec.structs.replace(state("search", lane_phase=1), lanes=(lane, LANES[0]))
    s, cmds = fsm.step(s, inp(6, 0, 3, drop_xy=seen), 0.0, CFG)
    assert (setpoint(cmds).x_m, setpoint(cmds).y_m) == pytest.approx((3.55, 0.0))
    s, cmds = fsm.step(s, inp(3.6, 0, 3, drop_xy=seen), 1.0, CFG)
    assert LaneDone(0) in cmds, "reached where it can go: no hovering at the zone's edge"
