"""Pure sensor models for the simulated vehicle: GPS (noise, rate, fix), the estimator's
local position (a wandering bias plus noise), and the downward LiDAR.  Each takes the true state and a seeded RNG."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from fleet.sim.physics import State


@dataclass(frozen=True, slots=True)
class GpsSpec:
    rate_hz: float = 5.0
    sigma_h_m: float = 0.5  # horizontal error spread (a u-blox M8N without RTK)
    sigma_v_m: float = 0.8
    tau_s: float = 30.0  # GPS error wanders slowly
    satellites: int = 14


@dataclass(frozen=True, slots=True)
class EstimatorSpec:
    """The error of EKF2's position on GPS without RTK: a bias that wanders slowly (the GPS's
    own, about a metre horizontally) plus a faster wander of centimetres.  EKF2 integrates the
    IMU and folds each GPS fix in through a small gain, so the GPS's wander reaches the
    estimate low-passed (``bias_smooth_s``): smooth over a second, not in Brownian steps.
    Seeded by the vehicle's RNG.  docs/worker.md, "The estimate", has the numbers."""

    bias_sigma_h_m: float = 0.7  # per axis: about 1 m RMS horizontally
    bias_sigma_v_m: float = 0.3  # baro drift
    bias_tau_s: float = 60.0
    bias_smooth_s: float = 4.0  # how slowly the GPS's wander reaches the estimate
    noise_sigma_m: float = 0.02
    noise_tau_s: float = 1.5


@dataclass(frozen=True, slots=True)
class LidarSpec:
    rate_hz: float = 10.0
    sigma_m: float = 0.02  # a LIDAR-Lite v3: about 2.5 cm
    min_m: float = 0.05
    max_m: float = 40.0


@dataclass(frozen=True, slots=True)
class Error3:
    """A slowly wandering error (Ornstein-Uhlenbeck) on three axes."""

    e: float = 0.0
    n: float = 0.0
    u: float = 0.0

    @classmethod
    def stationary(cls, sigma_h: float, sigma_v: float, rng: random.Random) -> "Error3":
        """A draw from the process's steady state (a GPS error is already there at boot)."""
        return cls(rng.gauss(0, sigma_h), rng.gauss(0, sigma_h), rng.gauss(0, sigma_v))

    def plus(self, other: "Error3") -> "Error3":
        return Error3(self.e + other.e, self.n + other.n, self.u + other.u)

    def toward(self, other: "Error3", frac: float) -> "Error3":
        """A first-order low-pass step: ``frac`` of the way to ``other``."""
        return Error3(self.e + frac * (other.e - self.e), self.n + frac * (other.n - self.n),
                      self.u + frac * (other.u - self.u))

    def step(self, dt: float, tau_s: float, sigma_h: float, sigma_v: float,
             rng: random.Random) -> "Error3":
        a = math.exp(-dt / tau_s)
        k = math.sqrt(1.0 - a * a)
        return Error3(a * self.e + sigma_h * k * rng.gauss(0, 1),
                      a * self.n + sigma_h * k * rng.gauss(0, 1),
                      a * self.u + sigma_v * k * rng.gauss(0, 1))


def lidar_range_m(s: State, rng: random.Random, spec: LidarSpec = LidarSpec(),
                  ground_u_m: float = 0.0) -> float:
    """Distance to the ground below, seen through the tilt of a point-mass (none), with noise."""
    d = s.u_m - ground_u_m + 0.1 + rng.gauss(0.0, spec.sigma_m)  # mounted 10 cm above the feet
    return min(max(d, spec.min_m), spec.max_m)
