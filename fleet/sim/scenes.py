"""Seeded random scenes for the vision tests, the benchmarks and ``fleet vision render``.

A scene is a world (one disc of each colour, sometimes on 0.3 m stands, sometimes a drop zone,
optionally clutter of the discs' colours in view), a camera pose between the altitudes asked
for, and a light.  Discs are placed by choosing pixel positions in the image (apart from each
other) and casting them to the ground through the camera's lens, so they are in view.  Pure and
seeded: the same seed gives the same scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.sim import clutter as sim_clutter
from fleet.sim.camera import Camera, Pose
from fleet.sim.texture_light import Light
from fleet.sim.world import COLORS, Disc, DropZone, World
from fleet.vision.model import body_to_enu

STAND_M = 0.3


@dataclass(frozen=True)
class Scene:
    world: World
    pose: Pose
    light: Light
    object_height_m: float  # height of the discs' tops (0 or the stand height)


def random_light(rng: np.random.Generator) -> Light:
    """A lighting condition: dim to bright, warm to cool, any sun, some glints and blur."""
    return Light(
        brightness=float(rng.uniform(0.65, 1.35)),
        temperature_k=float(rng.uniform(3500.0, 8000.0)),
        sun_azimuth_rad=float(rng.uniform(0, 2 * math.pi)),
        sun_elevation_rad=float(rng.uniform(0.6, 1.3)),
        shadow_strength=float(rng.uniform(0.3, 0.6)),
        glints=int(rng.integers(0, 5)),
        noise_sigma=float(rng.uniform(1.5, 3.5)),
        blur_px=float(rng.choice([0.0, 0.0, rng.uniform(1.0, 4.0)])),
        blur_angle_rad=float(rng.uniform(0, math.pi)),
    )


def jitter(light: Light, rng: np.random.Generator) -> Light:
    """The same light a moment later: brightness within 5 %, new glints, blur and sun glints."""
    return Light(
        brightness=light.brightness * float(rng.uniform(0.95, 1.05)),
        temperature_k=light.temperature_k * float(rng.uniform(0.98, 1.02)),
        sun_azimuth_rad=light.sun_azimuth_rad, sun_elevation_rad=light.sun_elevation_rad,
        shadow_strength=light.shadow_strength, glints=int(rng.integers(0, 5)),
        noise_sigma=light.noise_sigma,
        blur_px=float(rng.choice([0.0, 0.0, rng.uniform(1.0, 3.0)])),
        blur_angle_rad=float(rng.uniform(0, math.pi)))


def random_scene(rng: np.random.Generator, camera: Camera, alt_m: tuple[float, float] = (1.0, 4.0),
                 light: Light | None = None, colors: tuple[str, ...] = COLORS,
                 margin_px: float = 60.0, zone_chance: float = 0.3, clutter: int = 0) -> Scene:
    """One disc per colour in view of a drone at a random pose between the altitudes given, and
    ``clutter`` items (:mod:`fleet.sim.clutter`) around them, clear of the discs."""
    stand = STAND_M if rng.random() < 0.5 else 0.0
    pose = Pose(float(rng.uniform(-20, 20)), float(rng.uniform(-20, 20)),
                float(rng.uniform(*alt_m)), float(rng.uniform(-math.pi, math.pi)))
    w, h = camera.width_px, camera.height_px
    spots: list[tuple[float, float]] = []
    discs = []
    for i, color in enumerate(colors):
        for _ in range(200):
            x = rng.uniform(margin_px, w - margin_px)
            y = rng.uniform(margin_px, h - margin_px)
            if all(math.hypot(x - sx, y - sy) > 2.5 * margin_px for sx, sy in spots):
                break
        spots.append((x, y))
        dx, dy = x - camera.cx, y - camera.cy
        r = math.hypot(dx, dy)
        d = float(camera.lens.tan_angle(r)) * (pose.u_m - stand) if r > 0 else 0.0
        xr, yf = (d * dx / r, -d * dy / r) if r > 0 else (0.0, 0.0)
        de, dn = body_to_enu(xr, yf, pose.yaw_rad)
        discs.append(Disc(i, color, pose.e_m + de, pose.n_m + dn, stand))
    zones = []
    if rng.random() < zone_chance:
        ang = rng.uniform(0, 2 * math.pi)
        reach = float(camera.model.distance_m(200.0, pose.u_m))
        zones.append(DropZone("zone", pose.e_m + reach * math.cos(ang),
                              pose.n_m + reach * math.sin(ang), 3.0, 3.0))
    items = []
    if clutter:
        reach = float(camera.lens.tan_angle(min(camera.cx, camera.cy))) * pose.u_m
        items = sim_clutter.scatter(rng, (pose.e_m - reach, pose.n_m - reach, pose.e_m + reach,
                                          pose.n_m + reach), clutter,
                                    [(d.e_m, d.n_m) for d in discs], clear_m=0.4)
    return Scene(World(discs=discs, zones=zones, clutter=items), pose, light or random_light(rng),
                 stand)
