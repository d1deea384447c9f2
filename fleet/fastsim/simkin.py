"""The fast simulator's physics: kinematic drones, a detection model, a magnetic gripper, discs.

Pure and seeded: everything random comes from the ``random.Random`` handed in.  A drone follows
its last ``GotoEnu`` with a proportional velocity command (capped at the set-point speed
laterally and ``vz_max_m_s`` vertically), a first-order velocity lag and gusts.  The camera sees
a disc with a probability that falls with the distance from the image centre (relative to the
footprint at the current altitude) and reports its position with noise that grows with altitude,
in the frame of the drone's estimate (``est_bias_sigma_m``: its wandering bias, as the full
stack's EKF2 on GPS; the drone flies and locates in that frame, and the truth is under it).
The magnet grabs a disc, with probability ``pick_success``, when the pad touches it within
``grip_radius_m`` of its centre; the push-button reads what really happened.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from fleet.mission.commands import Xy
from fleet.worker.trim import WindTrim


@dataclass(frozen=True)
class SimParams:
    camera_fov_deg: float = 90.0
    camera_above_pad_m: float = 0.0  # the camera's height above the magnet's pad
    p_detect_centre: float = 0.9
    noise_base_m: float = 0.03
    noise_per_m: float = 0.03  # position noise sigma grows this much per metre of altitude
    pick_success: float = 0.8
    grip_radius_m: float = 0.12
    disc_top_m: float = 0.3
    gust_m_s: float = 0.08
    lag_s: float = 0.3  # the velocity loop's response
    gain_1_s: float = 1.5  # horizontal position gain
    vz_max_m_s: float = 1.0
    # the worker's carrot (fleet.worker.frames.carrot): a set-point at most speed x this ahead,
    # in 3-D, so the position loop flies at about gain x speed; 0: no carrot, speed clipped
    carrot_s: float = 0.0
    z_gain_1_s: float | None = None  # vertical position gain (None: gain_1_s)
    vz_down_m_s: float | None = None  # descent limit (None: vz_max_m_s)
    acc_hor_m_s2: float = math.inf  # horizontal acceleration limit
    # the full stack's weather (fleet.sim.physics.wind): a mean wind (direction from the seed)
    # with gusts of wind speed dragging the airframe, and an unmodelled gust acceleration
    wind_m_s: float = 0.0
    wind_gust_m_s: float = 0.0
    wind_gust_tau_s: float = 3.0
    drag_per_s: float = 0.0
    accel_gust_m_s2: float = 0.0
    accel_gust_tau_s: float = 2.0
    trim: bool = False  # the worker's lean into the wind (fleet.worker.trim.WindTrim)
    land_m_s: float = 0.7
    battery_s: float = 1500.0  # full to empty
    # the camera: a frame at most this often, its fix reaching the FSM this long after its
    # capture (0, 0: a frame every step, at once)
    frame_period_s: float = 0.0
    frame_latency_s: float = 0.0
    # the position estimate's horizontal bias (fleet.sim.sensors.EstimatorSpec): per axis, this
    # sigma, wandering with this time constant and reaching the estimate low-passed (smooth, not
    # in Brownian steps the FSM's drift filter would take for a moving disc); 0: each drone
    # knows where it is
    est_bias_sigma_m: float = 0.0
    est_bias_tau_s: float = 60.0
    est_bias_smooth_s: float = 4.0


@dataclass
class Disc:
    id: int
    x_m: float
    y_m: float
    held_by: int | None = None
    delivered: bool = False


@dataclass
class Drone:
    uav: int
    pos: list[float]
    vel: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    target: tuple[float, float, float] | None = None
    speed_m_s: float = 2.0
    landing: bool = False
    holding: Disc | None = None
    touching: bool = False
    alive: bool = True
    flown_s: float = 0.0
    wind: tuple[float, float] = (0.0, 0.0)  # the mean wind, ENU m/s (the air's velocity)
    gusts: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])  # wind e n, acc e n
    trim: WindTrim | None = None
    # ``pos`` is the drone's estimate, the frame its FSM flies in; the truth is ``pos - bias``
    # (the camera sees and the magnet grabs there).  The drop zone is taken as the estimate
    # places it: the worker re-centres its drop on the zone its camera sees.
    bias: list[float] = field(default_factory=lambda: [0.0, 0.0])
    wander: list[float] = field(default_factory=lambda: [0.0, 0.0])  # the bias before its low-pass
    bias_rng: random.Random | None = None  # the wander's (None: no bias)

    @property
    def landed(self) -> bool:
        return self.pos[2] <= 0.01 and (self.landing or self.target is None)

    @property
    def true_xy(self) -> tuple[float, float]:
        return self.pos[0] - self.bias[0], self.pos[1] - self.bias[1]


def start_bias(d: Drone, p: SimParams, rng: random.Random) -> None:
    """Draw the drone's estimate bias from its stationary spread; ``rng`` then drives its wander."""
    if p.est_bias_sigma_m > 0.0:
        d.bias = [rng.gauss(0.0, p.est_bias_sigma_m), rng.gauss(0.0, p.est_bias_sigma_m)]
        d.wander, d.bias_rng = list(d.bias), rng
        d.pos[0], d.pos[1] = d.pos[0] + d.bias[0], d.pos[1] + d.bias[1]


def move(d: Drone, dt: float, p: SimParams, rng: random.Random) -> None:
    if d.landing:
        want = [0.0, 0.0, -p.land_m_s if d.pos[2] > 0 else 0.0]
    elif d.target is None:
        want = [0.0, 0.0, 0.0]
    else:
        ex, ey, ez = (d.target[0] - d.pos[0], d.target[1] - d.pos[1], d.target[2] - d.pos[2])
        if p.carrot_s > 0.0:
            reach = max(0.05, d.speed_m_s * p.carrot_s)
            dist = math.sqrt(ex * ex + ey * ey + ez * ez)
            if dist > reach:
                ex, ey, ez = ex * reach / dist, ey * reach / dist, ez * reach / dist
        if d.trim is not None:
            oe, on = d.trim.update(d.target[:2], d.pos[:2], d.vel[:2], dt if d.pos[2] > 0.2 else 0.0)
            ex, ey = ex + oe, ey + on
        vx, vy = ex * p.gain_1_s, ey * p.gain_1_s
        v = math.hypot(vx, vy)
        if p.carrot_s <= 0.0 and v > d.speed_m_s:
            vx, vy = vx * d.speed_m_s / v, vy * d.speed_m_s / v
        down = p.vz_max_m_s if p.vz_down_m_s is None else p.vz_down_m_s
        zg = p.gain_1_s if p.z_gain_1_s is None else p.z_gain_1_s
        want = [vx, vy, max(-down, min(p.vz_max_m_s, ez * zg))]
    k = min(1.0, dt / p.lag_s)
    airborne = d.pos[2] > 0.01 or want[2] > 0
    dv = [(want[i] - d.vel[i]) * k for i in range(3)]
    dh = math.hypot(dv[0], dv[1])
    if dh > p.acc_hor_m_s2 * dt:
        dv[0], dv[1] = dv[0] * p.acc_hor_m_s2 * dt / dh, dv[1] * p.acc_hor_m_s2 * dt / dh
    if airborne and (p.drag_per_s > 0.0 or p.accel_gust_m_s2 > 0.0):
        g = d.gusts
        for j, (sigma, tau) in enumerate(((p.wind_gust_m_s, p.wind_gust_tau_s),) * 2
                                         + ((p.accel_gust_m_s2, p.accel_gust_tau_s),) * 2):
            a = math.exp(-dt / tau)  # Ornstein-Uhlenbeck, exact discretisation
            g[j] = a * g[j] + sigma * math.sqrt(1.0 - a * a) * rng.gauss(0.0, 1.0)
        for i in range(2):
            dv[i] += (g[2 + i] + p.drag_per_s * (d.wind[i] + g[i] - d.vel[i])) * dt
    for i in range(3):
        gust = rng.gauss(0.0, p.gust_m_s) if airborne and i < 2 and p.gust_m_s > 0.0 else 0.0
        d.vel[i] += dv[i] + gust * k
        d.pos[i] += d.vel[i] * dt
    if d.pos[2] < 0.0:
        d.pos[2], d.vel = 0.0, [0.0, 0.0, 0.0]
    if airborne:
        d.flown_s += dt
    if d.bias_rng is not None:  # the truth stays, the estimate moves with the bias
        a = math.exp(-dt / p.est_bias_tau_s)  # Ornstein-Uhlenbeck, exact discretisation
        k = min(1.0, dt / p.est_bias_smooth_s)
        for i in range(2):
            d.wander[i] = a * d.wander[i] + p.est_bias_sigma_m * math.sqrt(1.0 - a * a) \
                * d.bias_rng.gauss(0.0, 1.0)
            step = (d.wander[i] - d.bias[i]) * k
            d.bias[i] += step
            d.pos[i] += step


def detect(d: Drone, discs: list[Disc], p: SimParams, rng: random.Random) -> list[Xy]:
    """One camera frame: the estimated positions of the discs seen, nearest the image centre
    first (perception takes the first that is the drone's and not left alone)."""
    z = max(d.pos[2] + p.camera_above_pad_m - p.disc_top_m, 0.05)
    half = z * math.tan(math.radians(p.camera_fov_deg) / 2)
    seen = []
    x, y = d.true_xy
    for disc in discs:
        if disc.held_by is not None or disc.delivered:
            continue
        r = math.hypot(disc.x_m - x, disc.y_m - y)
        if r >= half or rng.random() > p.p_detect_centre * (1.0 - (r / half) ** 4):
            continue
        seen.append((r, disc))
    seen.sort(key=lambda t: t[0])
    sigma = p.noise_base_m + p.noise_per_m * z
    return [(disc.x_m + d.bias[0] + rng.gauss(0.0, sigma), disc.y_m + d.bias[1] + rng.gauss(0.0, sigma))
            for _r, disc in seen]


def touch(d: Drone, discs: list[Disc], p: SimParams, rng: random.Random) -> None:
    """The magnetic pad: grabs once per touch-down, with probability ``pick_success``."""
    low = d.pos[2] <= p.disc_top_m + 0.02
    if not low:
        if d.pos[2] > p.disc_top_m + 0.1:
            d.touching = False
        return
    if d.touching or d.holding is not None:
        return
    d.touching = True
    x, y = d.true_xy
    for disc in discs:
        if disc.held_by is None and not disc.delivered and \
                math.hypot(disc.x_m - x, disc.y_m - y) <= p.grip_radius_m:
            if rng.random() < p.pick_success:
                disc.held_by, d.holding = d.uav, disc
            return
    if d.pos[2] < p.disc_top_m - 0.005:
        d.pos[2] = p.disc_top_m - 0.005  # standing on the stand, or nearly: the pad stops here


def release(d: Drone, in_zone: bool) -> None:
    disc = d.holding
    if disc is None:
        return
    disc.held_by, d.holding = None, None
    if in_zone:
        disc.delivered = True
    else:
        disc.x_m, disc.y_m = d.true_xy


def place_discs(rng: random.Random, n: int, inside, zone, min_gap_m: float = 2.0) -> list[Disc]:
    """``inside(x, y)`` says whether a point is in the field; discs keep out of the drop zone."""
    minx, miny, maxx, maxy = inside.bounds
    out: list[Disc] = []
    from shapely.geometry import Point

    safe = inside.buffer(-0.5).difference(zone.buffer(1.0))
    while len(out) < n:
        x, y = rng.uniform(minx, maxx), rng.uniform(miny, maxy)
        if safe.contains(Point(x, y)) and all(math.hypot(x - o.x_m, y - o.y_m) >= min_gap_m for o in out):
            out.append(Disc(len(out), x, y))
    return out
