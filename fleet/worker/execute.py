"""The worker's hands: the mission FSM's commands turned into PX4 set-points, gripper commands,
lease requests to the peer daemon and events.

Set-points: only the last ``GotoEnu``/``VelocityEnu`` of a step counts; a far target becomes a
carrot (:func:`fleet.worker.frames.carrot`) so the drone flies at the FSM's speed, trimmed
against the wind (:mod:`fleet.worker.trim`); the field frame is converted to the vehicle's
local frame here (heights by ``z_offset_m``: the FSM flies the range sensor's height, PX4 its
own estimate's).  ``Land`` is sent to PX4 once (again after 2 s if
PX4 is not landing).  A refused or silent command, a gripper error: a warning event, never an
exception.  Lease renewals are the daemon's job; a ``RenewLease`` re-asks, which the daemon
ignores while it wants or holds the lease.
"""

from __future__ import annotations

from typing import Any, Callable

from fleet import log
from fleet.gripper import GripperError
from fleet.mission import commands as c
from fleet.px4 import Px4Error, modes
from fleet.worker.frames import HomeFrame, carrot
from fleet.worker.trim import WindTrim

_log = log.get("fleet.worker")
LAND_RETRY_S = 2.0


class Executor:
    def __init__(self, uav: int, link, gripper, client, frame: HomeFrame, zone: str,
                 emit: Callable[..., None]) -> None:
        self.uav, self.link, self.gripper, self.client = uav, link, gripper, client
        self.frame, self.zone, self.emit = frame, zone, emit
        self._land_sent_s = -1e9
        self.z_offset_m = 0.0  # PX4's height minus the FSM's (range sensor) height, per tick
        self.trim = WindTrim()
        self._moved_s: float | None = None
        self.counts = {"setpoints": 0, "grip": 0, "release": 0, "lease_requests": 0,
                       "lease_releases": 0, "failures": 0}

    def run(self, cmds: list[Any], pos: tuple[float, float, float], mode: str, now: float,
            vel: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        motion = None
        for cmd in cmds:
            if isinstance(cmd, (c.GotoEnu, c.VelocityEnu)):
                motion = cmd
            elif isinstance(cmd, c.Land):
                self._land(mode, now)
            elif isinstance(cmd, c.Grip):
                self._gripper("grab", self.gripper.grab)
            elif isinstance(cmd, c.Release):
                self._gripper("release", self.gripper.release)
            elif isinstance(cmd, (c.RequestLease, c.RenewLease)):
                self.counts["lease_requests"] += 1
                self.client.request_lease(self.zone)
            elif isinstance(cmd, c.ReleaseLease):
                self.counts["lease_releases"] += 1
                self.client.release_lease(self.zone)
            else:
                self._event(cmd)
        if motion is not None:
            self._move(motion, pos, vel, now)

    def _move(self, cmd, pos, vel, now: float) -> None:
        self.counts["setpoints"] += 1
        dt = 0.0 if self._moved_s is None else now - self._moved_s
        self._moved_s = now
        if isinstance(cmd, c.VelocityEnu):
            self.link.set_velocity_enu(cmd.vx_m_s, cmd.vy_m_s, cmd.vz_m_s)
            return
        sp = carrot(pos, (cmd.x_m, cmd.y_m, cmd.z_m), cmd.speed_m_s)
        airborne = pos[2] > 0.2
        oe, on = self.trim.update((cmd.x_m, cmd.y_m), pos[:2], vel[:2], dt if airborne else 0.0)
        e, n, u = self.frame.to_local((sp[0] + oe, sp[1] + on, sp[2]))
        if cmd.vx_m_s or cmd.vy_m_s:  # the target moves (a disc's apparent drift): feed it forward
            self.link.set_position_enu(e, n, u + self.z_offset_m,
                                       vel_enu_m_s=(cmd.vx_m_s, cmd.vy_m_s, 0.0))
        else:
            self.link.set_position_enu(e, n, u + self.z_offset_m)

    def _land(self, mode: str, now: float) -> None:
        if mode == modes.LAND or now - self._land_sent_s < LAND_RETRY_S:
            return
        self._land_sent_s = now
        try:
            self.link.land()
        except Px4Error as exc:
            self.counts["failures"] += 1
            self.emit("warning", f"land refused: {exc}")

    def _gripper(self, what: str, fn) -> None:
        self.counts["grip" if what == "grab" else "release"] += 1
        try:
            fn()
        except GripperError as exc:
            self.counts["failures"] += 1
            self.emit("warning", f"gripper {what} failed: {exc}")

    def _event(self, cmd) -> None:
        if isinstance(cmd, c.StateChanged):
            _log.info("uav %d: %s -> %s (%s)", self.uav, cmd.old, cmd.new, cmd.reason,
                      extra={"uav": self.uav})
            self.emit("state", f"{cmd.old} -> {cmd.new}: {cmd.reason}",
                      {"old": cmd.old, "new": cmd.new, "reason": cmd.reason})
        elif isinstance(cmd, c.Sighting):
            _log.info("uav %d: object seen at %.2f E %.2f N", self.uav, cmd.x_m, cmd.y_m,
                      extra={"uav": self.uav})
            self.emit("detection", f"object at {cmd.x_m:.2f} E {cmd.y_m:.2f} N",
                      {"e_m": round(cmd.x_m, 3), "n_m": round(cmd.y_m, 3)})
        elif isinstance(cmd, c.Picked):
            _log.info("uav %d: picked the object at %.2f E %.2f N", self.uav, cmd.x_m, cmd.y_m,
                      extra={"uav": self.uav})
            self.emit("picked", f"object at {cmd.x_m:.2f} E {cmd.y_m:.2f} N",
                      {"e_m": round(cmd.x_m, 3), "n_m": round(cmd.y_m, 3),
                       "attempts": cmd.attempts})
        elif isinstance(cmd, c.Delivered):
            _log.info("uav %d: delivered", self.uav, extra={"uav": self.uav})
            self.emit("delivered", "object released in the drop zone")
        elif isinstance(cmd, c.HandOver):
            self.emit("hand_over", f"object at {cmd.x_m:.2f} E {cmd.y_m:.2f} N")
        elif isinstance(cmd, c.LaneDone):
            _log.debug("uav %d: lane %d done", self.uav, cmd.lane_id, extra={"uav": self.uav})
