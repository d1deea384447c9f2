"""The worker's owner loop: one thread, 20 Hz, that does every step of the drone's mission.

Per tick: PX4 telemetry and events (:class:`fleet.px4.Px4Link`), the pose into the pose
history, the newest result of the vision thread (:mod:`fleet.worker.vision_loop`: detection and
localisation at each frame's capture instant, never waited for) turned into the FSM's sighting
(:mod:`fleet.worker.perception`), the drop zone's offset as the camera sees it
(:mod:`fleet.mission.zone_sight`: the drop aims there, and discs seen inside the zone there are
delivered ones), the gripper's button, the lease updates and operator commands from the peer
daemon (:class:`fleet.peer.local.LocalClient`), one step of the mission FSM (:func:`fleet.mission.fsm.step`), its commands executed
(:mod:`fleet.worker.execute`), and the ``WorkerReport`` at the fleet's state rate.  With work
sharing (:mod:`fleet.worker.sharing`) the step also takes the protocol's work and feeds it the
FSM's lane commands.

Loss of OFFBOARD is an FSM input (it holds); loss of the daemon makes the shell ask the FSM to
hold (after leaving the drop zone: the lease counts as lost at once) and to resume when the
daemon is back.  A daemon gone for ``DAEMON_GIVE_UP_S`` sends the drone home: its peers have
taken it for lost and share out its lanes by then.  A thread of the link or the vision thread
that dies is raised here and ends the process non-zero.  Below ``lidar_below_m`` the height is
the downward range sensor's (DISTANCE_SENSOR), as in the paper; the executor moves height
targets back into PX4's frame.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import msgspec

from fleet import log
from fleet.wire import messages as m
from fleet.gripper import GripperError
from fleet.mission import fsm, picking, zone_sight
from fleet.mission.commands import Inputs
from fleet.px4 import Px4Error, modes
from fleet.worker import operator, perception
from fleet.worker.execute import Executor
from fleet.worker.frames import HomeFrame
from fleet.worker.lease import LeaseTracker
from fleet.worker.fleetsense import Taken, Tally
from fleet.worker.pose_history import Pose, PoseHistory
from fleet.worker.vision_loop import VisionLoop

_log = log.get("fleet.worker")
PERIOD_S = 0.05
LOOK_FRESH_S = 0.35  # a vision result older than this (since it was ready) is no sighting
LIDAR_BRIDGE_S = 5.0  # how long the last range-sensor offset stands in for late readings
DAEMON_GIVE_UP_S = 20.0
OPERATOR_VERBS = ("hold", "resume", "abort", "go_home", "land")
WIRE_STATE = {
    "takeoff": m.MissionState.TAKEOFF, "go_to_start": m.MissionState.SEARCH,
    "search": m.MissionState.SEARCH, "return": m.MissionState.SEARCH,
    "await_work": m.MissionState.SEARCH, "picking": m.MissionState.PICKING,
    "go_to_drop": m.MissionState.GO_TO_DROP, "waiting": m.MissionState.WAITING_TO_DROP,
    "drop": m.MissionState.DROP, "go_home": m.MissionState.GO_HOME,
    "land": m.MissionState.GO_HOME, "done": m.MissionState.LANDED,
    "hold": m.MissionState.HOLD, "aborted": m.MissionState.ABORT,
}


class Worker:
    def __init__(self, uav: int, link, camera, detector, gripper, client, frame: HomeFrame,
                 mission: fsm.MissionConfig, state: fsm.MissionState, zone: str,
                 zone_box, object_height_m: float, state_hz: float,
                 camera_above_pad_m: float = 0.2, mine=None, sharing=None,
                 lidar_above_pad_m: float = 0.1, lidar_below_m: float = 4.0,
                 discs_known: int = 0) -> None:
        self.uav, self.link, self.camera, self.detector = uav, link, camera, detector
        self.gripper, self.client, self.frame = gripper, client, frame
        self.cfg, self.state, self.zone, self.zone_box = mission, state, zone, zone_box
        self.object_height_m = object_height_m
        self.camera_above_pad_m = camera_above_pad_m  # the lens sits above the gripper's pad
        self.taken = Taken(uav, client, frame.origin_lat_deg, frame.origin_lon_deg)
        self._mine = mine
        self.sharing = sharing  # fleet.worker.sharing.WorkSharing, or None: static partitions
        self.lidar_above_pad_m, self.lidar_below_m = lidar_above_pad_m, lidar_below_m
        self.poses = PoseHistory()
        zsize = None if zone_box is None else (zone_box[2] - zone_box[0], zone_box[3] - zone_box[1])
        self.vision = VisionLoop(camera, detector, self.poses, object_height_m,
                                 camera_above_pad_m, zone_size_m=zsize)
        self.zone_sight = zone_sight.ZoneSight()
        self._look_seq = -1
        self._lidar_offset: tuple[float, float] | None = None  # (PX4 height - range height, when)
        self.report_period_s = 1.0 / state_hz
        self.lease = LeaseTracker()
        self.tally = Tally(uav, discs_known)  # the fleet's own deliveries (--discs-known)
        self.execute = Executor(uav, link, gripper, client, frame, zone, self.emit)
        self._next_report = 0.0
        self._daemon_hold = False
        self._daemon_was_alive = True
        self._daemon_lost_s: float | None = None
        self._gave_up = False
        self._held = False
        self._gripper_bad_s = -1e9
        self._traced_s = -1e9
        self._alt_amsl_m: float | None = None
        self._yielded_at: float | None = None  # when the pick given up began
        self._pick_taken = False
        self.stats = {"ticks": 0, "late": 0, "frames": 0, "seen": 0,
                      "ignored": 0}  # ignored: discs in frames left (the zone, not mine)

    # -- events and reports -------------------------------------------------------------------
    def emit(self, kind: str, text: str = "", data: dict[str, Any] | None = None) -> None:
        if kind == "warning":
            _log.warning("uav %d: %s", self.uav, text, extra={"uav": self.uav})
        try:
            self.client.put_event(kind, text, data)
        except Exception as exc:  # zenoh refusing a put must not stop the drone
            _log.warning("uav %d: event %s not sent: %r", self.uav, kind, exc)

    def report(self, tel, pos, wire_state: int | None = None) -> None:
        gp = tel.global_position
        self.client.put_report(m.WorkerReport(
            stamp_s=time.time(),
            state=int(wire_state if wire_state is not None else WIRE_STATE[self.state.mode]),
            lat_deg=gp[0] if gp else None, lon_deg=gp[1] if gp else None,
            alt_m=gp[2] if gp else None,
            e_m=pos[0] if pos else None, n_m=pos[1] if pos else None, u_m=pos[2] if pos else None,
            battery_pct=None if tel.battery_remaining is None else tel.battery_remaining * 100,
            flight_mode=tel.mode, armed=tel.armed, holding_object=self._held,
            delivered=self.state.delivered))

    # -- the loop -----------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        self.vision.start()
        try:
            next_t = time.monotonic()
            while not stop.is_set():
                self.tick(time.monotonic())
                next_t += PERIOD_S
                delay = next_t - time.monotonic()
                if delay > 0:
                    stop.wait(delay)
                else:
                    self.stats["late"] += 1
                    next_t = time.monotonic()
        finally:
            self.vision.stop()

    def tick(self, now: float) -> None:
        self.link.check()
        self.vision.check()
        self.stats["ticks"] += 1
        tel = self.link.telemetry()
        self._link_events()
        if tel.position_enu_m is None:
            return
        pos, self.execute.z_offset_m = self._height(self.frame.to_field(tel.position_enu_m),
                                                    tel, now)
        vel = tel.velocity_enu_m_s or (0.0, 0.0, 0.0)
        att = tel.attitude_rad or (0.0, 0.0, 0.0)
        self.poses.add(tel.stamps.get("LOCAL_POSITION_NED", now), Pose(*pos, *att))
        gp = tel.global_position  # AMSL, as the peers see this drone in their views
        self._alt_amsl_m = gp[2] if gp else None
        self._pick_taken = False  # set by mine() when a peer keeps the disc being picked
        sight = self._sight(now)
        self._held = self._button(now)
        self.lease.feed(self.client.lease_updates_nowait(self.zone))
        alive = self.client.daemon_alive
        if not alive:
            self.lease.daemon_lost()
        for why in self.lease.ends:
            self.emit("lease_ended", f"zone {self.zone}: {why}")
        self.lease.ends.clear()
        op = self._operator(alive, tel)
        battery = 1.0 if tel.battery_remaining is None else tel.battery_remaining
        work, more, delegate = (self.sharing.inputs(self.state, pos, now) if self.sharing
                                else (None, False, False))
        inp = Inputs(pos, vel, offboard=tel.mode == modes.OFFBOARD, landed=tel.landed,
                     battery_frac=battery, seen=sight.seen, object_xy=sight.object_xy,
                     fix_s=sight.capture_s,
                     gripper_picked=self._held, lease=self.lease.status(now), operator=op,
                     work=work, more_work_expected=more, delegate=delegate,
                     fleet_done=self._fleet_done(),
                     drop_xy=zone_sight.drop_xy(self.zone_sight, self.cfg.drop_xy, now),
                     pick_taken=self._pick_taken)
        before = self.state.pick
        self.state, cmds = fsm.step(self.state, inp, now, self.cfg)
        self._pick_retries(before, self.state.pick)
        self._press_started(before, self.state.pick, pos, now)
        if self.sharing is not None:
            self.sharing.commands(cmds, now, self.state)
        if self.state.mode == "picking" and now - self._traced_s >= 1.0:
            self._traced_s = now
            pk = self.state.pick
            _log.debug("uav %d: pick %s c=%.2f target %.2f m attempts %d at %.2f %.2f %.2f "
                       "object %.2f %.2f seen %s held %s", self.uav, pk.phase, pk.confidence,
                       pk.target_z_m, pk.attempts, *pos, *pk.object_xy, sight.seen, self._held,
                       extra={"uav": self.uav})
        self.execute.run(cmds, pos, tel.mode, now, vel)
        if now >= self._next_report:
            self._next_report = now + self.report_period_s
            self.report(tel, pos)

    def _height(self, est, tel, now: float):
        """The pose the FSM works with and PX4's height minus it: below ``lidar_below_m`` the
        range sensor's height above the ground; while its readings are late (a busy link) the
        last offset to PX4's estimate bridges the gap (it drifts slowly), for up to
        ``LIDAR_BRIDGE_S``; else the estimate's height."""
        if tel.lidar_m is not None and now - tel.stamps.get("DISTANCE_SENSOR", -1e9) < 0.5:
            h = tel.lidar_m - self.lidar_above_pad_m
            if h < self.lidar_below_m:
                self._lidar_offset = (est[2] - h, now)
                return (est[0], est[1], h), est[2] - h
            self._lidar_offset = None
        elif self._lidar_offset is not None and now - self._lidar_offset[1] < LIDAR_BRIDGE_S:
            off = self._lidar_offset[0]
            return (est[0], est[1], est[2] - off), off
        return est, 0.0

    def _pick_retries(self, before, after) -> None:
        """A failed attempt of the pick under way: say why (an event and a log line)."""
        if before is None or after is None or after.attempts <= before.attempts:
            return
        _log.info("uav %d: pick attempt %d failed: %s", self.uav, after.attempts, after.why,
                  extra={"uav": self.uav})
        self.emit("pick_attempt_failed", after.why, {"attempts": after.attempts, "why": after.why})

    def _press_started(self, before, after, pos, now: float) -> None:
        """A press begins: log where the drone believes the disc is (against the simulator's
        truth afterwards, how far off the belief was when the pad came down)."""
        if after is None or after.phase != "press" or (before is not None
                                                        and before.phase == "press"):
            return
        (x, y), v, sd = picking.aim(after, now, self.cfg.pick)
        _log.info("uav %d: press at %.2f m, %.3f m off (aim %.3f %.3f, drift %.3f %.3f m/s, "
                  "sd %.3f m)", self.uav, pos[2], math.hypot(pos[0] - x, pos[1] - y), x, y,
                  v[0], v[1], sd, extra={"uav": self.uav})

    def mine(self, e: float, n: float) -> bool:
        """Is the object at (e, n) this drone's to pick: its partition or shared lanes, or the
        one it is picking (lanes handed over meanwhile do not take it away), not one its FSM
        leaves alone (:func:`fleet.mission.fsm.leaves`), and no other drone picking it right now
        (:mod:`fleet.worker.fleetsense`)."""
        picking = self.state.mode == "picking" and self.state.pick is not None
        alt = self._alt_amsl_m if picking else None
        if picking and math.dist((e, n), self.state.pick.object_xy) <= self.cfg.skip_radius_m:
            if not self.taken.by_other(e, n, True, alt):
                return True
            self._pick_taken = True
            if self._yielded_at != self.state.since_s:  # once per pick: why it is lost
                self._yielded_at = self.state.since_s
                uav, why = self.taken.kept_by or (0, "")
                _log.info("uav %d: the disc at %.2f E %.2f N is uav %d's (%s): giving it up",
                          self.uav, e, n, uav, why, extra={"uav": self.uav})
            return False
        if fsm.leaves(self.state, (e, n), self.cfg):
            return False  # handed on or given up: the next disc in the frame is the object
        return (self._mine is None or self._mine(e, n)) and not self.taken.by_other(e, n, picking,
                                                                                    alt)

    def _fleet_done(self) -> bool:
        if self.tally.expected <= 0:
            return False  # the operator did not say how many: search everything
        before = self.tally.done
        self.tally.update(self.client.latest_view(), self.state.delivered)
        if self.tally.done and not before:
            self.emit("fleet_done", f"the fleet delivered {self.tally.total} of "
                                    f"{self.tally.expected} discs expected",
                      {"delivered": self.tally.total, "expected": self.tally.expected})
        return self.tally.done

    def _sight(self, now: float) -> perception.Sight:
        """The FSM's sighting from the vision thread's newest result (not waited for)."""
        look = self.vision.latest_nowait()
        if look is None or now - look.done_s > LOOK_FRESH_S:
            return perception.Sight(False)
        if look.zone_xy is not None:
            self.zone_sight = zone_sight.fold(self.zone_sight, look.zone_xy, self.cfg.drop_xy,
                                              look.capture_s)
        box = (None if self.zone_box is None
               else zone_sight.box(self.zone_sight, self.zone_box, now))
        sight = msgspec.structs.replace(perception.choose(look.fixes, box, mine=self.mine),
                                        capture_s=look.capture_s)
        if look.seq != self._look_seq:
            self._look_seq = look.seq
            self.stats["frames"] += 1
            self.stats["seen"] += sight.seen
            self.stats["ignored"] += sight.ignored
        return sight

    def _button(self, now: float) -> bool:
        try:
            return self.gripper.held()
        except GripperError as exc:
            if now - self._gripper_bad_s > 5.0:
                self._gripper_bad_s = now
                self.emit("warning", f"gripper: {exc}")
            return False

    def answer(self, cmd: m.Command, result: str, why: str, state: int) -> None:
        """Tell the daemon (which tells the operator) what this worker makes of ``cmd``."""
        if cmd.cmd_id:
            self.client.put_ack(m.WorkerAck(cmd_id=cmd.cmd_id, verb=cmd.verb, result=result,
                                            why=why, state=state))

    def _operator(self, daemon_alive: bool, tel) -> str | None:
        op = None
        while self.client.commands:
            cmd = self.client.commands.popleft()
            if not cmd.addressed_to(self.uav):
                continue
            result, why = operator.judge(cmd.verb, self.state, tel.mode == modes.OFFBOARD)
            self.answer(cmd, result, why, int(WIRE_STATE[self.state.mode]))
            if result != "accepted" or cmd.verb not in OPERATOR_VERBS:
                continue
            op = cmd.verb
            self.emit("operator", f"operator {cmd.verb}", {"verb": cmd.verb,
                                                           "operator": cmd.operator,
                                                           "cmd_id": cmd.cmd_id})
        if op == "resume" and tel.mode != modes.OFFBOARD and tel.armed and not tel.landed:
            self._restart_offboard(tel)
        if daemon_alive != self._daemon_was_alive:
            self._daemon_was_alive = daemon_alive
            self._daemon_lost_s = None if daemon_alive else time.monotonic()
            self.emit("warning" if not daemon_alive else "daemon_back",
                      "peer daemon lost: holding" if not daemon_alive else "peer daemon back")
        if not daemon_alive and not self._daemon_hold and op is None \
                and self.state.mode in fsm.AIRBORNE and self.state.mode != "drop":
            self._daemon_hold = True
            return "hold"
        if not daemon_alive and self._daemon_lost_s is not None and not self._gave_up \
                and time.monotonic() - self._daemon_lost_s >= DAEMON_GIVE_UP_S:
            self._gave_up = True
            self.emit("warning", f"peer daemon gone for {DAEMON_GIVE_UP_S:g} s: going home")
        if self._gave_up and op is None and self.state.mode not in ("go_home", "land", "done",
                                                                     "aborted"):
            return "go_home"  # until the FSM takes it (not while it still holds the lease)
        if daemon_alive and self._daemon_hold and op is None:
            self._daemon_hold = False
            return "resume" if self.state.mode == "hold" else None
        return op

    def _restart_offboard(self, tel) -> None:
        try:
            self.link.set_position_enu(*tel.position_enu_m)
            self.link.start_offboard()
        except Px4Error as exc:
            self.emit("warning", f"cannot restart OFFBOARD: {exc}")

    def _link_events(self) -> None:
        for ev in self.link.events_nowait():
            if ev.kind == "status_text" or ev.requested:
                continue
            self.emit("warning", f"PX4 {ev.kind}: {ev.old} -> {ev.new} ({ev.detail})",
                      {"kind": ev.kind, "old": str(ev.old), "new": str(ev.new)})

    def statistics(self) -> dict[str, Any]:
        zs = self.zone_sight
        out = {**self.stats, **self.execute.counts, "camera": self.camera.statistics(),
               "zone_sight": {"fixes": zs.fixes, "refused": zs.refused,
                              "offset_m": [round(v, 2) for v in zs.offset]},
               "vision": self.vision.statistics(), "link": self.link.statistics(),
               "taken_refused": self.taken.refused}
        if self.sharing is not None:
            out["sharing"] = self.sharing.statistics()
        return out
