"""``fleet sim vehicle`` and ``fleet sim vehicles``: simulated PX4 multirotors on MAVLink 2 UDP,
with PX4 SITL's ports and ids (instance i: system id i+1, listens on 127.0.0.1:14580+i, sends
to 127.0.0.1:14540+i).  Every vehicle of a process is stepped by one thread."""

from __future__ import annotations

import argparse

from fleet import log
from fleet.errors import ConfigError
from fleet.sim.sensors import EstimatorSpec
from fleet.sim.world import Disc, World
from fleet.stopping import on_stop_signals

_log = log.get("fleet.sim")


def register(subparsers) -> None:
    sim = subparsers.add_parser("sim", help="simulated PX4 vehicles and world")
    sim.set_defaults(func=lambda args: sim.print_help() or 2)
    sub = sim.add_subparsers(dest="sim_command", metavar="SIM_COMMAND")
    one = sub.add_parser("vehicle", help="one simulated PX4 multirotor")
    one.add_argument("--instance", "-i", type=int, default=0, help="PX4 SITL instance (0..)")
    _common(one)
    one.set_defaults(func=main_vehicle)
    many = sub.add_parser("vehicles", help="N simulated PX4 multirotors in one process")
    many.add_argument("--count", "-n", type=int, required=True)
    many.add_argument("--first-instance", type=int, default=0)
    many.add_argument("--spacing-m", type=float, default=3.0,
                      help="homes east of each other by this much")
    _common(many)
    many.set_defaults(func=main_vehicles)
    from fleet.sim import camera_server, mission_cli, mission_world

    mission_cli.register(sub)  # the whole simulated mission (sim world, peers, workers, report)
    mission_world.register(sub)  # its simulated side: vehicles at the field's homes, world
    camera_server.register(sub)  # one drone's camera, rendered from the truth, on a socket


def _estimator(drift_m: float) -> EstimatorSpec:
    if drift_m < 0:
        raise ConfigError("--gps-drift-m", f"must be >= 0, got {drift_m}")
    return EstimatorSpec(bias_sigma_h_m=drift_m, bias_sigma_v_m=min(0.3, drift_m / 2))


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--lat", type=float, default=47.397742, help="home latitude, deg")
    p.add_argument("--lon", type=float, default=8.545594, help="home longitude, deg")
    p.add_argument("--alt", type=float, default=488.0, help="home altitude AMSL, m")
    p.add_argument("--base-port-in", type=int, default=14580,
                   help="vehicle i listens on this + i (PX4 SITL: 14580)")
    p.add_argument("--base-port-out", type=int, default=14540,
                   help="vehicle i sends to this + i (PX4 SITL: 14540)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-wind", action="store_true", help="no gusts")
    p.add_argument("--gps-warmup-s", type=float, default=1.0)
    p.add_argument("--gps-drift-m", type=float, default=EstimatorSpec().bias_sigma_h_m,
                   help="the position estimate's slowly wandering bias per horizontal axis, m "
                        "(GPS without RTK: about 0.7; 0: an RTK-grade estimate, noise only)")
    p.add_argument("--grip-success", type=float, default=0.97,
                   help="chance that a centred descent grabs the disc")
    p.add_argument("--disc", action="append", default=[], metavar="E,N[,COLOR[,U]]",
                   help="a disc at E,N metres from vehicle 0's home, its top U m above the "
                        "ground (0: lying flat; the paper's tests used 0.3 m stands)")
    p.add_argument("--gripper-pty-dir", default=None, metavar="DIR",
                   help="serve each vehicle's gripper Arduino on a pty, linked as "
                        "DIR/gripper-<instance>")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this long")


def _world(args) -> World:
    world = World()
    for i, text in enumerate(args.disc):
        parts = text.split(",")
        try:
            e, n = float(parts[0]), float(parts[1])
            u = float(parts[3]) if len(parts) > 3 else 0.0
        except (ValueError, IndexError):
            raise ConfigError(f"--disc[{i}]", f"expected E,N[,COLOR[,U]], got {text!r}") from None
        world.discs.append(Disc(i, parts[2] if len(parts) > 2 else "red", e, n, u))
    return world


def main_vehicle(args) -> int:
    args.count, args.first_instance, args.spacing_m = 1, args.instance, 0.0
    return main_vehicles(args)


def main_vehicles(args) -> int:
    import time

    from fleet.px4 import frames
    from fleet.sim import magnet, physics
    from fleet.sim.runner import Runner
    from fleet.sim.vehicle import SimVehicle, VehicleConfig

    if args.count < 1:
        raise ConfigError("--count", f"expected >= 1, got {args.count}")
    if not 0.0 <= args.grip_success <= 1.0:
        raise ConfigError("--grip-success", f"expected 0..1, got {args.grip_success}")
    world = _world(args)
    weather = physics.Weather(gust_sigma_m_s2=0.0) if args.no_wind else physics.Weather()
    now = time.monotonic()
    vehicles = []
    try:
        for k in range(args.count):
            inst = args.first_instance + k
            lat, lon, _ = frames.enu_to_geodetic(k * args.spacing_m, 0.0, 0.0, args.lat,
                                                 args.lon, args.alt)
            cfg = VehicleConfig(inst, lat, lon, args.alt, args.base_port_in,
                                args.base_port_out, args.seed, args.gps_warmup_s, weather,
                                magnet.MagnetSpec(success_rate=args.grip_success),
                                args.gripper_pty_dir, _estimator(args.gps_drift_m))
            v = SimVehicle(cfg, now, world)
            v.place_in_world(k * args.spacing_m, 0.0)  # --disc is from vehicle 0's home
            vehicles.append(v)
        for v in vehicles:
            if v.gripper_path:
                _log.info("vehicle instance %d: gripper on %s", v.cfg.instance, v.gripper_path,
                          extra={"uav": v.sysid})
    except OSError as exc:
        for v in vehicles:
            v.close()
        raise ConfigError("--base-port-in", f"cannot bind: {exc}") from None
    stop = on_stop_signals("sim vehicles")
    runner = Runner(vehicles)
    for v in vehicles:
        _log.info("vehicle instance %d: sysid %d, listening on 127.0.0.1:%d, sending to %s:%d",
                  v.cfg.instance, v.sysid, v.sock.getsockname()[1], *v.dest,
                  extra={"uav": v.sysid})
    runner.run_then_close(stop, args.duration_s)
    return 0
