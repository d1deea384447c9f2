"""The MAVLink 2 link from a companion computer to PX4 (a Pixhawk, PX4 SITL or `fleet sim`).

``Px4Link`` binds 127.0.0.1:(14540 + instance) as PX4 SITL's onboard link expects and answers
the address the autopilot sends from; ``Px4Link.over_serial`` talks to a Pixhawk's TELEM port.  Two threads: the reader decodes and dispatches every
inbound message (telemetry tracker, command acks) and never blocks on anything else; the
ticker sends the companion heartbeat at 1 Hz and, while a setpoint stream is wanted, the
latest setpoint at 20 Hz.  Blocking calls are the commands (``arm``, ``takeoff``,
``start_offboard``, ``hold``, ``land``, ``return_home``) and ``wait_*``; ``set_*`` only store
the next setpoint.  Events (modes and disarms we did not ask for, heartbeat loss) queue up
for ``events_nowait``/``wait_event``; a dead thread's error is raised by the next call.
ENU in, ENU out: NED never leaves this package.
"""

from __future__ import annotations

import collections
import threading
import time

from pymavlink.dialects.v20 import common as mav

from fleet import log
from fleet.px4 import modes, packets
from fleet.px4.commands import CommandTable, wait_until
from fleet.px4.errors import NotConnected, Px4Error, StateError
from fleet.px4.telemetry import Event, Telemetry, Tracker
from fleet.px4.transport import SerialTransport, UdpTransport

_log = log.get("fleet.px4")
SETPOINT_HZ = 20.0


class Px4Link:
    def __init__(self, instance: int = 0, base_port: int = 14540, host: str = "127.0.0.1",
                 sysid: int | None = None, ack_timeout_s: float = 0.5, attempts: int = 3,
                 max_events: int = 1000, transport=None) -> None:
        self.target_system = instance + 1
        self._transport = transport or UdpTransport(host, base_port + instance)
        self._mav = mav.MAVLink(None, srcSystem=sysid or self.target_system,
                                srcComponent=packets.COMPANION_COMPID)
        self._parser = mav.MAVLink(None)
        self._parser.robust_parsing = True
        self._lock = threading.Lock()
        self._tracker = Tracker(self.target_system)
        self._cmds = CommandTable()
        self._ack_timeout_s, self._attempts = ack_timeout_s, attempts
        self._events: collections.deque[Event] = collections.deque(maxlen=max_events)
        self._event_cv = threading.Condition(self._lock)
        self._setpoint = None  # a callable: time_boot_ms -> message
        self._streaming = False
        self._streamed = 0
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self.stats = {"rx": 0, "bad": 0, "events_dropped": 0, "setpoints_sent": 0}
        self._threads = [threading.Thread(target=self._guard, args=(f,), name=n, daemon=True)
                         for f, n in ((self._read_loop, "px4-reader"),
                                      (self._tick_loop, "px4-ticker"))]
        for t in self._threads:
            t.start()

    @classmethod
    def over_serial(cls, device: str, baudrate: int = 921600, target_system: int = 1,
                    **kw) -> "Px4Link":
        """A link over a serial port (companion computer wired to the Pixhawk's TELEM2)."""
        return cls(target_system - 1, transport=SerialTransport(device, baudrate), **kw)

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._transport.close()

    def __enter__(self) -> "Px4Link":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _guard(self, loop) -> None:
        try:
            loop()
        except BaseException as exc:  # a dead thread must reach the caller
            self._failure = exc
            _log.exception("PX4 link thread died")
            self._stop.set()

    def check(self) -> None:
        """Raise :class:`Px4Error` if a link thread has died (for an owner loop's every tick)."""
        self._check()

    def _check(self) -> None:
        if self._failure is not None:
            raise Px4Error(f"PX4 link thread died: {self._failure!r}") from self._failure

    # ------------------------------------------------------------------ threads
    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                got = self._transport.recv()
            except OSError:
                if self._stop.is_set():
                    return
                raise
            if got is None:
                continue
            data, addr = got
            try:
                msgs = self._parser.parse_buffer(data) or []
            except mav.MAVError:
                self.stats["bad"] += 1
                continue
            now = time.monotonic()
            for msg in msgs:
                if msg.get_type() == "BAD_DATA" or msg.get_srcSystem() != self.target_system:
                    continue
                self.stats["rx"] += 1
                if msg.get_type() == "HEARTBEAT" and msg.autopilot != mav.MAV_AUTOPILOT_INVALID:
                    self._transport.learn(addr)
                if msg.get_type() == "COMMAND_ACK":
                    self._cmds.on_ack(msg)
                with self._lock:
                    events = self._tracker.update(msg, now)
                    self._emit(events)

    def _tick_loop(self) -> None:
        period = 1.0 / SETPOINT_HZ
        next_t = time.monotonic()
        beat = 0
        while not self._stop.is_set():
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.monotonic()
            if not self._transport.ready:
                continue
            if beat % int(SETPOINT_HZ) == 0:
                self._send(packets.heartbeat_companion())
            beat += 1
            with self._lock:
                make = self._setpoint if self._streaming else None
                self._emit(self._tracker.check(time.monotonic()))
            if make is not None:
                self._send(make(self._boot_ms()))
                self._streamed += 1
                self.stats["setpoints_sent"] += 1

    def _emit(self, events: list[Event]) -> None:  # caller holds the lock
        for ev in events:
            if ev.kind != "status_text" and not ev.requested:
                _log.warning("uav %d: %s %s -> %s (%s)", self.target_system, ev.kind, ev.old,
                             ev.new, ev.detail or "not requested",
                             extra={"uav": self.target_system})
            if len(self._events) == self._events.maxlen:
                self.stats["events_dropped"] += 1
            self._events.append(ev)
        if events:
            self._event_cv.notify_all()

    def _send(self, msg) -> None:
        if not self._transport.ready:
            raise NotConnected(f"uav {self.target_system}: no autopilot heartbeat yet")
        self._transport.send(msg.pack(self._mav))

    def _boot_ms(self) -> int:
        return int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF

    # ------------------------------------------------------------------ telemetry and events
    def telemetry(self) -> Telemetry:
        """A copy of the latest values (with their stamps)."""
        with self._lock:
            t = self._tracker.tel
            return Telemetry(**{**t.__dict__, "stamps": dict(t.stamps)})

    def events_nowait(self) -> list[Event]:
        with self._lock:
            out = list(self._events)
            self._events.clear()
            return out

    def wait_event(self, kind: str, timeout_s: float, requested: bool | None = None) -> Event:
        """Block until an event of ``kind`` is queued and take it (the others stay queued)."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                for ev in self._events:
                    if ev.kind == kind and (requested is None or ev.requested == requested):
                        self._events.remove(ev)
                        return ev
                left = deadline - time.monotonic()
                if left <= 0:
                    raise Px4Error(f"no {kind} event within {timeout_s:g} s")
                self._event_cv.wait(left)

    def wait_heartbeat(self, timeout_s: float = 10.0) -> None:
        if not wait_until(lambda: "HEARTBEAT" in self._tracker.tel.stamps or self._failure,
                          timeout_s):
            raise NotConnected(f"uav {self.target_system}: no autopilot heartbeat on "
                               f"{self._transport.where} within {timeout_s:g} s")
        self._check()

    def wait_ready(self, timeout_s: float = 20.0) -> Telemetry:
        """Block until the autopilot is there with a 3D fix and a home position (asking for
        HOME_POSITION once if it has not come by itself); returns the telemetry."""
        deadline = time.monotonic() + timeout_s
        self.wait_heartbeat(timeout_s)
        if self.telemetry().home is None:
            try:
                self.command(mav.MAV_CMD_REQUEST_MESSAGE,
                             (float(mav.MAVLINK_MSG_ID_HOME_POSITION),), "asking for home")
            except Px4Error as exc:  # no fix yet: PX4 denies it; the stream brings it later
                _log.info("uav %d: %s", self.target_system, exc,
                          extra={"uav": self.target_system})
        left = max(0.1, deadline - time.monotonic())
        return self.wait_until(lambda t: t.home is not None and t.gps is not None
                               and t.gps[0] >= mav.GPS_FIX_TYPE_3D_FIX, left,
                               "a 3D GPS fix and a home position")

    def wait_until(self, cond, timeout_s: float, what: str):
        """Poll ``cond(telemetry)`` until truthy; raise naming ``what`` at the deadline."""
        value = wait_until(lambda: self._failure or cond(self.telemetry()), timeout_s)
        self._check()
        if not value:
            raise Px4Error(f"uav {self.target_system}: timed out after {timeout_s:g} s "
                           f"waiting for {what}")
        return value

    # ------------------------------------------------------------------ commands
    def command(self, command: int, params: tuple[float, ...], doing: str) -> None:
        self._check()
        self._cmds.run(self._send, self.target_system, command, params, doing,
                       self._ack_timeout_s, self._attempts)

    def set_message_rate(self, msg_id: int, rate_hz: float) -> None:
        self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                     packets.message_interval_params(msg_id, rate_hz), "setting a stream rate")

    def arm(self) -> None:
        with self._lock:
            self._tracker.expect_armed(True)
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, packets.arm_params(True), "arming")

    def disarm(self, force: bool = False) -> None:
        with self._lock:
            self._tracker.expect_armed(False)
        self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, packets.arm_params(False, force),
                     "disarming")

    def _mode(self, name: str, doing: str) -> None:
        with self._lock:
            self._tracker.expect_mode(name)
        self.command(mav.MAV_CMD_DO_SET_MODE, packets.set_mode_params(name), doing)

    def takeoff(self, alt_m: float) -> None:
        """Climb to ``alt_m`` above home (PX4 takes the AMSL altitude in param7)."""
        home = self.telemetry().home
        if home is None:
            raise StateError(f"uav {self.target_system}: no home position yet (while taking off)")
        with self._lock:
            self._tracker.expect_mode(modes.TAKEOFF)
        self.command(mav.MAV_CMD_NAV_TAKEOFF, packets.takeoff_params(home[2] + alt_m),
                     "taking off")

    def set_position_enu(self, e_m: float, n_m: float, u_m: float,
                         yaw_rad: float | None = None,
                         vel_enu_m_s: tuple[float, float, float] | None = None) -> None:
        """The next position setpoint (ENU, metres from home; with the target's velocity to feed
        forward, m/s); never blocks."""
        ts = self.target_system
        with self._lock:
            self._setpoint = lambda ms: packets.position_target_enu(ts, ms, e_m, n_m, u_m, yaw_rad,
                                                                    vel_enu_m_s)

    def set_velocity_enu(self, ve_m_s: float, vn_m_s: float, vu_m_s: float,
                         yaw_rate_rad_s: float | None = None) -> None:
        ts = self.target_system
        with self._lock:
            self._setpoint = lambda ms: packets.velocity_target_enu(ts, ms, ve_m_s, vn_m_s,
                                                                    vu_m_s, yaw_rate_rad_s)

    def start_stream(self) -> None:
        with self._lock:
            if self._setpoint is None:
                raise StateError(f"uav {self.target_system}: set a setpoint before streaming")
            if not self._streaming:
                self._streaming, self._streamed = True, 0

    def stop_stream(self) -> None:
        with self._lock:
            self._streaming = False

    def start_offboard(self, warmup_s: float = 0.5) -> None:
        """Stream the latest setpoint for ``warmup_s`` (PX4 needs > 2 Hz first), then switch."""
        self.start_stream()
        need = max(2, int(warmup_s * SETPOINT_HZ))
        if not wait_until(lambda: self._streamed >= need or self._failure, warmup_s + 2.0):
            raise Px4Error(f"uav {self.target_system}: setpoint stream did not start")
        self._check()
        self._mode(modes.OFFBOARD, "starting offboard")

    def start_offboard_unprimed(self) -> None:
        """Ask for OFFBOARD without streaming first: PX4 must refuse (used by tests and checks)."""
        self._mode(modes.OFFBOARD, "starting offboard")

    def hold(self) -> None:
        self._mode(modes.HOLD, "holding")
        self.stop_stream()

    def land(self) -> None:
        self._mode(modes.LAND, "landing")
        self.stop_stream()

    def return_home(self) -> None:
        self._mode(modes.RETURN, "returning home")
        self.stop_stream()

    def statistics(self) -> dict[str, int]:
        return {**self.stats, **self._cmds.stats, "unknown": self._tracker.unknown}
