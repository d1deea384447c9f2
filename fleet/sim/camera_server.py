"""``fleet sim camera``: one drone's downward camera on the simulator's side of the wire.

It asks the simulator's world channel (:mod:`fleet.sim.world_link`) for the truth at each
exposure, renders with :class:`fleet.sim.camera.Camera` from the vehicle's TRUE pose and
attitude (:func:`camera_pose`), and serves the frames on a stream socket in the layout of
:mod:`fleet.camera_wire`, stamped with the exposure instant (the simulator's monotonic
clock, the host's).  Frames reach the socket after a seeded latency (0.18-0.22 s, what the
winning MBZIRC team measured from camera to pose); some are dropped before sending (a gap in
``seq``) and some are late, which holds back the ones behind them as a stalled camera does
(:class:`Delivery`).  One client at a time (a worker that reconnects replaces the old one).

Tilt: a multirotor leans into its acceleration; the camera is fixed to the body, so its axis
meets the ground ``h tan(pitch)`` ahead and ``h tan(roll)`` to the left of the point below it.
The renderer draws an untilted camera moved by that offset (exact at the image centre; the
drawing code stays :mod:`fleet.sim.camera`'s).  See docs/worker.md, "The camera".
"""

from __future__ import annotations

import argparse
import heapq
import math
import random
import select
import socket
import time
from dataclasses import dataclass

import numpy as np

from fleet import log
from fleet.errors import ConfigError
from fleet.stopping import on_stop_signals
from fleet.vision.model import body_to_enu

_log = log.get("fleet.sim.camera")


def camera_pose(e_m: float, n_m: float, u_m: float, roll_rad: float, pitch_rad: float,
                yaw_rad: float, above_pad_m: float):
    """The untilted pose that sees what the tilted body camera sees at its centre (pure).
    Roll and pitch are PX4's (NED: pitch up positive, roll right-down positive)."""
    from fleet.sim.camera import Pose

    h = max(u_m + above_pad_m, 0.06)
    fwd, right = h * math.tan(pitch_rad), -h * math.tan(roll_rad)
    de, dn = body_to_enu(right, fwd, yaw_rad)
    return Pose(e_m + de, n_m + dn, h, yaw_rad)


@dataclass(frozen=True)
class DeliverySpec:
    latency_s: float = 0.18
    latency_spread_s: float = 0.04  # uniform in [latency, latency + spread]
    drop_rate: float = 0.03
    late_rate: float = 0.04
    late_extra_s: tuple[float, float] = (0.05, 0.3)


class Delivery:
    """When each frame reaches the wire (pure but for its seeded RNG): None means dropped.
    Frames leave in order: a late one holds back those behind it."""

    def __init__(self, spec: DeliverySpec, rng: random.Random) -> None:
        self.spec, self.rng = spec, rng
        self._last_due = -math.inf

    def due_s(self, capture_s: float) -> float | None:
        sp, r = self.spec, self.rng
        if r.random() < sp.drop_rate:
            return None
        due = capture_s + sp.latency_s + r.uniform(0.0, sp.latency_spread_s)
        if r.random() < sp.late_rate:
            due += r.uniform(*sp.late_extra_s)
        self._last_due = due = max(due, self._last_due)
        return due


def register(sub) -> None:
    p = sub.add_parser("camera", help="one drone's simulated downward camera, served on a "
                                      "socket (started by `fleet sim mission`)")
    p.add_argument("--uav", type=int, required=True)
    p.add_argument("--world-port", type=int, required=True)
    p.add_argument("--socket", required=True, help="Unix socket path (or a TCP port) to serve")
    p.add_argument("--size", default="480x360", help="WIDTHxHEIGHT")
    p.add_argument("--fps", type=float, default=15.0)
    p.add_argument("--stream", choices=["yuyv", "mjpeg"], default="yuyv",
                   help="what the camera streams: uncompressed YUYV (4:2:2, a UVC camera at this "
                        "size) or MJPEG at quality 75 (small discs lose their colour)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--camera-above-pad-m", type=float, default=0.2)
    p.add_argument("--latency-s", type=float, default=DeliverySpec.latency_s)
    p.add_argument("--drop-rate", type=float, default=DeliverySpec.drop_rate)
    p.add_argument("--late-rate", type=float, default=DeliverySpec.late_rate)
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet import camera_wire
    from fleet.sim.camera import Camera
    from fleet.sim.lens import field_lens
    from fleet.sim.texture_light import Light
    from fleet.sim.world_link import WorldClient

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise ConfigError("--size", f"expected WIDTHxHEIGHT, got {args.size!r}") from None
    if not 0 < args.fps <= 60:
        raise ConfigError("--fps", f"expected 0 < fps <= 60, got {args.fps}")
    real = field_lens(w, h)  # the true, distorted lens (the worker knows only its calibration)
    from dataclasses import replace

    from fleet.sim.camera_field import FIELD

    fx = replace(FIELD, jpeg_quality=None, yuyv=True) if args.stream == "yuyv" else FIELD
    cam = Camera(w, h, real.model, texture_seed=0, lens=real, effects=fx)
    light, rng = Light(), random.Random(args.seed * 1009 + args.uav)
    np_rng = np.random.default_rng(args.seed * 1009 + args.uav)
    delivery = Delivery(DeliverySpec(args.latency_s, drop_rate=args.drop_rate,
                                     late_rate=args.late_rate), rng)
    try:
        server = camera_wire.listen(args.socket)
    except OSError as exc:
        raise ConfigError("--socket", f"cannot listen on {args.socket}: {exc}") from None
    world = WorldClient(args.world_port)
    server.setblocking(False)
    stop = on_stop_signals("sim camera")
    extra = {"uav": args.uav}
    _log.info("uav %d: camera %dx%d at %g fps on %s; ready", args.uav, w, h, args.fps,
              args.socket, extra=extra)
    out = _Out(server, extra)
    stats = {"taken": 0, "dropped": 0, "sent": 0, "no_truth": 0, "late_starts": 0}
    pending: list = []
    period = 1.0 / args.fps
    next_cap = time.monotonic()
    used_seq = 0
    try:
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_cap:
                if now - next_cap > period:
                    stats["late_starts"] += 1
                    next_cap = now
                next_cap += period
                got = _truth(world, args.uav, used_seq)
                if got is None:
                    stats["no_truth"] += 1
                else:
                    truth, snap = got
                    cap_s, used_seq = snap.mono_s, snap.seq
                    stats["taken"] += 1
                    seq = stats["taken"]
                    due = delivery.due_s(cap_s)
                    if due is None:
                        stats["dropped"] += 1
                    else:
                        pose = camera_pose(truth.e_m, truth.n_m, truth.u_m, truth.roll_rad,
                                           truth.pitch_rad, truth.yaw_rad,
                                           args.camera_above_pad_m)
                        image = np.ascontiguousarray(cam.render(pose, snap.world(), light,
                                           np_rng).image)
                        heapq.heappush(pending, (due, seq, cap_s, image))
            now = time.monotonic()
            while pending and pending[0][0] <= now:
                _due, seq, cap_s, image = heapq.heappop(pending)
                stats["sent"] += out.send(seq, cap_s, image)
            wake = min(next_cap, pending[0][0]) if pending else next_cap
            out.accept_within(max(0.0, wake - time.monotonic()))
    finally:
        _log.info("uav %d: camera stopped: %s", args.uav, stats, extra=extra)
        out.close()
        world.close()
        server.close()
        if not args.socket.isdigit():
            import os

            try:
                os.unlink(args.socket)
            except OSError:
                pass
    return 0


def _truth(world, uav: int, after_seq: int, timeout_s: float = 0.03):
    """Ask the world now and wait a little for the answer; else take the newest answer not used
    yet (its instant is still the truth's).  (vehicle truth, the snapshot), or None when there
    is nothing new."""
    want = world.query_nowait()
    deadline = time.monotonic() + timeout_s
    while True:
        snap = world.latest_nowait()
        left = deadline - time.monotonic()
        if snap is not None and (snap.seq >= want or (left <= 0 and snap.seq > after_seq)):
            for v in snap.vehicles:
                if v.uav == uav:
                    return v, snap
            return None
        if left <= 0:
            return None
        select.select([world.sock], [], [], left)


class _Out:
    """The one client of the camera socket; a new connection replaces it."""

    def __init__(self, server: socket.socket, extra: dict) -> None:
        self.server, self.extra = server, extra
        self.client: socket.socket | None = None

    def accept_within(self, timeout_s: float) -> None:
        ready, _, _ = select.select([self.server], [], [], timeout_s)
        if not ready:
            return
        try:
            conn, _ = self.server.accept()
        except (BlockingIOError, InterruptedError):
            return
        if self.client is not None:
            self.client.close()
        conn.setblocking(True)
        conn.settimeout(0.5)  # a reader stalled for this long is dropped, and may reconnect
        self.client = conn
        _log.info("camera client connected", extra=self.extra)

    def send(self, seq: int, capture_s: float, image) -> int:
        from fleet import camera_wire

        if self.client is None:
            return 0
        try:
            self.client.sendall(camera_wire.pack_header(seq, capture_s, image))
            self.client.sendall(memoryview(image).cast("B"))
            return 1
        except OSError as exc:
            _log.warning("camera client lost: %s", exc, extra=self.extra)
            self.client.close()
            self.client = None
            return 0

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
