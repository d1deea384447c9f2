"""Procedural textures for the simulated downward camera, made once and reused every frame.

* the ground: one periodic uint8 tile (2 cm texels, 40.96 m period) of grass with blade streaks
  and soil patches, sampled per frame with a single ``cv2.remap``;
* a sensor-noise bank: a periodic tile of Gaussian noise from which every frame takes a shifted
  window, so per-frame noise costs one slice and an add.

Seeded, cached per seed.  Pure numpy/cv2, no I/O.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

GRASS_BGR = (52.0, 118.0, 78.0)
GRASS_DARK_BGR = (38.0, 84.0, 52.0)
SOIL_BGR = (70.0, 98.0, 128.0)
SOIL_DARK_BGR = (52.0, 72.0, 96.0)

GROUND_M_PX = 0.02  # metres per texel
GROUND_TILE = 2048  # texels; period 40.96 m
NOISE_TILE = 1024


def _periodic_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Smooth periodic noise in about -1..1: a random ``cells`` grid upsampled with wrap-around."""
    coarse = rng.standard_normal((cells, cells)).astype(np.float32)
    pad = 2
    padded = np.pad(coarse, pad, mode="wrap")
    scale = size / cells
    big = cv2.resize(padded, (int(round((cells + 2 * pad) * scale)),) * 2,
                     interpolation=cv2.INTER_CUBIC)
    off = int(round(pad * scale))
    return big[off:off + size, off:off + size] / 1.5


def _fractal(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> np.ndarray:
    out = np.zeros((size, size), np.float32)
    amp = 1.0
    for cells in octaves:
        out += amp * _periodic_noise(rng, size, cells)
        amp *= 0.55
    return out


def _blend(light: tuple[float, float, float], dark: tuple[float, float, float],
           weight: np.ndarray) -> np.ndarray:
    w = weight[..., None]
    return np.array(light, np.float32) * w + np.array(dark, np.float32) * (1.0 - w)


@lru_cache(maxsize=2)
def ground_tile(seed: int = 0) -> np.ndarray:
    """GROUND_TILE x GROUND_TILE x 3 uint8 BGR ground (grass with soil patches), periodic."""
    rng = np.random.default_rng(seed)
    n = GROUND_TILE
    fine = rng.standard_normal((n, n)).astype(np.float32)
    wrapped = np.pad(fine, 4, mode="wrap")
    blades = (cv2.blur(wrapped, (1, 7)) + cv2.blur(wrapped, (7, 1)))[4:-4, 4:-4] * 0.9
    tone = _fractal(rng, n, (16, 64, 256))
    grass = _blend(GRASS_BGR, GRASS_DARK_BGR, np.clip(0.5 + 0.25 * tone + 0.35 * blades, 0, 1))
    soil_tone = np.clip(0.5 + 0.3 * _fractal(rng, n, (32, 128)) + 0.12 * fine, 0, 1)
    soil = _blend(SOIL_BGR, SOIL_DARK_BGR, soil_tone)
    patches = np.clip((_fractal(rng, n, (8, 32)) - 0.45) * 2.5, 0, 1)[..., None]
    ground = grass * (1.0 - patches) + soil * patches
    return np.clip(ground + 0.5, 0, 255).astype(np.uint8)


@lru_cache(maxsize=4)
def noise_bank(seed: int = 0) -> np.ndarray:
    """A NOISE_TILE x NOISE_TILE x 3 float32 tile of unit Gaussian noise."""
    rng = np.random.default_rng(seed + 7919)
    return rng.standard_normal((NOISE_TILE, NOISE_TILE, 3)).astype(np.float32)


def noise_window(bank: np.ndarray, rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """A ``height`` x ``width`` x 3 window of the noise bank at a random offset (a view)."""
    if height > bank.shape[0] or width > bank.shape[1]:
        return rng.standard_normal((height, width, 3), dtype=np.float32)
    oy = int(rng.integers(0, bank.shape[0] - height + 1))
    ox = int(rng.integers(0, bank.shape[1] - width + 1))
    return bank[oy:oy + height, ox:ox + width]
