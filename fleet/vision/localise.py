"""From a detection's pixel centre to the object's ENU set-point, and the model's coefficients
fitted from a calibration table.

The chain (DESIGN.md section 7, the paper's equations): radial pixel offset ``r`` from the image
centre -> ground distance ``d(r)`` at the calibration altitude -> scaled by the height of the
camera above the object plane over ``h_c`` -> split along the pixel's direction into a body-frame
offset (x right, y forward) -> rotated by the yaw into ENU -> plus the drone's position.

The paper applied the quadratic to x and y pixels separately; it is a radial model (the
calibration measured radial offsets), so here it is applied to ``r`` and the offset is split along
the pixel's direction.  Two mistakes of the paper's code are avoided on purpose and tested:
``ObjectFix.distance_m`` is the *scaled* distance (the code checked an unscaled one), and
``ObjectFix.e_m/n_m`` is the object's position, not the drone's.  Pure; no I/O.
"""

from __future__ import annotations

import csv
import io
import math

import msgspec
import numpy as np

from fleet.vision.errors import CalibrationError
from fleet.vision.model import PAPER_CALIB_ALT_M, GroundModel, body_to_enu


class ObjectFix(msgspec.Struct, frozen=True):
    """Where an object is: ENU position, body-frame offset and horizontal distance (scaled)."""

    e_m: float
    n_m: float
    x_right_m: float
    y_fwd_m: float
    distance_m: float


def body_offset(x_px: float, y_px: float, alt_m: float, model: GroundModel,
                width_px: int = 640, height_px: int = 480,
                object_height_m: float = 0.0) -> tuple[float, float]:
    """Body-frame offset (x right, y forward) of the object seen at pixel (x, y)."""
    dx = x_px - (width_px - 1) / 2
    dy = y_px - (height_px - 1) / 2
    r = math.hypot(dx, dy)
    if r == 0.0:
        return 0.0, 0.0
    d = float(model.distance_m(r, alt_m - object_height_m))
    return d * dx / r, -d * dy / r


def ruler_offset(x_px: float, y_px: float, radius_px: float, radius_m: float,
                 width_px: int = 640, height_px: int = 480) -> tuple[float, float]:
    """Body-frame offset (x right, y forward) of a disc of known ``radius_m`` seen near the
    image centre with ``radius_px``: its own size is the ruler, so neither the lens model nor
    the height enters (what the last metres of a pick use: a lens model fitted at 1.3 m
    under-reports small offsets close up by up to 40 %)."""
    k = radius_m / radius_px
    return k * (x_px - (width_px - 1) / 2), -k * (y_px - (height_px - 1) / 2)


def locate(x_px: float, y_px: float, e_m: float, n_m: float, alt_m: float, yaw_rad: float,
           model: GroundModel = GroundModel(), width_px: int = 640, height_px: int = 480,
           object_height_m: float = 0.0) -> ObjectFix:
    """The object's set-point: drone position plus the yaw-rotated, altitude-scaled offset."""
    xr, yf = body_offset(x_px, y_px, alt_m, model, width_px, height_px, object_height_m)
    de, dn = body_to_enu(xr, yf, yaw_rad)
    return ObjectFix(e_m + de, n_m + dn, xr, yf, math.hypot(xr, yf))


class CalibrationRow(msgspec.Struct, frozen=True):
    r_px: float
    distance_m: float
    alt_m: float


class Fit(msgspec.Struct, frozen=True):
    model: GroundModel
    rms_cm: float  # at the calibration altitude
    max_cm: float
    rows: int


def parse_table(text: str, default_alt_m: float = PAPER_CALIB_ALT_M) -> list[CalibrationRow]:
    """CSV with a header: ``r_px,distance_m`` and optionally ``alt_m`` (else ``default_alt_m``).
    ``distance_cm`` is accepted instead of ``distance_m``."""
    reader = csv.DictReader(io.StringIO(text))
    fields = set(reader.fieldnames or [])
    if "r_px" not in fields or not fields & {"distance_m", "distance_cm"}:
        raise CalibrationError("table", f"needs columns r_px and distance_m, got {sorted(fields)}")
    rows = []
    for i, rec in enumerate(reader, start=2):
        try:
            d = (float(rec["distance_m"]) if "distance_m" in fields
                 else float(rec["distance_cm"]) / 100.0)
            alt = float(rec["alt_m"]) if rec.get("alt_m") not in (None, "") else default_alt_m
            rows.append(CalibrationRow(float(rec["r_px"]), d, alt))
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"table line {i}", f"not a number: {exc}") from exc
        if alt <= 0:
            raise CalibrationError(f"table line {i}", f"altitude must be > 0, got {alt}")
    return rows


def fit_model(rows: list[CalibrationRow], calib_alt_m: float | None = None) -> Fit:
    """Least-squares ``a, b`` of ``d = a r^2 + b r`` (cm) at ``calib_alt_m`` (default: the
    table's altitude when it has one, else 1.3 m); rows at other altitudes are scaled to it."""
    if len(rows) < 2:
        raise CalibrationError("table", f"needs at least 2 rows, got {len(rows)}")
    alts = {row.alt_m for row in rows}
    h_c = calib_alt_m or (alts.pop() if len(alts) == 1 else PAPER_CALIB_ALT_M)
    r = np.array([row.r_px for row in rows])
    d_cm = np.array([row.distance_m * 100.0 * h_c / row.alt_m for row in rows])
    design = np.column_stack([r * r, r])
    if np.linalg.matrix_rank(design) < 2:
        raise CalibrationError("table", "needs at least 2 distinct non-zero pixel offsets")
    (a, b), *_ = np.linalg.lstsq(design, d_cm, rcond=None)
    resid = design @ np.array([a, b]) - d_cm
    return Fit(GroundModel(float(a), float(b), float(h_c)),
               float(np.sqrt(np.mean(resid ** 2))), float(np.max(np.abs(resid))), len(rows))
