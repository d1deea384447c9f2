"""What a real field adds to the simulated camera's frames, each effect switchable.

:class:`Effects` says which are on (all of them in :data:`FIELD`, the simulator's default;
none in :data:`CLEAN`):

* ``distractors``: the world's :class:`~fleet.sim.world.Clutter` (tarps, jackets, straps,
  painted lines, lids), drawn on the ground in a disc's colour, fabric-shaded;
* ``shadow_bands``: the drone's own shadow (body, four arms, the faint discs of spinning
  propellers) cast by the sun onto the ground from the drone's height, soft by the sun's
  angular size; it darkens whatever lies there, discs included;
* ``motion_blur``: the light's blur plus the blur of the drone's own ground speed during the
  exposure (``exposure_s``), whichever is longer;
* ``jpeg_quality``: the frame goes through a JPEG encode/decode at that quality (None: off),
  as a camera streaming MJPEG gives it;
* ``yuyv``: the frame's colour at half the horizontal resolution (4:2:2), as a camera
  streaming uncompressed YUYV gives it (what ``fleet sim camera`` streams by default).

Pure numpy/cv2 on arrays the camera hands over; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from fleet.sim.world import Clutter

SUN_DIAMETER_RAD = 0.0093
ARM_ABOVE_CAMERA_M = 0.08  # the frame's arms sit above the downward camera
BODY_HALF_M = 0.11
ARM_M = 0.45
ARM_HALF_WIDTH_M = 0.018
PROP_RADIUS_M = 0.12
PROP_SHADOW = 0.3  # spinning blades block about this much of the sun


@dataclass(frozen=True)
class Effects:
    distractors: bool = True
    shadow_bands: bool = True
    motion_blur: bool = True
    jpeg_quality: int | None = 75
    exposure_s: float = 0.01
    yuyv: bool = False


FIELD = Effects()
CLEAN = Effects(distractors=False, shadow_bands=False, motion_blur=False, jpeg_quality=None)


def _cover(sd: np.ndarray, soft: np.ndarray | float) -> np.ndarray:
    return np.clip(0.5 + sd / soft, 0.0, 1.0)


def _rect_sd(u, v, half_len: float, half_wid: float):
    return np.minimum(half_len - np.abs(u), half_wid - np.abs(v))


def clutter_cover(c: Clutter, pe: np.ndarray, pn: np.ndarray, foot: np.ndarray) -> np.ndarray:
    """Coverage (0..1) of one clutter item at ground points offset (pe, pn) from its centre."""
    cs, sn = math.cos(c.yaw_rad), math.sin(c.yaw_rad)
    u, v = pe * cs + pn * sn, pn * cs - pe * sn  # along and across the item
    if c.kind == "lid":
        return _cover(c.length_m / 2 - np.hypot(u, v), foot)
    sd = _rect_sd(u, v, c.length_m / 2, c.width_m / 2)
    if c.kind == "jacket":  # a body and two sleeves, splayed out from the shoulders
        for side in (-1.0, 1.0):
            a = side * 0.6
            su, sv = u - 0.2 * c.length_m, v - side * (c.width_m / 2 + 0.12)
            ru, rv = su * math.cos(a) + sv * math.sin(a), sv * math.cos(a) - su * math.sin(a)
            sd = np.maximum(sd, _rect_sd(ru, rv, 0.5 * c.length_m / 2 + 0.12, 0.07))
    return _cover(sd, foot)


def fabric_bgr(c: Clutter, base_bgr: tuple[float, float, float]) -> np.ndarray:
    """The item's colour: its disc colour, a little lighter or darker per item (deterministic)."""
    k = math.sin(c.e_m * 12.9898 + c.n_m * 78.233) * 43758.5453
    return np.array(base_bgr, np.float32) * np.float32(0.92 + 0.16 * (k - math.floor(k)))


def drone_shadow_reach_m(u_m: float, sun_elevation_rad: float) -> float:
    """How far from the point under the drone its shadow falls (away from the sun)."""
    return (u_m + ARM_ABOVE_CAMERA_M) / math.tan(sun_elevation_rad)


def drone_shadow_cover(qx: np.ndarray, qy: np.ndarray, soft: float) -> np.ndarray:
    """Shadow coverage at points whose sun ray passes the drone's arm plane at body-frame
    (qx right, qy forward) metres from the drone's centre (an X frame)."""
    solid = _cover(np.minimum(BODY_HALF_M - np.abs(qx), BODY_HALF_M - np.abs(qy)), soft)
    props = np.zeros_like(qx)
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        ax, ay = ARM_M * math.cos(a), ARM_M * math.sin(a)
        t = np.clip((qx * ax + qy * ay) / (ARM_M * ARM_M), 0.0, 1.0)
        seg = np.hypot(qx - t * ax, qy - t * ay)
        solid = np.maximum(solid, _cover(ARM_HALF_WIDTH_M - seg, soft))
        props = np.maximum(props, _cover(PROP_RADIUS_M - np.hypot(qx - ax, qy - ay), soft))
    return np.maximum(solid, PROP_SHADOW * props)


def velocity_blur(light_blur_px: float, light_angle_rad: float, speed_px: float,
                  speed_angle_rad: float) -> tuple[float, float]:
    """The longer of the light's blur and the drone's own motion blur, with its direction."""
    if speed_px > light_blur_px:
        return speed_px, speed_angle_rad
    return light_blur_px, light_angle_rad


def yuyv(image: np.ndarray) -> np.ndarray:
    """The frame after YUYV (4:2:2): each pair of pixels in a row shares its colour."""
    ycc = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb)
    w = ycc.shape[1] - ycc.shape[1] % 2
    pair = ycc[:, :w, 1:].reshape(ycc.shape[0], w // 2, 2, 2).mean(axis=2, dtype=np.float32)
    ycc[:, :w, 1:] = np.repeat(pair, 2, axis=1).round().astype(np.uint8)
    return cv2.cvtColor(ycc, cv2.COLOR_YCrCb2BGR)


def compress(image: np.ndarray, quality: int) -> np.ndarray:
    """The frame after a JPEG round trip at ``quality`` (1..100), as a camera stream gives it."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"JPEG encoding failed at quality {quality}")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)
