"""Pure multirotor physics for the simulated PX4 vehicle: ``step(state, inputs, dt, rng)``.

A point mass under a PX4-like cascade: a position P loop feeds a velocity loop, bounded by the
multirotor's speed and acceleration limits (PX4's MPC_* defaults).  Two disturbances, both
seeded: ``gust_sigma_m_s2``, an unmodelled acceleration (an Ornstein-Uhlenbeck process), and the
wind: a mean wind plus gusts of wind speed (another OU process) that drag the airframe towards
the air's velocity (linear drag, ``drag_per_s``).  The velocity loop is P only (PX4's velocity
integrator is left out), so a steady wind shows as a steady offset from the set-point: the
companion's offboard control must lean into it (:mod:`fleet.worker.execute`).  The battery
drains with the current drawn.
Everything is ENU metres and seconds.  No I/O and no clock: the caller hands in ``dt`` and a
seeded ``random.Random``, so a run is reproducible from its seed.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace

G_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class Limits:
    """Defaults follow PX4 v1.14 multicopter parameters."""

    xy_vel_max_m_s: float = 12.0  # MPC_XY_VEL_MAX
    z_vel_up_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_down_m_s: float = 1.5  # MPC_Z_VEL_MAX_DN
    acc_hor_m_s2: float = 3.0  # MPC_ACC_HOR
    acc_up_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    acc_down_m_s2: float = 3.0  # MPC_ACC_DOWN_MAX
    xy_p: float = 0.95  # MPC_XY_P
    z_p: float = 1.0  # MPC_Z_P
    vel_tau_s: float = 0.25  # velocity loop response
    yaw_rate_max_rad_s: float = math.radians(60.0)  # MPC_YAWRAUTO_MAX
    yaw_p: float = 2.8  # MC_YAW_P


@dataclass(frozen=True, slots=True)
class Weather:
    gust_sigma_m_s2: float = 0.4  # spread of the unmodelled gust acceleration
    gust_tau_s: float = 2.0  # correlation time of gusts
    wind_e_m_s: float = 0.0  # mean wind: the air's velocity (towards), ENU
    wind_n_m_s: float = 0.0
    wind_gust_m_s: float = 0.0  # spread of the gusts' wind speed, per axis
    wind_gust_tau_s: float = 3.0
    drag_per_s: float = 0.0  # linear drag: acceleration per m/s of air speed (wind() sets it)


def wind(speed_m_s: float, from_deg: float, gust_m_s: float, gust_m_s2: float = 0.0,
         drag_per_s: float = 0.3) -> Weather:
    """A mean wind of ``speed_m_s`` blowing *from* compass bearing ``from_deg`` (meteorology's
    convention: 270 is a west wind, blowing towards the east), with gusts."""
    to = math.radians(from_deg + 180.0)
    return Weather(gust_sigma_m_s2=gust_m_s2, wind_e_m_s=speed_m_s * math.sin(to),
                   wind_n_m_s=speed_m_s * math.cos(to), wind_gust_m_s=gust_m_s,
                   drag_per_s=drag_per_s)


@dataclass(frozen=True, slots=True)
class BatterySpec:
    capacity_mah: float = 5000.0
    cells: int = 4
    hover_a: float = 14.0
    idle_armed_a: float = 2.0
    standby_a: float = 0.4


@dataclass(frozen=True, slots=True)
class State:
    e_m: float = 0.0
    n_m: float = 0.0
    u_m: float = 0.0
    ve_m_s: float = 0.0
    vn_m_s: float = 0.0
    vu_m_s: float = 0.0
    yaw_rad: float = 0.0  # ENU yaw
    yaw_rate_rad_s: float = 0.0
    gust_e_m_s2: float = 0.0
    gust_n_m_s2: float = 0.0
    wind_ge_m_s: float = 0.0  # the wind's gust component now
    wind_gn_m_s: float = 0.0
    used_mah: float = 0.0
    current_a: float = 0.0
    on_ground: bool = True


@dataclass(frozen=True, slots=True)
class Inputs:
    """What the flight controller asks for.  ``armed`` False means the motors are off.
    A ``None`` position axis is free; then the matching velocity (or 0) is tracked."""

    armed: bool = False
    e_m: float | None = None
    n_m: float | None = None
    u_m: float | None = None
    ve_m_s: float = 0.0
    vn_m_s: float = 0.0
    vu_m_s: float = 0.0
    yaw_rad: float | None = None
    yaw_rate_rad_s: float = 0.0


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def velocity_command(s: State, i: Inputs, lim: Limits) -> tuple[float, float, float]:
    """The position loop: P on position error plus feed-forward, clipped to the speed limits."""
    ve = i.ve_m_s + (lim.xy_p * (i.e_m - s.e_m) if i.e_m is not None else 0.0)
    vn = i.vn_m_s + (lim.xy_p * (i.n_m - s.n_m) if i.n_m is not None else 0.0)
    vu = i.vu_m_s + (lim.z_p * (i.u_m - s.u_m) if i.u_m is not None else 0.0)
    h = math.hypot(ve, vn)
    if h > lim.xy_vel_max_m_s:
        ve, vn = ve * lim.xy_vel_max_m_s / h, vn * lim.xy_vel_max_m_s / h
    return ve, vn, _clip(vu, -lim.z_vel_down_m_s, lim.z_vel_up_m_s)


def step(s: State, i: Inputs, dt: float, rng: random.Random, lim: Limits = Limits(),
         weather: Weather = Weather(), bat: BatterySpec = BatterySpec()) -> State:
    """Advance the vehicle by ``dt`` seconds."""
    # Gusts: an Ornstein-Uhlenbeck process, exact discretisation.
    a = math.exp(-dt / weather.gust_tau_s)
    k = weather.gust_sigma_m_s2 * math.sqrt(1.0 - a * a)
    ge = a * s.gust_e_m_s2 + k * rng.gauss(0.0, 1.0)
    gn = a * s.gust_n_m_s2 + k * rng.gauss(0.0, 1.0)
    wge, wgn = s.wind_ge_m_s, s.wind_gn_m_s
    if weather.wind_gust_m_s > 0.0:
        aw = math.exp(-dt / weather.wind_gust_tau_s)
        kw = weather.wind_gust_m_s * math.sqrt(1.0 - aw * aw)
        wge = aw * wge + kw * rng.gauss(0.0, 1.0)
        wgn = aw * wgn + kw * rng.gauss(0.0, 1.0)
    s = replace(s, wind_ge_m_s=wge, wind_gn_m_s=wgn)

    if not i.armed:
        # Motors off: on the ground it stays, in the air it falls.
        if s.on_ground:
            return replace(s, ve_m_s=0.0, vn_m_s=0.0, vu_m_s=0.0, yaw_rate_rad_s=0.0,
                           gust_e_m_s2=ge, gust_n_m_s2=gn, current_a=bat.standby_a,
                           used_mah=s.used_mah + bat.standby_a * dt / 3.6)
        vu = s.vu_m_s - G_M_S2 * dt
        u = s.u_m + vu * dt
        landed = u <= 0.0
        return replace(s, e_m=s.e_m + s.ve_m_s * dt, n_m=s.n_m + s.vn_m_s * dt,
                       u_m=0.0 if landed else u, vu_m_s=0.0 if landed else vu,
                       ve_m_s=0.0 if landed else s.ve_m_s, vn_m_s=0.0 if landed else s.vn_m_s,
                       on_ground=landed, gust_e_m_s2=ge, gust_n_m_s2=gn,
                       current_a=bat.standby_a, used_mah=s.used_mah + bat.standby_a * dt / 3.6)

    cve, cvn, cvu = velocity_command(s, i, lim)
    # Velocity loop: first-order response, acceleration-limited.
    ae = (cve - s.ve_m_s) / lim.vel_tau_s
    an = (cvn - s.vn_m_s) / lim.vel_tau_s
    ah = math.hypot(ae, an)
    if ah > lim.acc_hor_m_s2:
        ae, an = ae * lim.acc_hor_m_s2 / ah, an * lim.acc_hor_m_s2 / ah
    au = _clip((cvu - s.vu_m_s) / lim.vel_tau_s, -lim.acc_down_m_s2, lim.acc_up_m_s2)
    airborne = not s.on_ground or cvu > 0.05
    if airborne:
        ae += ge + weather.drag_per_s * (weather.wind_e_m_s + wge - s.ve_m_s)
        an += gn + weather.drag_per_s * (weather.wind_n_m_s + wgn - s.vn_m_s)
    ve = s.ve_m_s + ae * dt
    vn = s.vn_m_s + an * dt
    vu = s.vu_m_s + au * dt
    e = s.e_m + ve * dt
    n = s.n_m + vn * dt
    u = s.u_m + vu * dt
    on_ground = False
    if u <= 0.0:
        u, vu, on_ground = 0.0, 0.0, True
        ve = vn = 0.0
        e, n = s.e_m, s.n_m
    # Yaw: P on heading error (or a commanded rate), rate-limited.
    if i.yaw_rad is not None:
        yr = _clip(lim.yaw_p * _wrap(i.yaw_rad - s.yaw_rad), -lim.yaw_rate_max_rad_s,
                   lim.yaw_rate_max_rad_s)
    else:
        yr = _clip(i.yaw_rate_rad_s, -lim.yaw_rate_max_rad_s, lim.yaw_rate_max_rad_s)
    if on_ground:
        yr = 0.0
    current = bat.idle_armed_a if on_ground else bat.hover_a * (1.0 + 0.05 * math.hypot(ve, vn)
                                                                 + 0.1 * max(vu, 0.0))
    return State(e_m=e, n_m=n, u_m=u, ve_m_s=ve, vn_m_s=vn, vu_m_s=vu,
                 yaw_rad=_wrap(s.yaw_rad + yr * dt), yaw_rate_rad_s=yr,
                 gust_e_m_s2=ge, gust_n_m_s2=gn, wind_ge_m_s=wge, wind_gn_m_s=wgn,
                 used_mah=s.used_mah + current * dt / 3.6,
                 current_a=current, on_ground=on_ground)


def battery_remaining(s: State, bat: BatterySpec = BatterySpec()) -> float:
    """State of charge in [0, 1]."""
    return _clip(1.0 - s.used_mah / bat.capacity_mah, 0.0, 1.0)


def battery_voltage_v(s: State, bat: BatterySpec = BatterySpec()) -> float:
    """A LiPo's open-circuit curve, roughly linear from 4.2 V to 3.5 V per cell, minus sag."""
    soc = battery_remaining(s, bat)
    return bat.cells * (3.5 + 0.7 * soc) - 0.01 * s.current_a
