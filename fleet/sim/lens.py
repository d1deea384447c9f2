"""The simulated camera's real lens, and the fitted model a field calibration would give for it.

A real wide lens is not exactly the paper's quadratic ``d(r) = a r^2 + b r``: :class:`RealLens`
multiplies the quadratic's ray tangent by a radial distortion ``1 + k1 rho^2 + k2 rho^4``
(``rho`` = radial offset over half the image diagonal), the usual Brown-Conrady radial terms.
The renderer draws through it; the worker's localiser only ever knows what the field tool
(``fleet vision fit-camera``) fits from a few calibration points (:func:`calibration_rows`:
markers on the ground at taped distances, their pixel offsets read off a frame, both with
realistic reading errors), so the two differ as on a real drone.  ``docs/vision.md`` gives the
resulting localisation error.  Every lens offers ``tan_angle(r)``, ``dtan_dr(r)`` and
``radius_px(tan)`` (the camera's only use of it); a :class:`GroundModel` is an exact lens.
Pure and seeded.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.vision.localise import CalibrationRow, Fit, fit_model
from fleet.vision.model import PAPER_CALIB_ALT_M, GroundModel

# The simulator's lens: a few per cent of barrel/pincushion off the paper's quadratic, as a real
# wide-angle lens is off the curve a handful of calibration points can pin down.
FIELD_K1 = 0.06
FIELD_K2 = -0.04
CALIB_DISTANCES_M = (0.25, 0.6, 1.0, 1.5, 2.0, 2.5)  # the field tool's markers, at 1.3 m
TAPE_SD_M = 0.005  # reading a tape measure on grass
PIXEL_SD = 0.7  # pointing at a marker's centre in a frame


class RealLens:
    """The paper's quadratic with radial distortion; monotonic, so inverted by a dense table."""

    def __init__(self, model: GroundModel, k1: float, k2: float, norm_px: float,
                 r_max_px: float | None = None) -> None:
        self.model, self.k1, self.k2, self.norm_px = model, float(k1), float(k2), float(norm_px)
        self._r = np.linspace(0.0, r_max_px or 1.25 * norm_px, 8193)
        self._t = self.tan_angle(self._r)
        if np.any(np.diff(self._t) <= 0):
            raise ValueError(f"distortion k1={k1}, k2={k2} folds the lens (not monotonic)")

    def _gain(self, r):
        rho2 = (np.asarray(r, dtype=np.float64) / self.norm_px) ** 2
        return 1.0 + self.k1 * rho2 + self.k2 * rho2 * rho2

    def tan_angle(self, r_px):
        return self.model.tan_angle(r_px) * self._gain(r_px)

    def dtan_dr(self, r_px):
        r = np.asarray(r_px, dtype=np.float64)
        rho2 = (r / self.norm_px) ** 2
        dgain = (2 * self.k1 + 4 * self.k2 * rho2) * r / (self.norm_px ** 2)
        return self.model.dtan_dr(r) * self._gain(r) + self.model.tan_angle(r) * dgain

    def radius_px(self, tan_angle):
        t = np.asarray(tan_angle, dtype=np.float64)
        out = np.interp(t, self._t, self._r)
        # beyond the table (outside every frame): continue along the last slope, still monotonic
        slope = (self._r[-1] - self._r[-2]) / (self._t[-1] - self._t[-2])
        out = np.where(t > self._t[-1], self._r[-1] + (t - self._t[-1]) * slope, out)
        return np.where(np.isfinite(t), out, np.nan)


def field_lens(width_px: int = 640, height_px: int | None = None) -> RealLens:
    """The simulator's real lens at an image size (the paper's model scaled to its width)."""
    height_px = height_px or width_px * 3 // 4
    return RealLens(GroundModel().scaled(width_px), FIELD_K1, FIELD_K2,
                    math.hypot(width_px, height_px) / 2)


def calibration_rows(lens, rng: np.random.Generator, alt_m: float = PAPER_CALIB_ALT_M,
                     distances_m: tuple[float, ...] = CALIB_DISTANCES_M,
                     tape_sd_m: float = TAPE_SD_M, pixel_sd: float = PIXEL_SD
                     ) -> list[CalibrationRow]:
    """What the field tool's table would hold for ``lens``: markers at taped distances seen from
    ``alt_m``, each distance and pixel offset read with its error.  Markers beyond the lens are
    left out."""
    rows = []
    for d in distances_m:
        r = float(lens.radius_px(d / alt_m))
        if not math.isfinite(r):
            continue
        rows.append(CalibrationRow(r + float(rng.normal(0.0, pixel_sd)),
                                   d + float(rng.normal(0.0, tape_sd_m)), alt_m))
    return rows


def fitted_model(lens, seed: int = 0, **kw) -> Fit:
    """The localiser's model for ``lens``: a least-squares fit of one seeded calibration table."""
    return fit_model(calibration_rows(lens, np.random.default_rng(seed), **kw))


def ground_error_m(lens, model: GroundModel, width_px: int, height_px: int, height_m: float
                   ) -> dict[str, float]:
    """Horizontal error of ``model``'s ground point for every pixel of ``lens`` seen from
    ``height_m`` (max and RMS over the image, and within the central half of its radius)."""
    cx, cy = (width_px - 1) / 2, (height_px - 1) / 2
    y, x = np.mgrid[0:height_px:4, 0:width_px:4].astype(np.float64)
    r = np.hypot(x - cx, y - cy)
    err = np.abs(model.distance_m(r, height_m) - lens.tan_angle(r) * height_m)
    inner = err[r <= 0.5 * r.max()]
    return {"max_m": float(err.max()), "rms_m": float(np.sqrt(np.mean(err ** 2))),
            "inner_max_m": float(inner.max())}
