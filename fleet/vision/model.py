"""The paper's pixel-to-ground model and the body/ENU frames it is used in (DESIGN.md section 7).

A radial pixel offset ``r`` from the image centre maps to a horizontal ground distance
``d(r) = a r^2 + b r`` (centimetres) at the calibration altitude ``h_c``; at another height above
the object plane the distance scales by ``h / h_c``.  The simulated camera uses the inverse of the
same mapping (with radial distortion, :mod:`fleet.sim.lens`) as its lens.  Pure functions, no I/O.

Frames: the image's x grows to the right and y downwards; the body frame has x to the right and y
forward (the image's "up"), as in the paper's figure.  ``yaw_rad`` is the ENU yaw of the body's
forward axis, counter-clockwise from east (REP-103).  The paper's angle theta is the compass
heading, clockwise from north: ``theta = pi/2 - yaw_rad``.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

PAPER_A_CM_PX2 = 0.0018037
PAPER_B_CM_PX = 0.3124266
PAPER_CALIB_ALT_M = 1.3


class GroundModel(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``d(r) = a r^2 + b r`` centimetres at ``calib_alt_m`` metres above the object plane."""

    a_cm_px2: float = PAPER_A_CM_PX2
    b_cm_px: float = PAPER_B_CM_PX
    calib_alt_m: float = PAPER_CALIB_ALT_M

    def distance_m(self, r_px: float | np.ndarray, height_m: float | np.ndarray):
        """Ground distance for radial pixel offset ``r_px`` seen from ``height_m`` above the plane."""
        d_cm = self.a_cm_px2 * r_px * r_px + self.b_cm_px * r_px
        return d_cm / 100.0 * (height_m / self.calib_alt_m)

    def tan_angle(self, r_px: float | np.ndarray):
        """Tangent of the angle off the optical axis for radial pixel offset ``r_px``."""
        return (self.a_cm_px2 * r_px * r_px + self.b_cm_px * r_px) / (100.0 * self.calib_alt_m)

    def dtan_dr(self, r_px: float | np.ndarray):
        """Derivative of :meth:`tan_angle` with respect to ``r_px``."""
        return (2.0 * self.a_cm_px2 * r_px + self.b_cm_px) / (100.0 * self.calib_alt_m)

    def scaled(self, width_px: int, from_width_px: int = 640) -> "GroundModel":
        """The same lens at another image width: r scales by k, so a -> a / k^2, b -> b / k."""
        k = width_px / from_width_px
        return GroundModel(self.a_cm_px2 / (k * k), self.b_cm_px / k, self.calib_alt_m)

    def radius_px(self, tan_angle: float | np.ndarray):
        """Inverse of :meth:`tan_angle`: radial pixel offset of a ray with that tangent."""
        d_cm = 100.0 * self.calib_alt_m * np.asarray(tan_angle, dtype=np.float64)
        a, b = self.a_cm_px2, self.b_cm_px
        if a == 0.0:
            return d_cm / b
        # stable root of a r^2 + b r - d = 0 for r >= 0
        return 2.0 * d_cm / (b + np.sqrt(b * b + 4.0 * a * d_cm))


def body_to_enu(x_right_m: float, y_fwd_m: float, yaw_rad: float) -> tuple[float, float]:
    """Rotate a body-frame offset into ENU; equals the paper's equation with theta = pi/2 - yaw."""
    theta = math.pi / 2 - yaw_rad
    east = y_fwd_m * math.sin(theta) + x_right_m * math.cos(theta)
    north = y_fwd_m * math.cos(theta) - x_right_m * math.sin(theta)
    return east, north


def enu_to_body(east_m, north_m, yaw_rad: float):
    """Inverse of :func:`body_to_enu` (works on arrays too)."""
    theta = math.pi / 2 - yaw_rad
    c, s = math.cos(theta), math.sin(theta)
    x_right = east_m * c - north_m * s
    y_fwd = east_m * s + north_m * c
    return x_right, y_fwd
