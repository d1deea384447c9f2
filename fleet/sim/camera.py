"""The simulated downward camera: what a drone sees from its pose over a :class:`World`.

The lens (``lens=``) is any of :mod:`fleet.sim.lens`: by default the exact inverse of the paper's
pixel-to-ground model ``model`` (DESIGN.md section 7: a ray whose angle off the optical axis has
tangent ``t`` lands at radial offset ``r`` with ``a r^2 + b r = 100 h_c t``); the simulator's field
passes a real, distorted lens that the localiser only knows through a fit.  With the paper's
coefficients at 640x480 the field of view is about 131 x 115 degrees (145 diagonal).

Per frame: one ``cv2.remap`` of a precomputed ground tile, the drop zones, the field's clutter,
shadows of discs and their stands, the stands, the discs (anti-aliased by their signed
distance), the drone's own shadow, glints, light, vignette, motion blur, noise, JPEG
(:mod:`fleet.sim.camera_field`; ``effects=`` switches each of them).  Ray directions are
precomputed per camera; everything is vectorised.  The ground truth (pixel centres, radii and
areas of discs, drop zone corners, clutter, the drone's shadow) comes with every frame.  Pure: takes a pose, a world and a light, returns arrays and records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import msgspec
import numpy as np

from fleet.sim import camera_field, texture, texture_light
from fleet.sim.camera_field import FIELD, Effects
from fleet.sim.texture_light import Light
from fleet.sim.world import Clutter, Disc, DropZone, World
from fleet.vision.model import GroundModel, enu_to_body

DISC_BGR: dict[str, tuple[float, float, float]] = {
    "red": (40.0, 38.0, 196.0),
    "green": (58.0, 168.0, 38.0),
    "blue": (190.0, 92.0, 24.0),
    "yellow": (28.0, 200.0, 226.0),
    "orange": (22.0, 118.0, 240.0),
}
ZONE_BGR = (150.0, 52.0, 128.0)  # a purple tarp, unlike any disc colour
STAND_BGR = (112.0, 112.0, 118.0)
STAND_RADIUS_M = 0.015
DISC_THICKNESS_M = 0.02


@dataclass(frozen=True)
class Pose:
    """Camera pose: ENU position (``u_m`` is the height above the ground) and ENU yaw."""

    e_m: float
    n_m: float
    u_m: float
    yaw_rad: float = 0.0


class DiscTruth(msgspec.Struct, frozen=True):
    """Where a disc is and how it appears; ``visible`` means wholly inside the frame."""

    id: int
    color: str
    e_m: float
    n_m: float
    u_m: float
    x_px: float | None
    y_px: float | None
    radius_px: float  # equivalent radius, sqrt(area / pi)
    area_px: float
    visible: bool


class ZoneTruth(msgspec.Struct, frozen=True):
    name: str
    corners_px: list[tuple[float, float] | None]  # SW, SE, NE, NW corners; None beyond the lens
    visible: bool


class ClutterTruth(msgspec.Struct, frozen=True):
    kind: str
    color: str
    x_px: float  # the item's centre (it may reach well beyond)
    y_px: float
    area_px: float


class FrameTruth(msgspec.Struct, frozen=True):
    e_m: float
    n_m: float
    u_m: float
    yaw_rad: float
    discs: list[DiscTruth]
    zones: list[ZoneTruth]
    clutter: list[ClutterTruth] = []
    shadow_px: float = 0.0  # pixels in the drone's own shadow (summed coverage)


def project(model, cx: float, cy: float, pose: Pose, e_m, n_m, u_m):
    """Pixel coordinates (x, y) of ENU points (arrays) through ``model`` (any lens of
    :mod:`fleet.sim.lens`); NaN where a point is not below the camera or beyond the lens."""
    e_m, n_m, u_m = (np.asarray(v, dtype=np.float64) for v in (e_m, n_m, u_m))
    x_right, y_fwd = enu_to_body(e_m - pose.e_m, n_m - pose.n_m, pose.yaw_rad)
    height = pose.u_m - u_m
    dist = np.hypot(x_right, y_fwd)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan = np.where(height > 0, dist / height, np.nan)
        r = model.radius_px(tan)
        scale = np.where(dist > 0, r / dist, 0.0)
    return cx + scale * x_right, cy - scale * y_fwd


@dataclass(frozen=True)
class Frame:
    image: np.ndarray  # H x W x 3 uint8 BGR
    truth: FrameTruth


class Camera:
    """A downward camera; build once, call :meth:`render` per frame.  ``model`` is the paper's
    model the lens is described by (``GroundModel()`` by default); ``lens`` the lens that draws
    (``model`` itself, exact, by default); ``effects`` what of a real field it draws
    (:data:`~fleet.sim.camera_field.FIELD`, everything, by default)."""

    def __init__(self, width_px: int = 640, height_px: int = 480,
                 model: GroundModel | None = None, texture_seed: int = 0, lens=None,
                 effects: Effects = FIELD) -> None:
        self.width_px, self.height_px = width_px, height_px
        self.model = model or GroundModel()
        self.lens = lens or self.model
        self.effects = effects
        self.cx, self.cy = (width_px - 1) / 2.0, (height_px - 1) / 2.0
        y, x = np.mgrid[0:height_px, 0:width_px].astype(np.float64)
        dx, dy = x - self.cx, y - self.cy
        r = np.hypot(dx, dy)
        tan = self.lens.tan_angle(r)
        self._k0 = float(self.lens.dtan_dr(0.0))  # ground metres per pixel per metre, centre
        k = np.divide(tan, r, out=np.full_like(r, self._k0), where=r > 0)
        self._kx = (k * dx).astype(np.float32)  # body x (right) per metre of height
        self._ky = (-k * dy).astype(np.float32)  # body y (forward) per metre of height
        # ground size of one pixel per metre of height (radial and tangential mean)
        self._foot = np.sqrt(self.lens.dtan_dr(r) * k).astype(np.float32)
        self._ground = texture.ground_tile(texture_seed)
        self._noise = texture.noise_bank(texture_seed)
        self._vig = texture_light.vignette(height_px, width_px)

    # -- geometry -------------------------------------------------------------------------
    def project(self, pose: Pose, e_m, n_m, u_m):
        """Pixel coordinates (x, y) of ENU points; NaN where a point is not below the camera."""
        return project(self.lens, self.cx, self.cy, pose, e_m, n_m, u_m)

    def _rays(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        theta = math.pi / 2 - pose.yaw_rad
        c, s = np.float32(math.cos(theta)), np.float32(math.sin(theta))
        return self._kx * c + self._ky * s, self._ky * c - self._kx * s

    def _box(self, pose: Pose, e_m: float, n_m: float, u_m: float, radius_m: float):
        """Clipped pixel box (y0, y1, x0, x1) around a horizontal circle, or None."""
        a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        xs, ys = self.project(pose, e_m + radius_m * np.cos(a), n_m + radius_m * np.sin(a),
                              np.full_like(a, u_m))
        if not np.all(np.isfinite(xs)):
            return None
        x0, x1 = max(0, int(xs.min()) - 2), min(self.width_px, int(xs.max()) + 3)
        y0, y1 = max(0, int(ys.min()) - 2), min(self.height_px, int(ys.max()) + 3)
        return (y0, y1, x0, x1) if x0 < x1 and y0 < y1 else None

    # -- rendering ------------------------------------------------------------------------
    def render(self, pose: Pose, world: World, light: Light = Light(),
               rng: np.random.Generator | int | None = 0,
               velocity_m_s: tuple[float, float] | None = None,
               effects: Effects | None = None) -> Frame:
        """Render one frame.  ``rng`` (a Generator or a seed) drives noise and glints only;
        ``velocity_m_s`` (ENU east, north) is the drone's ground speed, for motion blur;
        ``effects`` overrides the camera's own for this frame."""
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        fx = effects or self.effects
        h = pose.u_m
        ge, gn = self._rays(pose)
        ground_e = pose.e_m + h * ge
        ground_n = pose.n_m + h * gn
        tile = texture.GROUND_TILE
        mx = np.mod(ground_e / texture.GROUND_M_PX, tile).astype(np.float32)
        my = np.mod(-ground_n / texture.GROUND_M_PX, tile).astype(np.float32)
        img = cv2.remap(self._ground, mx, my, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_WRAP).astype(np.float32)
        foot = self._foot * np.float32(h)
        for zone in world.zones:
            self._draw_zone(img, zone, ground_e, ground_n, foot)
        clutter = [t for c in (world.clutter if fx.distractors else ())
                   if (t := self._draw_clutter(img, pose, c, ge, gn)) is not None]
        discs = sorted((d for d in world.discs if d.held_by is None), key=lambda d: d.u_m)
        for disc in discs:
            self._draw_shadow(img, pose, disc, light, ge, gn)
        truths = [self._draw_disc(img, pose, disc, ge, gn) for disc in discs]
        shadow_px = self._draw_drone_shadow(img, pose, light, ge, gn) if fx.shadow_bands else 0.0
        self._glints(img, rng, light, truths)
        out = texture_light.finish(img, self._blurred(light, pose, velocity_m_s, fx),
                                   texture_light.channel_gains(light), self._vig,
                                   texture.noise_window(self._noise, rng, self.height_px,
                                                        self.width_px))
        if fx.yuyv:
            out = camera_field.yuyv(out)
        if fx.jpeg_quality is not None:
            out = camera_field.compress(out, fx.jpeg_quality)
        zones = [self._zone_truth(pose, z) for z in world.zones]
        return Frame(out, FrameTruth(pose.e_m, pose.n_m, pose.u_m, pose.yaw_rad, truths, zones,
                                     clutter, round(shadow_px, 1)))

    def _blurred(self, light: Light, pose: Pose, velocity_m_s, fx: Effects) -> Light:
        """The light with the blur this frame gets (none with motion blur off)."""
        if not fx.motion_blur:
            return replace(light, blur_px=0.0) if light.blur_px else light
        if velocity_m_s is None:
            return light
        xr, yf = enu_to_body(velocity_m_s[0], velocity_m_s[1], pose.yaw_rad)
        speed_px = math.hypot(xr, yf) * fx.exposure_s / (max(pose.u_m, 0.05) * self._k0)
        length, angle = camera_field.velocity_blur(light.blur_px, light.blur_angle_rad, speed_px,
                                                   math.atan2(-yf, xr))
        return replace(light, blur_px=length, blur_angle_rad=angle)

    def _draw_clutter(self, img, pose: Pose, c: Clutter, ge, gn) -> ClutterTruth | None:
        box = self._box(pose, c.e_m, c.n_m, 0.0, math.hypot(c.length_m, c.width_m) / 2 + 0.05)
        if box is None:
            return None
        y0, y1, x0, x1 = box
        pe = pose.e_m + pose.u_m * ge[y0:y1, x0:x1] - c.e_m
        pn = pose.n_m + pose.u_m * gn[y0:y1, x0:x1] - c.n_m
        cov = camera_field.clutter_cover(c, pe, pn, self._foot[y0:y1, x0:x1] * pose.u_m)
        area = float(cov.sum())
        if area <= 0:
            return None
        patch = img[y0:y1, x0:x1]
        lum = patch.mean(axis=2, keepdims=True) * np.float32(1.0 / 80.0)
        colour = camera_field.fabric_bgr(c, DISC_BGR.get(c.color, (200.0, 200.0, 200.0)))
        cc = cov[..., None]
        patch *= 1.0 - cc
        patch += colour * (0.9 + 0.1 * lum) * cc
        x, y = self.project(pose, [c.e_m], [c.n_m], [0.0])
        return ClutterTruth(c.kind, c.color, float(x[0]), float(y[0]), round(area, 1))

    def _draw_drone_shadow(self, img, pose: Pose, light: Light, ge, gn) -> float:
        """The drone's own shadow on the ground (camera_field); returns its summed coverage."""
        reach = camera_field.drone_shadow_reach_m(pose.u_m, light.sun_elevation_rad)
        ce = pose.e_m - reach * math.cos(light.sun_azimuth_rad)
        cn = pose.n_m - reach * math.sin(light.sun_azimuth_rad)
        box = self._box(pose, ce, cn, 0.0, camera_field.ARM_M + camera_field.PROP_RADIUS_M + 0.05)
        if box is None:
            return 0.0
        y0, y1, x0, x1 = box
        # where each ground point's ray to the sun crosses the drone's arm plane
        qe = pose.u_m * ge[y0:y1, x0:x1] - (ce - pose.e_m)
        qn = pose.u_m * gn[y0:y1, x0:x1] - (cn - pose.n_m)
        qx, qy = enu_to_body(qe, qn, pose.yaw_rad)
        soft = 0.01 + (pose.u_m + camera_field.ARM_ABOVE_CAMERA_M) * camera_field.SUN_DIAMETER_RAD
        cov = camera_field.drone_shadow_cover(qx, qy, soft)
        img[y0:y1, x0:x1] *= (1.0 - light.shadow_strength * cov)[..., None]
        return float(cov.sum())

    def _draw_zone(self, img, zone: DropZone, ground_e, ground_n, foot) -> None:
        sd = np.minimum(zone.width_m / 2 - np.abs(ground_e - zone.e_m),
                        zone.length_m / 2 - np.abs(ground_n - zone.n_m))
        cov = np.clip(0.5 + sd / foot, 0.0, 1.0)
        if not cov.any():
            return
        lum = img.mean(axis=2, keepdims=True) * np.float32(1.0 / 80.0)
        tarp = np.array(ZONE_BGR, np.float32) * (0.8 + 0.2 * lum)
        c = cov[..., None]
        img *= 1.0 - c
        img += tarp * c

    def _draw_shadow(self, img, pose: Pose, disc: Disc, light: Light, ge, gn) -> None:
        reach = (disc.u_m + DISC_THICKNESS_M) / math.tan(light.sun_elevation_rad)
        se = disc.e_m - reach * math.cos(light.sun_azimuth_rad)
        sn = disc.n_m - reach * math.sin(light.sun_azimuth_rad)
        box = self._box(pose, (se + disc.e_m) / 2, (sn + disc.n_m) / 2, 0.0,
                        disc.radius_m + reach / 2 + 0.02)
        if box is None:
            return
        y0, y1, x0, x1 = box
        pe = pose.e_m + pose.u_m * ge[y0:y1, x0:x1] - disc.e_m
        pn = pose.n_m + pose.u_m * gn[y0:y1, x0:x1] - disc.n_m
        soft = 0.02 + 0.05 * reach  # penumbra grows with distance to the caster
        dist = np.hypot(pe - (se - disc.e_m), pn - (sn - disc.n_m))
        cov = np.clip(0.5 + (disc.radius_m - dist) / soft, 0.0, 1.0)
        if disc.u_m > 0:  # the stand's shadow: a segment from its foot to the disc's shadow
            ve, vn = se - disc.e_m, sn - disc.n_m
            t = np.clip((pe * ve + pn * vn) / max(ve * ve + vn * vn, 1e-9), 0.0, 1.0)
            seg = np.hypot(pe - t * ve, pn - t * vn)
            cov = np.maximum(cov, np.clip(0.5 + (STAND_RADIUS_M - seg) / soft, 0.0, 1.0))
        img[y0:y1, x0:x1] *= (1.0 - light.shadow_strength * cov)[..., None]

    def _draw_disc(self, img, pose: Pose, disc: Disc, ge, gn) -> DiscTruth:
        height = pose.u_m - disc.u_m
        cx, cy = self.project(pose, np.array([disc.e_m]), np.array([disc.n_m]),
                              np.array([disc.u_m]))
        box = self._box(pose, disc.e_m, disc.n_m, disc.u_m, disc.radius_m) if height > 0.05 else None
        if box is None:
            return DiscTruth(disc.id, disc.color, disc.e_m, disc.n_m, disc.u_m, None, None, 0.0,
                             0.0, False)
        y0, y1, x0, x1 = box
        if disc.u_m > 0:
            self._draw_stand(img, pose, disc, box, ge, gn)
        de = pose.e_m + height * ge[y0:y1, x0:x1] - disc.e_m
        dn = pose.n_m + height * gn[y0:y1, x0:x1] - disc.n_m
        dist = np.hypot(de, dn)
        cov = np.clip(0.5 + (disc.radius_m - dist) / (self._foot[y0:y1, x0:x1] * height), 0.0, 1.0)
        shade = 1.0 - 0.12 * (dist / disc.radius_m) ** 2  # slightly convex, painted top
        colour = np.array(DISC_BGR.get(disc.color, (200.0, 200.0, 200.0)), np.float32)
        c = cov[..., None]
        patch = img[y0:y1, x0:x1]
        patch *= 1.0 - c
        patch += colour * (shade[..., None] * c)
        area = float(cov.sum())
        in_frame = (x0 > 0 and y0 > 0 and x1 < self.width_px and y1 < self.height_px)
        visible = bool(area > 0 and 0 <= cx[0] < self.width_px and 0 <= cy[0] < self.height_px)
        return DiscTruth(disc.id, disc.color, disc.e_m, disc.n_m, disc.u_m,
                         float(cx[0]), float(cy[0]), math.sqrt(area / math.pi), area,
                         bool(visible and in_frame))

    def _draw_stand(self, img, pose: Pose, disc: Disc, box, ge, gn) -> None:
        """A vertical pole under the disc, seen where the rays pass within its radius."""
        foot_box = self._box(pose, disc.e_m, disc.n_m, 0.0, STAND_RADIUS_M * 4)
        if foot_box is None:
            return
        y0, y1 = min(box[0], foot_box[0]), max(box[1], foot_box[1])
        x0, x1 = min(box[2], foot_box[2]), max(box[3], foot_box[3])
        ue, un = ge[y0:y1, x0:x1], gn[y0:y1, x0:x1]
        oe, on = disc.e_m - pose.e_m, disc.n_m - pose.n_m
        g2 = np.maximum(ue * ue + un * un, 1e-9)
        t = (oe * ue + on * un) / g2  # ray parameter = drop below the camera at closest approach
        miss = np.hypot(oe - t * ue, on - t * un)
        z = pose.u_m - t
        hit = (miss < STAND_RADIUS_M) & (z > 0) & (z < disc.u_m)
        patch = img[y0:y1, x0:x1]
        patch[hit] = np.array(STAND_BGR, np.float32)

    def _glints(self, img, rng: np.random.Generator, light: Light, truths: list[DiscTruth]):
        """Sun glints: half on visible discs (glossy paint), the rest anywhere."""
        on_disc = [t for t in truths if t.visible]
        for i in range(light.glints):
            if on_disc and i % 2 == 0:
                t = on_disc[int(rng.integers(len(on_disc)))]
                jx, jy = rng.uniform(-0.6, 0.6, 2) * (t.radius_px or 1.0)
                x, y = t.x_px + jx, t.y_px + jy
                size = min(light.glint_px, 0.25 * t.radius_px)  # a highlight, not a cover
            else:
                x, y = rng.uniform(0, self.width_px), rng.uniform(0, self.height_px)
                size = light.glint_px
            texture_light.add_glint(img, x, y, size * rng.uniform(0.6, 1.4), 420.0)

    def _zone_truth(self, pose: Pose, zone: DropZone) -> ZoneTruth:
        hw, hl = zone.width_m / 2, zone.length_m / 2
        ce = np.array([zone.e_m - hw, zone.e_m + hw, zone.e_m + hw, zone.e_m - hw])
        cn = np.array([zone.n_m - hl, zone.n_m - hl, zone.n_m + hl, zone.n_m + hl])
        xs, ys = self.project(pose, ce, cn, np.zeros(4))
        corners = [None if not np.isfinite(x) else (float(x), float(y)) for x, y in zip(xs, ys)]
        inside = all(c is not None and 0 <= c[0] < self.width_px and 0 <= c[1] < self.height_px
                     for c in corners)
        return ZoneTruth(zone.name, corners, inside)
