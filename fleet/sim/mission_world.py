"""``fleet sim world``: the simulated side of a mission in one process.

N simulated PX4 vehicles (the same :class:`~fleet.sim.vehicle.SimVehicle` as ``fleet sim
vehicles``), each at its home from the mission plan of the field file, a world with the field's
drop zone and a seeded disc layout (:func:`layout`), each vehicle's gripper Arduino on a pty, and
the world channel (:mod:`fleet.sim.world_link`) for the workers' simulated cameras.  One thread
steps all of it.  Vehicle i (instance i, uav i+1) sends MAVLink to the port of the roster's
i-th drone's ``mavlink`` address in the fleet file.

The world frame is the field's ENU frame (origin at the mean of the corners).  A vehicle's own
physics runs in metres from its home, so its magnet is given its pose in the world frame.
"""

from __future__ import annotations

import argparse
import math
import random
import time

from fleet import config as fconfig
from fleet import log
from fleet.errors import ConfigError
from fleet.sim.world import COLORS, Disc, DropZone, World
from fleet.stopping import on_stop_signals

_log = log.get("fleet.sim")
DISC_TOP_M = 0.3  # the paper's discs sit on 0.3 m stands


def layout(field, n_discs: int, seed: int, avoid: list[tuple[float, float]],
           min_gap_m: float = 2.0, edge_m: float = 1.5, zone_clear_m: float = 3.0) -> list[Disc]:
    """A seeded disc layout inside the field: at least ``edge_m`` in from its edge,
    ``zone_clear_m`` from the drop zone, ``min_gap_m`` from each other and from ``avoid``
    (homes, waiting spots).  Pure: the same field and seed give the same discs."""
    rng = random.Random(seed)
    inner = field.area.buffer(-edge_m)
    keep_out = field.drop_zone.buffer(zone_clear_m)
    x0, y0, x1, y1 = inner.bounds
    discs: list[Disc] = []
    from shapely.geometry import Point

    for _ in range(20000):
        if len(discs) == n_discs:
            break
        e, n = rng.uniform(x0, x1), rng.uniform(y0, y1)
        p = Point(e, n)
        if not inner.contains(p) or keep_out.contains(p):
            continue
        if any(math.dist((e, n), a) < min_gap_m + 1.0 for a in avoid):
            continue
        if any(math.dist((e, n), (d.e_m, d.n_m)) < min_gap_m for d in discs):
            continue
        discs.append(Disc(len(discs), COLORS[len(discs) % len(COLORS)], round(e, 2),
                          round(n, 2), DISC_TOP_M))
    if len(discs) < n_discs:
        raise ConfigError("--discs", f"only {len(discs)} of {n_discs} discs fit this field")
    return discs


CLUTTER_PER_M2 = 12 / 1400.0  # the paper's 40 x 35 m field had 12; a small test field as dense


def clutter_count(area_m2: float) -> int:
    """How many distractors a field of this area gets by default: the same density everywhere
    (a fixed 12 made a 11 x 14 m test field nine times as cluttered as the paper's)."""
    return max(1, round(area_m2 * CLUTTER_PER_M2))


def field_clutter(field, world: World, avoid: list[tuple[float, float]], count: int, seed: int,
                  clear_m: float = 1.5) -> list:
    """Seeded distractors inside the field, ``clear_m`` from the discs, ``avoid`` and the drop
    zone (:mod:`fleet.sim.clutter`)."""
    import numpy as np

    from fleet.sim.clutter import scatter

    if count <= 0:
        return []
    x0, y0, x1, y1 = field.area.buffer(-1.0).bounds
    zx0, zy0, zx1, zy1 = field.drop_zone.bounds
    zone_pts = [(x, y) for x in (zx0, (zx0 + zx1) / 2, zx1) for y in (zy0, (zy0 + zy1) / 2, zy1)]
    points = [(d.e_m, d.n_m) for d in world.discs] + list(avoid) + zone_pts
    return scatter(np.random.default_rng(seed + 104729), (x0, y0, x1, y1), count, points, clear_m)


def drop_zone_of(field) -> DropZone:
    x0, y0, x1, y1 = field.drop_zone.bounds
    return DropZone("drop", (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0)


def mavlink_port(address: str, what: str) -> int:
    """The UDP port of ``udpin:HOST:PORT`` (or ``udp:``); a ConfigError otherwise."""
    parts = address.split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udp") or not parts[2].isdigit():
        raise ConfigError(what, f"expected udpin:HOST:PORT, got {address!r}")
    return int(parts[2])


def register(sub) -> None:
    p = sub.add_parser("world", help="the simulated vehicles and world of a mission "
                                     "(started by `fleet sim mission`)")
    p.add_argument("-c", "--config", required=True, help="fleet file (roster, mavlink ports)")
    p.add_argument("--field", required=True)
    p.add_argument("--discs", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world-port", type=int, default=14600)
    p.add_argument("--base-port-in", type=int, default=14580)
    p.add_argument("--gripper-pty-dir", required=True)
    p.add_argument("--alt", type=float, default=10.0, help="ground altitude AMSL, m")
    p.add_argument("--gust-m-s2", type=float, default=0.0,
                   help="spread of an unmodelled gust acceleration (0.4: `fleet sim vehicles`' "
                        "default; the wind below is the mission's weather)")
    p.add_argument("--wind-m-s", type=float, default=3.0, help="mean wind speed (0: calm)")
    p.add_argument("--wind-from-deg", type=float, default=None,
                   help="where the wind blows from (compass degrees); default: from the seed")
    p.add_argument("--wind-gust-m-s", type=float, default=1.0,
                   help="spread of the gusts' wind speed")
    p.add_argument("--truth-file", default=None,
                   help="write the simulator's truth for the report here (fleet.sim.truth)")
    p.add_argument("--grip-success", type=float, default=0.97)
    p.add_argument("--clutter", type=int, default=None,
                   help="distractors of the discs' colours on the field (tarps, jackets, straps, "
                        "painted lines, lids); default: 12 per 1400 m^2, the paper's field's 12; "
                        "0: none")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from fleet.mission import field as mfield
    from fleet.mission import plan as mplan
    from fleet.sim import magnet, physics
    from fleet.sim.runner import Runner
    from fleet.sim.vehicle import SimVehicle, VehicleConfig
    from fleet.sim.world_link import WorldServer

    cfg = fconfig.load(args.config)
    field = mfield.load(args.field)
    plan = mplan.build_plan(field, len(cfg.uav))
    homes = [plan.for_uav(i + 1).home_xy for i in range(len(cfg.uav))]
    avoid = homes + [plan.for_uav(i + 1).wait_xy for i in range(len(cfg.uav))]
    world = World(layout(field, args.discs, args.seed, avoid), [drop_zone_of(field)])
    count = args.clutter if args.clutter is not None else clutter_count(field.area.area)
    world.clutter = field_clutter(field, world, avoid, count, args.seed)
    wind_from = (args.wind_from_deg if args.wind_from_deg is not None
                 else random.Random(f"wind{args.seed}").uniform(0.0, 360.0))
    weather = physics.wind(args.wind_m_s, wind_from, args.wind_gust_m_s, args.gust_m_s2)
    _log.info("wind %.1f m/s from %.0f deg, gusts %.1f m/s", args.wind_m_s, wind_from,
              args.wind_gust_m_s)
    now = time.monotonic()
    vehicles: list[SimVehicle] = []
    poses = {}
    for k, u in enumerate(cfg.uav):
        port = mavlink_port(u.mavlink, f"$.uav[{k}].mavlink")
        he, hn = homes[k]
        ll = mfield.from_enu(field, he, hn)
        vc = VehicleConfig(k, ll.lat_deg, ll.lon_deg, args.alt, args.base_port_in, port - k,
                           args.seed, 1.0, weather, magnet.MagnetSpec(success_rate=args.grip_success),
                           args.gripper_pty_dir)
        v = SimVehicle(vc, now, world)
        v.place_in_world(he, hn)
        vehicles.append(v)
        poses[k + 1] = v.world_truth
        _log.info("vehicle instance %d (uav %d): home %.1f E %.1f N, sends to 127.0.0.1:%d, "
                  "gripper on %s", k, u.id, he, hn, port, v.gripper_path, extra={"uav": u.id})
    server = WorldServer(world, {cfg.uav[k].id: poses[k + 1] for k in range(len(cfg.uav))},
                         args.world_port)
    for d in world.discs:
        _log.info("disc %d: %s at %.2f E %.2f N", d.id, d.color, d.e_m, d.n_m)
    _log.info("world on 127.0.0.1:%d: %d discs, drop zone at %.1f E %.1f N; ready", server.port,
              len(world.discs), world.zones[0].e_m, world.zones[0].n_m)
    stop = on_stop_signals("sim world")
    stepped = [*vehicles, server]  # the world server is stepped like a vehicle
    if args.truth_file:
        from fleet.sim.truth import TruthRecorder

        stepped.append(TruthRecorder(world, {cfg.uav[k].id: v for k, v in enumerate(vehicles)},
                                     args.truth_file))
    runner = Runner(stepped)
    runner.run_then_close(stop)
    return 0
