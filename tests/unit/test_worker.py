"""The worker's pure parts and its owner loop with fake PX4, camera, gripper and daemon: frames,
the carrot, the lease fence, perception's drop-zone filter, the executor, daemon loss."""

from __future__ import annotations

import collections
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from fleet.wire import messages as m
from fleet.gripper import GripperError
from fleet.mission import commands as c, fsm
from fleet.mission.coverage import Lane
from fleet.px4 import modes
from fleet.vision.detection import Detection, Result
from fleet.vision.model import GroundModel
from fleet.worker import perception
from fleet.worker.camera import scaled_model
from fleet.worker.execute import Executor
from fleet.worker.frames import HomeFrame, carrot
from fleet.worker.lease import LeaseTracker
from fleet.worker.sharing import CUT_BAND_M
from fleet.worker.shell import Worker


def upd(event="status", phase="hold", holding=True, remaining=2.5, epoch=1, deadline=0.0):
    return m.LeaseUpdate(zone="drop", event=event, phase=phase, holding=holding,
                         remaining_s=remaining, epoch=epoch, deadline_mono_s=deadline)


# -- frames and carrot ----------------------------------------------------------------------------
def test_home_frame_round_trip_and_latlon():
    f = HomeFrame.of(22.3048645, 39.1030000, 22.3050000, 39.1030000)
    assert abs(f.home_e_m) < 0.01 and abs(f.home_n_m + 15.0) < 0.1
    p = f.to_field((1.0, 2.0, 3.0))
    assert f.to_local(p) == (1.0, 2.0, 3.0)
    lat, lon = f.latlon(p[0], p[1])
    assert abs(lat - 22.3048645 - 2.0 / 110_700) < 2e-6


def test_carrot_limits_the_lead_and_settles_on_the_target():
    sp = carrot((0.0, 0.0, 3.0), (10.0, 0.0, 3.0), 2.0)
    assert math.isclose(sp[0], 2.0) and sp[2] == 3.0
    assert carrot((0.0, 0.0, 3.0), (0.5, 0.5, 3.0), 2.0) == (0.5, 0.5, 3.0)


# -- lease fence ----------------------------------------------------------------------------------
def test_lease_granted_until_its_own_deadline_without_updates():
    lt = LeaseTracker(fence_lead_s=0.25)
    assert lt.status(0.0).state == "none"
    lt.feed([(10.0, upd(phase="want", holding=False, remaining=0.0))])
    assert lt.status(10.0).state == "pending"
    lt.feed([(10.1, upd(event="entered", deadline=12.6))])
    st = lt.status(11.0)
    assert st.state == "granted" and math.isclose(st.remaining_s, 12.6 - 0.25 - 11.0)
    assert lt.status(12.4).state == "pending" and lt.ends == ["deadline"]  # fenced, daemon silent


def test_lease_renewal_extends_and_must_exit_or_not_holding_ends_at_once():
    lt = LeaseTracker()
    lt.feed([(0.0, upd(event="entered", deadline=2.5)), (1.2, upd(event="renewed", deadline=4.0))])
    assert lt.status(3.0).state == "granted"
    lt.feed([(3.1, upd(event="must_exit", holding=False, phase="idle"))])
    assert lt.status(3.1).state == "none" and lt.ends == ["must_exit"]
    lt.feed([(4.0, upd(event="entered", epoch=2, deadline=6.5))])
    lt.feed([(4.2, upd(holding=False, phase="want", epoch=2))])
    assert lt.status(4.2).state == "pending"
    lt.feed([(5.0, upd(event="entered", epoch=3, deadline=7.5))])
    lt.daemon_lost()
    assert lt.status(5.1).state == "none"


def test_lease_deadline_is_the_earlier_of_deadline_and_arrival_plus_remaining():
    lt = LeaseTracker(fence_lead_s=0.0)
    lt.feed([(10.0, upd(event="entered", remaining=1.0, deadline=20.0))])
    assert math.isclose(lt.status(10.5).remaining_s, 0.5)


# -- perception -----------------------------------------------------------------------------------
LENS = perception.Lens(scaled_model(480), 480, 360)


def test_scaled_model_keeps_the_lens_angle():
    a, b = GroundModel(), scaled_model(320)
    assert math.isclose(a.tan_angle(200.0), b.tan_angle(100.0))


def test_observe_takes_the_first_disc_outside_the_drop_zone():
    dets = [Detection("red", 239.5, 179.5, 10, 0.9), Detection("blue", 339.5, 179.5, 10, 0.9)]
    zone = (-1.0, -1.0, 1.0, 1.0)  # the centre disc lies in it: a delivered one
    s = perception.observe(Result(dets, None), (0.0, 0.0, 3.0), math.pi / 2, LENS, zone, 0.3)
    assert s.seen and s.color == "blue" and s.ignored == 1 and s.object_xy[0] > 1.5
    s = perception.observe(Result(dets[:1], None), (0.0, 0.0, 3.0), 0.0, LENS, zone, 0.3)
    assert not s.seen and s.ignored == 1
    assert not perception.observe(Result(dets, None), (5.0, 5.0, 0.32), 0.0, LENS, None, 0.3).seen


# -- executor -------------------------------------------------------------------------------------
class FakeLink:
    def __init__(self):
        self.setpoints, self.lands, self.mode = [], 0, modes.OFFBOARD

    def set_position_enu(self, e, n, u, yaw_rad=None, vel_enu_m_s=None):
        self.setpoints.append((e, n, u))
        self.feed_forward = vel_enu_m_s

    def set_velocity_enu(self, *a):
        self.setpoints.append(("v", *a))

    def land(self):
        self.lands += 1


class FakeGripper:
    def __init__(self, fail=False):
        self.fail, self.calls, self.button = fail, [], False

    def grab(self):
        if self.fail:
            raise GripperError("no OK for 'G'")
        self.calls.append("G")

    def release(self):
        self.calls.append("R")

    def held(self):
        return self.button

    def close(self):
        pass


class FakeClient:
    def __init__(self):
        self.requests, self.events, self.reports, self.acks = [], [], [], []
        self.commands = collections.deque()
        self.daemon_alive = True
        self.updates = []

    def request_lease(self, zone):
        self.requests.append(("request", zone))

    def release_lease(self, zone):
        self.requests.append(("release", zone))

    def put_event(self, kind, text="", data=None):
        self.events.append((kind, text))

    def put_report(self, r):
        self.reports.append(r)

    def put_ack(self, a):
        self.acks.append(a)

    def lease_updates_nowait(self, zone):
        out, self.updates = self.updates, []
        return out

    def latest_view(self):
        return None  # no fleet view yet: no other drone is picking, nothing delivered


def test_executor_turns_commands_into_setpoints_gripper_lease_and_events():
    link, grip, client = FakeLink(), FakeGripper(fail=True), FakeClient()
    frame = HomeFrame(10.0, -5.0, 0.0, 0.0)
    ex = Executor(1, link, grip, client, frame, "drop", lambda k, t="", d=None: client.put_event(k, t))
    ex.run([c.GotoEnu(0.0, 0.0, 3.0), c.GotoEnu(20.0, -5.0, 3.0, 2.0), c.Grip(), c.RequestLease(),
            c.StateChanged("a", "b", "why"), c.Land()], (10.0, -5.0, 3.0), modes.OFFBOARD, 100.0)
    assert link.setpoints == [(2.0, 0.0, 3.0)]  # the last goto only, as a carrot, local frame
    assert link.lands == 1 and client.requests == [("request", "drop")]
    kinds = [k for k, _ in client.events]
    assert "warning" in kinds and "state" in kinds  # the gripper failure is an event
    ex.run([c.Land()], (10.0, -5.0, 3.0), modes.OFFBOARD, 100.5)
    ex.run([c.Land()], (10.0, -5.0, 3.0), modes.LAND, 103.0)
    assert link.lands == 1  # once, and never again while PX4 is landing


def test_a_moving_target_goes_to_px4_with_its_velocity_fed_forward():
    link, client = FakeLink(), FakeClient()
    ex = Executor(1, link, FakeGripper(), client, HomeFrame(10.0, -5.0, 0.0, 0.0), "drop",
                  lambda *a: None)
    ex.run([c.GotoEnu(10.1, -5.0, 0.5, 1.0, 0.04, -0.01)], (10.0, -5.0, 0.5), modes.OFFBOARD, 1.0)
    assert link.feed_forward == (0.04, -0.01, 0.0)
    ex.run([c.GotoEnu(10.1, -5.0, 0.5, 1.0)], (10.0, -5.0, 0.5), modes.OFFBOARD, 1.05)
    assert link.feed_forward is None, "a still target: a plain position set-point"


# -- the owner loop with fakes --------------------------------------------------------------------
class LoopLink(FakeLink):
    def __init__(self, pos):
        super().__init__()
        self.tel = SimpleNamespace(position_enu_m=pos, velocity_enu_m_s=(0.0, 0.0, 0.0),
                                   attitude_rad=(0.0, 0.0, 0.0), mode=modes.OFFBOARD,
                                   landed=False, armed=True, battery_remaining=0.9,
                                   global_position=(22.3, 39.1, 13.0, 3.0), lidar_m=None,
                                   stamps={})

    def check(self):
        pass

    def telemetry(self):
        return self.tel

    def events_nowait(self):
        return []

    def statistics(self):
        return {}


class NoCamera:
    lens = LENS

    def read_nowait(self):
        return None

    def statistics(self):
        return {}


def _worker(mode: str, pos=(0.0, 6.0, 3.0)):
    cfg = fsm.MissionConfig(wait_xy=(0.0, 6.0), drop_xy=(0.0, 0.0), home_xy=(0.0, 12.0),
                            enter_margin_s=1.0, renew_below_s=1.5, exit_margin_s=0.3)
    st = fsm.MissionState(mode=mode, lanes=(Lane(0, (5.0, 5.0), (5.0, 15.0)),), carrying=True,
                          lease_sent_s=0.0)
    link, client = LoopLink(pos), FakeClient()
    w = Worker(1, link, NoCamera(), None, FakeGripper(), client, HomeFrame(0.0, 0.0, 22.3, 39.1),
               cfg, st, "drop", (-2.0, -2.0, 2.0, 2.0), 0.3, 10.0)
    return w, link, client


def test_every_drone_holds_its_layer_on_the_range_sensor():
    """``fleet worker``'s default: the range sensor gives the height up to a metre above the
    drone's own layer.  It was 4 m for all, so the top layer of three (4.6 m) flew on the
    estimate, biased by a few tenths of a metre while the layers are 0.8 m apart: two drones
    crossed 0.436 m apart (bench/mission_sim.py, seed 4)."""
    from fleet.mission import plan as mplan
    from fleet.mission.field import load
    from fleet.worker import cli

    root = Path(__file__).resolve().parents[2]
    plan = mplan.build_plan(load(str(root / "deploy/field-paper.toml")), 3)
    for u in plan.uavs:
        layer = mplan.mission_config(plan, u.uav, layered=True).search_alt_m
        w, link, _client = _worker("search", pos=(5.0, 5.0, layer + 0.4))  # estimate 0.4 m high
        w.lidar_below_m = cli.lidar_below_m(None, layer)
        # the range sensor is 0.1 m above the pad
        link.tel.lidar_m, link.tel.stamps = layer + 0.1, {"DISTANCE_SENSOR": 1.0}
        w.tick(1.0)
        assert w.poses.at(1.0).u_m == pytest.approx(layer), f"uav {u.uav} at {layer} m"
    assert cli.lidar_below_m(2.5, 4.6) == 2.5, "the flag still rules"


def test_waits_at_the_spot_until_the_daemon_grants_then_enters():
    w, link, client = _worker("waiting")
    for t in (100.0, 100.05, 100.1):
        w.tick(t)
    assert w.state.mode == "waiting" and all(math.dist(sp[:2], (0.0, 6.0)) < 1e-6
                                              for sp in link.setpoints)
    client.updates = [(100.1, upd(event="entered", deadline=102.8))]
    w.tick(100.15)
    assert w.state.mode == "drop" and w.state.has_lease
    assert link.setpoints[-1][1] < 6.0  # heading into the zone


def test_daemon_loss_in_the_zone_leaves_first_then_holds_and_resumes():
    w, link, client = _worker("waiting")
    client.updates = [(0.0, upd(event="entered", deadline=1e9))]
    w.tick(1.0)
    assert w.state.mode == "drop"
    client.daemon_alive = False
    w.tick(1.05)  # the lease counts as lost at once: out of the zone first, no hold inside it
    assert w.state.mode == "waiting" and not w.state.has_lease  # the fake sits at the spot
    assert client.requests[-2:] == [("release", "drop"), ("request", "drop")]
    assert ("warning", "peer daemon lost: holding") in client.events
    w.tick(1.1)
    assert w.state.mode == "hold" and w.state.held == "waiting"
    client.daemon_alive = True
    w.tick(1.2)
    assert w.state.mode == "waiting"


def test_operator_commands_for_other_drones_are_ignored():
    w, link, client = _worker("search", pos=(5.0, 5.0, 3.0))
    client.commands.append(m.Command(verb="hold", stamp_s=0.0, uav=2))
    w.tick(1.0)
    assert w.state.mode == "search"
    client.commands.append(m.Command(verb="hold", stamp_s=0.0, uav=None))
    w.tick(1.05)
    w.tick(1.2)
    assert w.state.mode == "hold" and client.reports  # and it reports at the state rate
    assert client.reports[-1].state == m.MissionState.HOLD


def test_observe_leaves_a_neighbours_disc_to_its_owner():
    dets = [Detection("red", 339.5, 179.5, 10, 0.9)]  # about 2 m east
    mine_west = lambda e, n: e < 1.0  # noqa: E731
    s = perception.observe(Result(dets, None), (0.0, 0.0, 3.0), math.pi / 2, LENS, None, 0.3,
                           mine=mine_west)
    assert not s.seen and s.ignored == 1
    s = perception.observe(Result(dets, None), (0.0, 0.0, 3.0), math.pi / 2, LENS, None, 0.3,
                           mine=lambda e, n: True)
    assert s.seen


def test_a_disc_handed_on_does_not_hide_the_next_disc_in_the_frame():
    """The FSM leaves a disc it handed on alone, so perception must pass over it: nearer the
    image centre all along, it hid a disc 2.3 m from it for a whole pass, and that disc was
    never delivered (bench/mission_sim.py seed 4, session 14)."""
    import msgspec

    w, _link, _client = _worker("search")
    w.state = msgspec.structs.replace(w.state, carrying=False, handed=((6.0, 8.0),))
    handed, other = perception.Fix(6.2, 8.1, "red"), perception.Fix(8.2, 9.0, "orange")
    sight = perception.choose([handed, other], None, mine=w.mine)
    assert sight.seen and sight.object_xy == (8.2, 9.0) and sight.ignored == 1
    spot = msgspec.structs.replace(w.state, lanes=(Lane(1000001, (6.0, 8.0), (6.0, 8.001), 3.0),))
    w.state = spot  # back as the courier of that spot: it is the object again
    assert perception.choose([handed, other], None, mine=w.mine).object_xy == (6.2, 8.1)


def test_a_disc_just_past_the_partitions_border_is_the_drones_too():
    """Neighbours place a disc by their border each with its own estimate, about 1 m off: both
    could put it in the other's partition (docs/mission.md, "A disc by a cut")."""
    from fleet.mission.field import rectangle

    mine = perception.partition_test(rectangle(5.0, 5.0, 10.0, 10.0))  # 0..10 x 0..10
    assert mine(5.0, 5.0) and mine(10.9, 5.0) and mine(5.0, -0.9)
    assert not mine(11.2, 5.0) and not mine(5.0, 11.5)
    assert perception.PARTITION_MARGIN_M * 2 == CUT_BAND_M, "the same band as work sharing's"


def test_below_a_few_metres_the_height_is_the_range_sensors_and_setpoints_move_back():
    """The FSM flies the range sensor's height; PX4 gets its own frame's height: the estimate
    reads 3.4 m where the LiDAR (0.1 m above the pad) reads 2.6 m, so every position set-point
    is 0.9 m higher than the FSM's target; above lidar_below_m the estimate is used."""
    heights = []
    for lidar in (None, 2.6, 4.6):
        w, link, client = _worker("search", pos=(5.0, 5.0, 3.4))
        link.tel.lidar_m, link.tel.stamps = lidar, {"DISTANCE_SENSOR": 1.0}
        w.tick(1.0)
        heights.append((w.poses.at(1.0).u_m, link.setpoints[-1][2]))
    (u0, sp0), (u1, sp1), (u2, sp2) = heights
    assert u0 == 3.4 and u1 == pytest.approx(2.5) and u2 == 3.4
    assert sp1 == pytest.approx(sp0 + 0.9, abs=0.05)  # the same FSM target, in PX4's frame
    assert sp2 == pytest.approx(sp0)
    w, link, client = _worker("search", pos=(5.0, 5.0, 3.4))
    link.tel.lidar_m, link.tel.stamps = 2.6, {"DISTANCE_SENSOR": 0.0}
    w.tick(1.0)  # a LiDAR reading 1 s old is not used
    assert w.poses.at(1.0).u_m == 3.4
    link.tel.stamps = {"DISTANCE_SENSOR": 2.0}
    w.tick(2.0)
    link.tel.position_enu_m = (5.0, 5.0, 3.3)
    w.tick(3.0)  # late readings: the last offset (0.9 m) bridges, not the estimate's bias
    assert w.poses.at(3.0).u_m == pytest.approx(2.4) and w.execute.z_offset_m == pytest.approx(0.9)
    w.tick(8.0)  # for a few seconds only
    assert w.poses.at(8.0).u_m == 3.3


def test_a_pick_given_up_to_a_lower_peer_is_said_once(caplog):
    """The worker's ``mine`` while picking: a peer 2.5 m lower over the same disc keeps it, the
    worker says so once for the pick, and counts every refusal."""
    import msgspec
    import pymap3d

    from fleet.mission import picking

    w, link, client = _worker("search", pos=(5.0, 8.0, 3.0))
    lat, lon, _ = pymap3d.enu2geodetic(5.3, 8.2, 0.0, 22.3, 39.1, 0.0)
    peer = m.MemberView(uav=2, status="alive", state=m.MissionState.PICKING, lat_deg=float(lat),
                        lon_deg=float(lon), alt_m=486.0)
    client.latest_view = lambda: m.FleetView(uav=1, stamp_s=0.0, members=[peer])
    pk = picking.start((5.0, 8.0), (5.0, 8.0, 3.0))
    w.state = msgspec.structs.replace(w.state, mode="picking", pick=pk, since_s=12.0)
    w._alt_amsl_m = 488.5
    with caplog.at_level("INFO", logger="fleet.worker"):
        assert not w.mine(5.0, 8.0) and not w.mine(5.1, 8.0)
    said = [r.getMessage() for r in caplog.records if "giving it up" in r.getMessage()]
    assert said == ["uav 1: the disc at 5.00 E 8.00 N is uav 2's (2.5 m lower): giving it up"]
    assert w.statistics()["taken_refused"] == 2
    assert w._pick_taken, "the FSM is told on this tick's inputs"
    w._alt_amsl_m = 485.0  # now I am the lower: mine
    assert w.mine(5.0, 8.0)
