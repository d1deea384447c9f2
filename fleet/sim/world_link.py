"""The simulated world's loopback channel: what the simulator knows that a camera needs.

The simulator's camera renderers (``fleet sim camera``, :mod:`fleet.sim.camera_server`) draw the
discs and drop zones of the simulator's :class:`~fleet.sim.world.World` (a disc rides on the
drone that holds it and falls where it is released) from each vehicle's true pose.  The
simulator process serves that state on one UDP socket on 127.0.0.1 (``--world-port``, default
14600) to its own side only: the renderers and the mission launcher's bookkeeping.  A worker
never opens it (it gets pixels from a camera backend; ``tests/system/test_camera_sim.py``
watches a real worker process to show it), and a real drone has no such channel.

Protocol (msgpack, one msgspec encoder/decoder each way, one datagram per message):

* client -> server: ``WorldQuery(seq)``, any time, from any socket;
* server -> that address: ``WorldSnapshot(seq, stamp_s, discs, zones, vehicles, ...)``: every disc
  (position, colour, holder, delivered), the drop zones, each vehicle's true position and
  attitude in the world frame and its estimate's error, and the simulator's bookkeeping for reports: who picked and delivered what and
  the true intervals each vehicle spent over a drop zone (``zone_intervals``, ``[uav, enter_s,
  exit_s]`` on the simulator's wall clock; an open interval has ``exit_s`` None).

The frame is the world's ENU frame: the field's, origin at the mean of its corners.
:class:`WorldServer` is stepped by the simulator's runner like a vehicle (it has ``sock``,
``on_readable``, ``step`` and ``send_due``), so one thread owns the world.  :class:`WorldClient`
never blocks: ``query_nowait`` sends, ``latest_nowait`` drains the replies and keeps the newest.
"""

from __future__ import annotations

import socket
import time

import msgspec

from fleet import log
from fleet.sim.world import Clutter, Disc, DropZone, World

_log = log.get("fleet.sim.world")
DEFAULT_PORT = 14600


class WorldQuery(msgspec.Struct, frozen=True, tag="world_query"):
    seq: int = 0


class DiscState(msgspec.Struct, frozen=True):
    id: int
    color: str
    e_m: float
    n_m: float
    u_m: float
    radius_m: float
    held_by: int | None = None
    delivered: bool = False


class ZoneState(msgspec.Struct, frozen=True):
    name: str
    e_m: float
    n_m: float
    width_m: float
    length_m: float


class ClutterState(msgspec.Struct, frozen=True):
    kind: str
    color: str
    e_m: float
    n_m: float
    length_m: float
    width_m: float
    yaw_rad: float


class VehicleTruth(msgspec.Struct, frozen=True):
    """Where a vehicle's pad truly is, its attitude (roll and pitch as PX4 reports them, NED;
    ENU yaw), and the error of the position estimate it reports over MAVLink."""

    uav: int
    e_m: float
    n_m: float
    u_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    est_err_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # estimate - truth, ENU


class WorldSnapshot(msgspec.Struct, frozen=True, tag="world_snapshot"):
    seq: int
    stamp_s: float
    discs: list[DiscState]
    zones: list[ZoneState]
    vehicles: list[VehicleTruth] = []
    picks: dict[int, int] = {}  # uav -> discs it picked up (true magnet contacts that held)
    delivered_by: dict[int, int] = {}  # disc id -> uav that released it inside a zone
    zone_intervals: list[tuple[int, float, float | None]] = []
    clutter: list[ClutterState] = []  # the field's distractors (static)
    mono_s: float = 0.0  # the simulator's time.monotonic() when the snapshot was taken

    def world(self) -> World:
        """A :class:`World` to render (discs on a drone are not drawn by the camera)."""
        return World([Disc(d.id, d.color, d.e_m, d.n_m, d.u_m, d.radius_m, d.held_by, d.delivered)
                      for d in self.discs],
                      [DropZone(z.name, z.e_m, z.n_m, z.width_m, z.length_m) for z in self.zones],
                     [Clutter(c.kind, c.color, c.e_m, c.n_m, c.length_m, c.width_m, c.yaw_rad)
                      for c in self.clutter])


_enc = msgspec.msgpack.Encoder()
_dec_query = msgspec.msgpack.Decoder(WorldQuery)
_dec_snap = msgspec.msgpack.Decoder(WorldSnapshot)


class WorldServer:
    """Serves ``world`` to :class:`WorldClient` s and keeps the report's bookkeeping.

    ``vehicles`` maps uav -> a callable giving that vehicle's true (e, n, u) in the world frame,
    or (e, n, u, roll, pitch, yaw, (est_err_e, est_err_n, est_err_u)).
    """

    gripper = None  # the runner looks for a vehicle's gripper device

    def __init__(self, world: World, vehicles: dict, port: int = DEFAULT_PORT,
                 host: str = "127.0.0.1", wall=time.time, mono=time.monotonic) -> None:
        self.world, self.vehicles, self.wall, self.mono = world, vehicles, wall, mono
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.picks: dict[int, int] = {}
        self.delivered_by: dict[int, int] = {}
        self.intervals: list[list] = []  # [uav, enter_s, exit_s | None]
        self._inside: dict[int, list] = {}
        self._holder: dict[int, int | None] = {d.id: d.held_by for d in world.discs}
        self.stats = {"queries": 0, "bad": 0, "send_errors": 0}

    def on_readable(self, now: float) -> None:
        for _ in range(64):
            try:
                data, addr = self.sock.recvfrom(512)
            except BlockingIOError:
                return
            try:
                q = _dec_query.decode(data)
            except msgspec.DecodeError:
                self.stats["bad"] += 1
                continue
            self.stats["queries"] += 1
            try:
                self.sock.sendto(_enc.encode(self.snapshot(q.seq)), addr)
            except OSError:
                self.stats["send_errors"] += 1

    def step(self, now: float, dt: float) -> None:
        """Per physics tick: who picked or delivered a disc, who is over a drop zone."""
        for d in self.world.discs:
            before = self._holder.get(d.id)
            if d.held_by is not None and before is None:
                self.picks[d.held_by] = self.picks.get(d.held_by, 0) + 1
            elif d.held_by is None and before is not None and d.delivered:
                self.delivered_by.setdefault(d.id, before)
            self._holder[d.id] = d.held_by
        wall = self.wall()
        for uav, pose in self.vehicles.items():
            e, n, u = pose()[:3]
            inside = u > 0.2 and any(z.contains(e, n) for z in self.world.zones)
            open_ = self._inside.get(uav)
            if inside and open_ is None:
                self._inside[uav] = rec = [uav, wall, None]
                self.intervals.append(rec)
            elif not inside and open_ is not None:
                open_[2] = wall
                del self._inside[uav]

    def send_due(self, now: float) -> None:
        pass

    def snapshot(self, seq: int = 0) -> WorldSnapshot:
        w = self.world
        return WorldSnapshot(
            seq, self.wall(),
            [DiscState(d.id, d.color, d.e_m, d.n_m, d.u_m, d.radius_m, d.held_by, d.delivered)
             for d in w.discs],
            [ZoneState(z.name, z.e_m, z.n_m, z.width_m, z.length_m) for z in w.zones],
            [VehicleTruth(uav, *pose()) for uav, pose in self.vehicles.items()],
            dict(self.picks), dict(self.delivered_by),
            [(a, b, c) for a, b, c in self.intervals],
            [ClutterState(c.kind, c.color, c.e_m, c.n_m, c.length_m, c.width_m, c.yaw_rad)
             for c in w.clutter], self.mono())

    def statistics(self) -> dict[str, int]:
        return dict(self.stats)

    def close(self) -> None:
        self.sock.close()


class WorldClient:
    """The reading side; ``latest_nowait()`` is the newest snapshot received (or None)."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> None:
        self.addr = (host, port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self._seq = 0
        self._latest: WorldSnapshot | None = None
        self.stats = {"sent": 0, "received": 0, "bad": 0}

    def query_nowait(self) -> int:
        """Ask for a snapshot; returns the query's seq (the answer carries it)."""
        self._seq += 1
        try:
            self.sock.sendto(_enc.encode(WorldQuery(self._seq)), self.addr)
            self.stats["sent"] += 1
        except OSError:  # the simulator is not up (yet): the next query tries again
            pass
        return self._seq

    def latest_nowait(self) -> WorldSnapshot | None:
        while True:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, ConnectionRefusedError):
                return self._latest
            try:
                snap = _dec_snap.decode(data)
            except msgspec.DecodeError:
                self.stats["bad"] += 1
                continue
            self.stats["received"] += 1
            if self._latest is None or snap.seq >= self._latest.seq:
                self._latest = snap

    def wait_snapshot(self, timeout_s: float) -> WorldSnapshot | None:
        """Query until a snapshot comes (bounded); None at the deadline."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.query_nowait()
            t_end = min(deadline, time.monotonic() + 0.2)
            while time.monotonic() < t_end:
                snap = self.latest_nowait()
                if snap is not None:
                    return snap
                time.sleep(0.01)
        return None

    def statistics(self) -> dict[str, int]:
        return dict(self.stats)

    def close(self) -> None:
        self.sock.close()
