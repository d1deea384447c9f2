"""Light and sensor effects of the simulated camera, applied to a float32 BGR frame in place.

``Light`` describes one lighting condition: overall brightness, colour temperature, the sun's
direction (for shadows), specular glints, sensor noise and motion blur.  The functions here are
pure numpy/cv2 on arrays the camera hands them; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Light:
    brightness: float = 1.0  # multiplies every channel
    temperature_k: float = 5500.0  # < 5500 warmer (redder), > 5500 cooler (bluer)
    sun_azimuth_rad: float = 0.8  # ENU direction towards the sun, counter-clockwise from east
    sun_elevation_rad: float = 0.9
    shadow_strength: float = 0.45  # fraction of light removed in full shadow
    glints: int = 2  # specular glints per frame
    glint_px: float = 2.5  # glint size (Gaussian sigma, pixels)
    noise_sigma: float = 2.5  # sensor noise, 8-bit levels
    blur_px: float = 0.0  # motion blur length in pixels
    blur_angle_rad: float = 0.0  # motion blur direction in the image


def channel_gains(light: Light) -> np.ndarray:
    """BGR gains for brightness and colour temperature (a smooth approximation of a white balance
    error: warm light boosts red and cuts blue, cool light the reverse)."""
    k = math.log(light.temperature_k / 5500.0)
    gains = np.array([math.exp(0.45 * k), math.exp(0.04 * k), math.exp(-0.35 * k)], np.float32)
    return gains * np.float32(light.brightness)


def vignette(height: int, width: int, strength: float = 0.22) -> np.ndarray:
    """Wide-lens light falloff, 1 at the centre, ``1 - strength`` at the corners; H x W x 1."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    cx, cy = (width - 1) / 2, (height - 1) / 2
    r2 = ((x - cx) ** 2 + (y - cy) ** 2) / (cx * cx + cy * cy)
    return (1.0 - strength * r2)[..., None].astype(np.float32)


def add_glint(img: np.ndarray, x_px: float, y_px: float, sigma_px: float, level: float) -> None:
    """Add a white Gaussian highlight (saturating after clipping) centred at (x, y)."""
    h, w = img.shape[:2]
    r = int(math.ceil(3 * sigma_px))
    x0, x1 = max(0, int(x_px) - r), min(w, int(x_px) + r + 1)
    y0, y1 = max(0, int(y_px) - r), min(h, int(y_px) + r + 1)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    blob = np.exp(-((xx - x_px) ** 2 + (yy - y_px) ** 2) / (2 * sigma_px * sigma_px))
    img[y0:y1, x0:x1] += (level * blob)[..., None]


def motion_blur(img: np.ndarray, length_px: float, angle_rad: float) -> np.ndarray:
    """Blur along a line of ``length_px`` pixels at ``angle_rad`` (image x right, y down)."""
    if length_px < 1.0:
        return img
    size = int(math.ceil(length_px)) | 1
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    dx, dy = math.cos(angle_rad), math.sin(angle_rad)
    for t in np.linspace(-length_px / 2, length_px / 2, 4 * size):
        kernel[int(round(c + t * dy)), int(round(c + t * dx))] = 1.0
    kernel /= kernel.sum()
    return cv2.filter2D(img, -1, kernel, borderType=cv2.BORDER_REFLECT)


def finish(img: np.ndarray, light: Light, gains: np.ndarray, vig: np.ndarray,
           noise: np.ndarray) -> np.ndarray:
    """Light gains, vignette, blur, noise and 8-bit quantisation; returns uint8 BGR."""
    img *= gains
    img *= vig
    img = motion_blur(img, light.blur_px, light.blur_angle_rad)
    if light.noise_sigma > 0:
        img += noise * np.float32(light.noise_sigma)
    np.clip(img, 0.0, 255.0, out=img)
    img += 0.5
    return img.astype(np.uint8)
