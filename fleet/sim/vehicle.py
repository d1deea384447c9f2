"""One simulated PX4 multirotor: the MAVLink shell around the pure autopilot, physics, sensors
and gripper.  It owns one UDP socket, bound to 127.0.0.1:(base_in + instance) and sending to
127.0.0.1:(base_out + instance), the PX4 SITL onboard-link convention (14580+i / 14540+i),
with system id instance+1 and component 1.  It never blocks: the runner calls
``on_readable`` when its socket has data, ``step`` on every physics tick and ``send_due``
for the streams.  Inbound messages are dispatched through a table; a handler that fails is
logged once per message type and counted, never fatal.
"""

from __future__ import annotations

import math
import os
import random
import socket
import time
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mav

from fleet import log
from fleet.px4 import frames, modes
from fleet.sim import magnet, physics, streams
from fleet.sim.autopilot import ACCEPTED, DENIED, UNSUPPORTED, Autopilot, Setpoint
from fleet.sim.gripper_device import GripperDevice
from fleet.sim.params import Params
from fleet.sim.sensors import EstimatorSpec, Error3, GpsSpec, LidarSpec, lidar_range_m
from fleet.sim.world import World

_log = log.get("fleet.sim.vehicle")
PX4_IN_BASE = 14580
PX4_OUT_BASE = 14540
IGNORE_POS = 0b111
IGNORE_VEL = 0b111000
IGNORE_YAW = 1 << 10
IGNORE_YAW_RATE = 1 << 11


@dataclass
class VehicleConfig:
    instance: int = 0
    lat_deg: float = 47.397742  # PX4 SITL's default home (Zurich)
    lon_deg: float = 8.545594
    alt_m: float = 488.0
    base_port_in: int = PX4_IN_BASE
    base_port_out: int = PX4_OUT_BASE
    seed: int = 0
    gps_warmup_s: float = 1.0
    weather: physics.Weather = field(default_factory=physics.Weather)
    magnet: magnet.MagnetSpec = field(default_factory=magnet.MagnetSpec)
    gripper_pty_dir: str | None = None  # serve the gripper Arduino protocol on a pty here
    estimator: EstimatorSpec = field(default_factory=EstimatorSpec)  # the estimate's error


class SimVehicle:
    def __init__(self, cfg: VehicleConfig, now: float, world: World | None = None,
                 wall=time.time) -> None:
        self.cfg = cfg
        self.sysid = cfg.instance + 1
        self.lat0, self.lon0, self.alt0 = cfg.lat_deg, cfg.lon_deg, cfg.alt_m
        self.boot_s = now
        self.wall = wall
        self.world = world if world is not None else World()
        self.rng = random.Random(cfg.seed * 7919 + cfg.instance)
        self.params = Params.defaults(self.sysid)
        self.ap = Autopilot(self.params, now, cfg.gps_warmup_s)
        self.ap.home_amsl_m = cfg.alt_m
        self.s = physics.State()
        self.gps_spec, self.est_spec, self.lidar_spec = GpsSpec(), cfg.estimator, LidarSpec()
        es = self.est_spec
        self.est_wander = Error3.stationary(es.bias_sigma_h_m, es.bias_sigma_v_m, self.rng)
        self.est_bias = self.est_wander  # the wander as the estimate carries it (low-passed)
        self.est_noise = Error3()
        self.est_err = self.est_bias  # estimate - truth: what LOCAL/GLOBAL_POSITION report
        self.gps_err = Error3()
        self.gps_fix_lla = (self.lat0, self.lon0, self.alt0)
        self.lidar_m = 0.1
        self._next_gps = now
        self._next_lidar = now
        self.magnet = magnet.Magnet(self.world, self.sysid,
                                    lambda: (self.s.e_m, self.s.n_m, self.s.u_m), cfg.magnet,
                                    cfg.seed * 7919 + cfg.instance + 1)
        self.gripper: GripperDevice | None = None
        self.gripper_path: str | None = None
        self._slave_fd: int | None = None
        self._acc = (0.0, 0.0)
        self.schedule = streams.Schedule(now)
        self.counts = {"rx": 0, "tx": 0, "unknown": 0, "bad": 0, "send_errors": 0}
        self._once = log.OnceLogger(_log)
        self.mav = mav.MAVLink(None, srcSystem=self.sysid, srcComponent=1)
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # base_port_in 0 binds any free port (for tests that drive the vehicle directly)
        self.sock.bind(("127.0.0.1", cfg.base_port_in + cfg.instance if cfg.base_port_in else 0))
        self.sock.setblocking(False)
        self.dest = ("127.0.0.1", cfg.base_port_out + cfg.instance)
        if cfg.gripper_pty_dir:
            self._open_gripper_pty(cfg.gripper_pty_dir)

    def place_in_world(self, home_e_m: float, home_n_m: float) -> None:
        """This vehicle's home is at (``home_e_m``, ``home_n_m``) in the world's ENU frame: its
        physics runs in metres from its home, the magnet acts on discs in the world frame."""
        self.magnet.pose_enu = lambda: (home_e_m + self.s.e_m, home_n_m + self.s.n_m, self.s.u_m)

    def world_pose(self) -> tuple[float, float, float]:
        """Where the pad is in the world frame (ENU metres)."""
        return self.magnet.pose_enu()

    def world_truth(self) -> tuple:
        """For the world channel: true pad position, roll, pitch (NED), ENU yaw, and the
        estimate's error (e, n, u)."""
        roll, pitch = self.tilt()
        err = self.est_err
        return (*self.magnet.pose_enu(), roll, pitch, self.s.yaw_rad, (err.e, err.n, err.u))

    def _open_gripper_pty(self, directory: str) -> None:
        """The simulated gripper Arduino on a pty; DIR/gripper-<instance> links to it."""
        self.gripper, self._slave_fd = GripperDevice.on_new_pty(self.magnet)
        os.makedirs(directory, exist_ok=True)
        self.gripper_path = os.path.join(directory, f"gripper-{self.cfg.instance}")
        if os.path.lexists(self.gripper_path):
            os.unlink(self.gripper_path)
        os.symlink(os.ttyname(self._slave_fd), self.gripper_path)

    def close(self) -> None:
        self.sock.close()
        if self.gripper is not None:
            os.close(self.gripper.fd)
            os.close(self._slave_fd)
            if self.gripper_path and os.path.islink(self.gripper_path):
                os.unlink(self.gripper_path)

    def fileno(self) -> int:
        return self.sock.fileno()

    def statistics(self) -> dict[str, int]:
        """Datagrams' messages received, sent, of unknown type, bad; failed sends."""
        return dict(self.counts)

    # ------------------------------------------------------------------ outbound
    def send(self, msg) -> None:
        try:
            self.sock.sendto(msg.pack(self.mav), self.dest)
            self.counts["tx"] += 1
        except OSError as exc:  # nobody listening yet, or a full buffer: UDP drops
            self.counts["send_errors"] += 1
            self._once.warn_once(("send", type(exc).__name__), "uav %d: send failed: %s",
                                 self.sysid, exc, uav=self.sysid)

    def send_due(self, now: float) -> None:
        for name in self.schedule.take_due(now):
            if name == "HOME_POSITION" and not self.ap.gps_fix(now):
                continue  # PX4 has no home before its first fix
            self.send(streams.BUILDERS[name](self, now))
        for severity, text in self.ap.texts:
            self.send(mav.MAVLink_statustext_message(severity, text[:50].encode()))
        self.ap.texts.clear()

    # ------------------------------------------------------------------ inbound
    def on_readable(self, now: float) -> None:
        for _ in range(256):  # bounded: the runner comes back soon
            try:
                data, _addr = self.sock.recvfrom(2048)
            except BlockingIOError:
                return
            except OSError as exc:
                self._once.warn_once(("recv", type(exc).__name__), "uav %d: recv failed: %s",
                                     self.sysid, exc, uav=self.sysid)
                return
            try:
                msgs = self.parser.parse_buffer(data) or []
            except mav.MAVError:
                self.counts["bad"] += 1
                continue
            for msg in msgs:
                self.handle(msg, now)

    def handle(self, msg, now: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counts["bad"] += 1
            return
        self.counts["rx"] += 1
        handler = _HANDLERS.get(kind)
        if handler is None:
            self.counts["unknown"] += 1
            return
        try:
            handler(self, msg, now)
        except Exception as exc:  # a bad packet is logged and dropped, never fatal
            self.counts["bad"] += 1
            self._once.warn_once(("handler", kind), "uav %d: %s handler failed: %r",
                                 self.sysid, kind, exc, uav=self.sysid)

    def _for_me(self, msg) -> bool:
        return msg.target_system in (0, self.sysid) and msg.target_component in (0, 1)

    def _on_command(self, msg, now: float) -> None:
        if not self._for_me(msg):
            return
        p = (msg.param1, msg.param2, msg.param3, msg.param4)
        if msg.get_type() == "COMMAND_INT":  # x, y are degE7 in global frames; z is metres
            p += (msg.x / 1e7, msg.y / 1e7, msg.z)
        else:
            p += (msg.param5, msg.param6, msg.param7)
        local = _LOCAL_COMMANDS.get(msg.command)
        result = local(self, p, now) if local else self.ap.command(msg.command, p, now)
        self.send(mav.MAVLink_command_ack_message(msg.command, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_set_mode(self, msg, now: float) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        result = self.ap.set_mode(modes.decode(msg.custom_mode), now)
        self.send(mav.MAVLink_command_ack_message(mav.MAV_CMD_DO_SET_MODE, result, 0, 0,
                                                  msg.get_srcSystem(), msg.get_srcComponent()))

    def _on_setpoint(self, msg, now: float) -> None:
        if not self._for_me(msg) or msg.coordinate_frame != mav.MAV_FRAME_LOCAL_NED:
            return
        m = msg.type_mask
        pos = None if m & IGNORE_POS == IGNORE_POS else frames.ned_to_enu(msg.x, msg.y, msg.z)
        vel = (0.0, 0.0, 0.0) if m & IGNORE_VEL == IGNORE_VEL else \
            frames.ned_to_enu(msg.vx, msg.vy, msg.vz)
        sp = Setpoint(*(pos if pos else (None, None, None)), *vel,
                      None if m & IGNORE_YAW else frames.yaw_ned_to_enu(msg.yaw),
                      0.0 if m & IGNORE_YAW_RATE else -msg.yaw_rate)
        self.ap.setpoint(sp, now)

    def _on_param(self, msg, now: float) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        for out in self.params.handle(msg):
            self.send(out)

    def _on_mission_list(self, msg, now: float) -> None:
        """No mission on board: PX4 answers a mission download with a count of 0."""
        if self._for_me(msg):
            self.send(mav.MAVLink_mission_count_message(
                msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type))

    def _on_timesync(self, msg, now: float) -> None:
        if msg.tc1 == 0:  # a request: answer with our time, echoing theirs
            self.send(mav.MAVLink_timesync_message(int((now - self.boot_s) * 1e9), msg.ts1))

    # ------------------------------------------------------------------ local commands
    def _cmd_message_interval(self, p, now):
        name = streams.BY_ID.get(int(p[0]))
        return ACCEPTED if name and self.schedule.set_interval(name, p[1], now) else UNSUPPORTED

    def _cmd_request_message(self, p, now):
        name = streams.BY_ID.get(int(p[0]))
        if name is None or (name == "HOME_POSITION" and not self.ap.gps_fix(now)):
            return DENIED if name else UNSUPPORTED
        self.send(streams.BUILDERS[name](self, now))
        return ACCEPTED

    def _cmd_capabilities(self, p, now):
        self.send(streams.autopilot_version(self, now))
        return ACCEPTED

    def _cmd_home(self, p, now):
        return self._cmd_request_message((mav.MAVLINK_MSG_ID_HOME_POSITION,), now)

    def _cmd_reposition(self, p, now):
        s = self.s
        lat, lon, alt = p[4], p[5], p[6]
        here = frames.enu_to_geodetic(s.e_m, s.n_m, s.u_m, self.lat0, self.lon0, self.alt0)
        target = frames.geodetic_to_enu(lat if math.isfinite(lat) else here[0],
                                        lon if math.isfinite(lon) else here[1],
                                        alt if math.isfinite(alt) else here[2],
                                        self.lat0, self.lon0, self.alt0)
        return self.ap.reposition(*target, now)

    def _cmd_gripper(self, p, now):
        if int(p[1]) == mav.GRIPPER_ACTION_GRAB:
            self.magnet.grab()
        else:
            self.magnet.release()
        return ACCEPTED

    # ------------------------------------------------------------------ physics tick
    def step(self, now: float, dt: float) -> None:
        # PX4 flies its estimate to the set-point: the autopilot sees the estimated position,
        # and its position targets are moved back into the true frame for the physics
        err = self.est_err
        old = self.s
        est = replace(old, e_m=old.e_m + err.e, n_m=old.n_m + err.n, u_m=old.u_m + err.u)
        inputs = self.ap.tick(now, est)
        inputs = replace(inputs, **{k: getattr(inputs, k) - d for k, d in
                                    (("e_m", err.e), ("n_m", err.n), ("u_m", err.u))
                                    if getattr(inputs, k) is not None})
        self.s = physics.step(old, inputs, dt, self.rng, weather=self.cfg.weather)
        self._acc = ((self.s.ve_m_s - old.ve_m_s) / dt, (self.s.vn_m_s - old.vn_m_s) / dt)
        es = self.est_spec
        self.est_wander = self.est_wander.step(dt, es.bias_tau_s, es.bias_sigma_h_m,
                                               es.bias_sigma_v_m, self.rng)
        self.est_bias = self.est_bias.toward(self.est_wander, min(1.0, dt / es.bias_smooth_s))
        self.est_noise = self.est_noise.step(dt, es.noise_tau_s, es.noise_sigma_m,
                                             es.noise_sigma_m, self.rng)
        self.est_err = self.est_bias.plus(self.est_noise)
        if now >= self._next_gps:
            self._next_gps = now + 1.0 / self.gps_spec.rate_hz
            g = self.gps_err = self.gps_err.step(1.0 / self.gps_spec.rate_hz,
                                                 self.gps_spec.tau_s, self.gps_spec.sigma_h_m,
                                                 self.gps_spec.sigma_v_m, self.rng)
            self.gps_fix_lla = frames.enu_to_geodetic(self.s.e_m + g.e, self.s.n_m + g.n,
                                                      self.s.u_m + g.u, self.lat0, self.lon0,
                                                      self.alt0)
        if now >= self._next_lidar:
            self._next_lidar = now + 1.0 / self.lidar_spec.rate_hz
            self.lidar_m = lidar_range_m(self.s, self.rng, self.lidar_spec)
        if self.gripper is not None:
            self.gripper.tick(now)  # applies the magnet physics and streams the button
        else:
            self.magnet.update()

    def tilt(self) -> tuple[float, float]:
        """Roll and pitch (NED, radians) a multirotor needs for its present acceleration."""
        ae, an = self._acc
        yaw = frames.yaw_enu_to_ned(self.s.yaw_rad)
        fwd = an * math.cos(yaw) + ae * math.sin(yaw)
        right = -an * math.sin(yaw) + ae * math.cos(yaw)
        return math.atan2(right, physics.G_M_S2), -math.atan2(fwd, physics.G_M_S2)


_HANDLERS = {
    "COMMAND_LONG": SimVehicle._on_command,
    "COMMAND_INT": SimVehicle._on_command,
    "SET_MODE": SimVehicle._on_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": SimVehicle._on_setpoint,
    "PARAM_REQUEST_LIST": SimVehicle._on_param,
    "PARAM_REQUEST_READ": SimVehicle._on_param,
    "PARAM_SET": SimVehicle._on_param,
    "MISSION_REQUEST_LIST": SimVehicle._on_mission_list,
    "TIMESYNC": SimVehicle._on_timesync,
    "HEARTBEAT": lambda self, msg, now: None,
}
_LOCAL_COMMANDS = {
    mav.MAV_CMD_SET_MESSAGE_INTERVAL: SimVehicle._cmd_message_interval,
    mav.MAV_CMD_REQUEST_MESSAGE: SimVehicle._cmd_request_message,
    mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: SimVehicle._cmd_capabilities,
    mav.MAV_CMD_GET_HOME_POSITION: SimVehicle._cmd_home,
    mav.MAV_CMD_DO_GRIPPER: SimVehicle._cmd_gripper,
    mav.MAV_CMD_DO_REPOSITION: SimVehicle._cmd_reposition,
}
