"""``fleet worker``: the worker process of one drone (vision, mission FSM, PX4 offboard).

    fleet worker --config FLEET.toml --uav N --field FIELD.toml --gripper PORT
                 --camera sim:SOCKET [--camera-calibration CAL.toml] [--strategy static|shared]

It connects to its own peer daemon (the local interface of ``fleet peer``; it waits for it),
to PX4 at the drone's ``mavlink`` address (``udpin:HOST:PORT`` with PX4 SITL's convention
instance = uav - 1, or ``serial:DEVICE[:BAUD]``), to the gripper's Arduino on a serial port, and
to a camera backend (pixels and capture instants only: the worker never sees the simulator's
world).  Then: arm, take off to the search altitude, OFFBOARD, and the owner loop
(:mod:`fleet.worker.shell`) until SIGTERM/SIGINT.  ``--wait-start`` waits for the operator's
``start`` command before arming (use it on real drones).  Exit 0 on a signal, non-zero when a
thread or the link fails.
"""

from __future__ import annotations

import argparse
import threading
import time

from fleet import config as fconfig
from fleet import log
from fleet.errors import ConfigError
from fleet.stopping import on_stop_signals

_log = log.get("fleet.worker")


def register(sub) -> None:
    p = sub.add_parser("worker", help="one drone's worker: vision, mission FSM, PX4 link")
    p.add_argument("-c", "--config", required=True, help="fleet file")
    p.add_argument("--uav", type=int, required=True)
    p.add_argument("--field", required=True, help="field file (corners, drop zone, mission)")
    p.add_argument("--camera", required=True,
                   help="camera backend: sim:<socket path or port> (`fleet sim camera`), "
                        "v4l2:/dev/videoN, file:VIDEO or gst:PIPELINE")
    p.add_argument("--camera-calibration", default=None,
                   help="the camera's calibration file (image size, ground model); default: "
                        "deploy/camera-sim.toml")
    p.add_argument("--gripper", required=True, help="the gripper Arduino's serial port")
    p.add_argument("--thresholds", default=None, help="vision thresholds file (default: "
                                                        "the built-in deploy/thresholds.toml)")
    p.add_argument("--object-height-m", type=float, default=0.3,
                   help="height of a disc's top above the ground (the paper's 0.3 m stands)")
    p.add_argument("--camera-above-pad-m", type=float, default=0.2,
                   help="height of the camera's lens above the gripper's pad (the drone's feet)")
    p.add_argument("--lidar-above-pad-m", type=float, default=0.1,
                   help="height of the downward range sensor above the pad")
    p.add_argument("--lidar-below-m", type=float, default=None,
                   help="below this height the range sensor gives the height, not the estimate "
                        "(default: the drone's own layer + 1 m, so every layer is held on it)")
    p.add_argument("--mavlink", default=None, help="override the fleet file's mavlink address")
    p.add_argument("--strategy", choices=["static", "shared"], default="shared",
                   help="static: the paper's fixed partitions; shared: drones that finish take "
                        "over work of the others and share out a lost drone's (fleet.worker.sharing)")
    p.add_argument("--wait-start", action="store_true",
                   help="arm and take off only on the operator's start command")
    p.add_argument("--ready-timeout-s", type=float, default=60.0)
    p.add_argument("--discs-known", type=int, default=0,
                   help="how many discs the operator expects (0: unknown, search everything): "
                        "once the fleet reported that many delivered, searching drones go home")
    p.set_defaults(func=main)


def open_link(address: str, uav: int):
    from fleet.px4 import Px4Link

    parts = address.split(":")
    if parts[0] in ("udpin", "udp") and len(parts) == 3 and parts[2].isdigit():
        return Px4Link(uav - 1, base_port=int(parts[2]) - (uav - 1), host=parts[1])
    if parts[0] == "serial" and len(parts) in (2, 3):
        baud = int(parts[2]) if len(parts) == 3 else 921600
        return Px4Link.over_serial(parts[1], baud, target_system=uav)
    raise ConfigError("mavlink", f"expected udpin:HOST:PORT or serial:DEVICE[:BAUD], got "
                                 f"{address!r}")


LIDAR_OVER_LAYER_M = 1.0  # the range sensor holds the height up to this far above the layer


def lidar_below_m(flag_m: float | None, layer_m: float) -> float:
    """The height below which the range sensor gives the drone's height: ``--lidar-below-m``,
    else its own layer + ``LIDAR_OVER_LAYER_M``.  It was 4 m for every drone, so the top layer
    of three (4.6 m) flew on the estimate, whose vertical bias wanders by 0.3 m (baro, sigma)
    while the layers are 0.8 m apart: two drones carrying discs to the zone crossed 0.436 m
    apart, one on each sensor (``bench/mission_sim.py`` seed 4, session 13)."""
    return flag_m if flag_m is not None else layer_m + LIDAR_OVER_LAYER_M


def main(args: argparse.Namespace) -> int:
    from fleet.gripper.serial_backend import SerialGripper
    from fleet.mission import field as mfield
    from fleet.mission import fsm
    from fleet.mission import plan as mplan
    from fleet.peer.local import LocalClient
    from fleet.vision import thresholds as vth
    from fleet.vision.fast import FastDetector
    from fleet.worker import perception
    from fleet.worker.camera import open_camera
    from fleet.worker.shell import Worker

    cfg = fconfig.load(args.config)
    me = cfg.member(args.uav)
    address = args.mavlink or me.mavlink
    if not address:
        raise ConfigError("mavlink", f"drone {args.uav} has no mavlink address in {args.config}")
    field = mfield.load(args.field)
    roster = sorted(cfg.roster)
    plan = mplan.build_plan(field, len(roster))
    up = plan.for_uav(roster.index(args.uav) + 1)  # plan ids are 1..n in roster order
    lc = cfg.lease
    mission = mplan.mission_config(plan, up.uav, layered=True)
    import msgspec

    mission = msgspec.structs.replace(mission, enter_margin_s=lc.enter_margin_s,
                                      renew_below_s=lc.renew_before_s, exit_margin_s=0.3)
    th = vth.DEFAULT
    if args.thresholds:
        with open(args.thresholds, encoding="utf-8") as f:
            th = vth.loads(f.read(), args.thresholds)
    stop = on_stop_signals("worker")
    uav = args.uav
    extra = {"uav": uav}
    detector = FastDetector(th)
    camera = open_camera(args.camera, args.camera_calibration)
    gripper = SerialGripper(args.gripper)
    started_mono = time.monotonic()  # before the local session declares this worker alive
    client = LocalClient(cfg.local_endpoint(uav))
    link = open_link(address, uav)
    try:
        client.wait_daemon(30.0)
        _log.info("uav %d: peer daemon attached; waiting for PX4 on %s", uav, address, extra=extra)
        link.wait_ready(args.ready_timeout_s)
        tel = link.telemetry()
        from fleet.worker.frames import HomeFrame

        frame = HomeFrame.of(tel.home[0], tel.home[1], field.origin.lat_deg, field.origin.lon_deg)
        _log.info("uav %d: PX4 ready, home at %.2f E %.2f N of the field; lanes %d, strategy %s",
                  uav, frame.home_e_m, frame.home_n_m, len(up.lanes), args.strategy, extra=extra)
        sharing = None
        lanes = up.lanes
        mine = perception.partition_test(up.partition)
        if args.strategy == "shared":
            from fleet.worker.sharing import WorkSharing, wait_restart

            # a restarted worker speaks with a new epoch (milliseconds: a restart within the
            # second still gets a higher one), so its peers take its fresh Progress;
            # it starts with no lanes (its peers may have adopted them) and claims work
            rejoin = wait_restart(client, started_mono)
            if rejoin:
                lanes = ()
                _log.info("uav %d: a restarted worker: no lanes of its own, claims work", uav,
                          extra=extra)
            sharing = WorkSharing(uav, plan, roster, client, mission, epoch=int(time.time() * 1000),
                                  rejoin=rejoin, started_mono_s=started_mono)
            mine = sharing.mine
        worker = Worker(uav, link, camera, detector, gripper, client, frame, mission,
                        fsm.initial(lanes), cfg.zone[0].name, plan.field.drop_zone.bounds,
                        args.object_height_m, cfg.rates.state_hz, args.camera_above_pad_m,
                        mine=mine, sharing=sharing, lidar_above_pad_m=args.lidar_above_pad_m,
                        lidar_below_m=lidar_below_m(args.lidar_below_m, mission.search_alt_m),
                        discs_known=args.discs_known)
        if not _preflight(worker, link, mission.search_alt_m, args.wait_start, stop):
            return 0
        worker.emit("worker_started", f"in OFFBOARD at {mission.search_alt_m:g} m")
        worker.run(stop)
        _log.info("uav %d: stopping in state %s; %s", uav, worker.state.mode,
                  worker.statistics(), extra=extra)
        return 0
    finally:
        link.close()
        client.close()
        gripper.close()
        camera.close()


def _started(worker, waiting: bool) -> bool:
    """Answer the operator's commands before the mission runs; True on an accepted start."""
    from fleet.wire import messages as m
    from fleet.worker.operator import judge

    started = False
    state = m.MissionState.IDLE if waiting else m.MissionState.TAKEOFF
    while worker.client.commands:
        cmd = worker.client.commands.popleft()
        if cmd.addressed_to(worker.uav):
            result, why = judge(cmd.verb, None, waiting_start=waiting and not started)
            worker.answer(cmd, result, why, state)
            started = started or (cmd.verb == "start" and result == "accepted")
    return started


def _preflight(worker, link, alt_m: float, wait_start: bool, stop: threading.Event) -> bool:
    """Arm, take off to ``alt_m`` and switch to OFFBOARD; False when stopped first."""
    from fleet.wire import messages as m

    tel = link.telemetry()
    if wait_start:
        _log.info("uav %d: waiting for the operator's start", worker.uav)
        while not stop.is_set() and not _started(worker, waiting=True):
            worker.report(link.telemetry(), None, m.MissionState.IDLE)
            stop.wait(0.5)
    if stop.is_set():
        return False
    _started(worker, waiting=False)  # answer what came with the start (or before takeoff)
    worker.report(tel, None, m.MissionState.TAKEOFF)
    link.arm()
    link.takeoff(alt_m)
    deadline = time.monotonic() + 40.0
    while not stop.is_set():
        tel = link.telemetry()
        pos = tel.position_enu_m
        if pos is not None and pos[2] >= alt_m - 0.4:
            break
        if time.monotonic() > deadline:
            from fleet.px4 import Px4Error

            raise Px4Error(f"uav {worker.uav}: took off but not at {alt_m:g} m after 40 s")
        worker.report(tel, worker.frame.to_field(pos) if pos else None, m.MissionState.TAKEOFF)
        _started(worker, waiting=False)
        stop.wait(0.1)
    if stop.is_set():
        return False
    link.set_position_enu(*link.telemetry().position_enu_m)
    link.start_offboard()
    from fleet.px4 import modes

    link.wait_until(lambda t: t.mode == modes.OFFBOARD, 5.0, "OFFBOARD in the heartbeat")
    return True
