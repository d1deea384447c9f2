"""Semi-automatic colour calibration, as the paper's tool did it (without its HLS swap).

The user points at an object in a saved frame and gives a tolerance ``t``; the thresholds are
centred on the colour there (the per-channel median of a small window around the pixel, so that
sensor noise or a glint under the cursor does not shift them; ``window_px=1`` is the paper's
single pixel): LAB L +-10t, a and b +-t; HLS H +-t (wrapping through 0), L and S +-10t;
RGB +-30.  The paper's tool put the L tolerance on S and the other way round; here L is L.
Pure: takes a frame and a point, returns a :class:`ColorThresholds`.
"""

from __future__ import annotations

import cv2
import numpy as np

from fleet.vision.errors import CalibrationError
from fleet.vision.thresholds import ColorThresholds

RGB_TOLERANCE = 30
WINDOW_PX = 5  # side of the square window whose median colour is the centre
HUE_STEPS = 180  # OpenCV's 8-bit hue is degrees / 2


def _clip(lo: float, hi: float, top: int = 255) -> tuple[int, int]:
    return max(0, int(round(lo))), min(top, int(round(hi)))


def thresholds_for(bgr: tuple[int, int, int], tolerance: float,
                   rgb_tolerance: int = RGB_TOLERANCE) -> ColorThresholds:
    """Thresholds centred on one BGR colour."""
    px = np.array([[bgr]], np.uint8)
    lab = cv2.cvtColor(px, cv2.COLOR_BGR2LAB)[0, 0].astype(int)
    hls = cv2.cvtColor(px, cv2.COLOR_BGR2HLS)[0, 0].astype(int)
    t = float(tolerance)
    lab_l = _clip(lab[0] - 10 * t, lab[0] + 10 * t)
    lab_a = _clip(lab[1] - t, lab[1] + t)
    lab_b = _clip(lab[2] - t, lab[2] + t)
    if 2 * t + 1 >= HUE_STEPS:
        h_lo, h_hi = 0, HUE_STEPS - 1
    else:
        h_lo = int(round(hls[0] - t)) % HUE_STEPS
        h_hi = int(round(hls[0] + t)) % HUE_STEPS
    hls_l = _clip(hls[1] - 10 * t, hls[1] + 10 * t)
    hls_s = _clip(hls[2] - 10 * t, hls[2] + 10 * t)
    b, g, r = (int(v) for v in bgr)
    rgb = [_clip(v - rgb_tolerance, v + rgb_tolerance) for v in (r, g, b)]
    return ColorThresholds(
        lab_lo=(lab_l[0], lab_a[0], lab_b[0]), lab_hi=(lab_l[1], lab_a[1], lab_b[1]),
        hls_lo=(h_lo, hls_l[0], hls_s[0]), hls_hi=(h_hi, hls_l[1], hls_s[1]),
        rgb_lo=tuple(v[0] for v in rgb), rgb_hi=tuple(v[1] for v in rgb))


def colour_at(image: np.ndarray, x_px: int, y_px: int, window_px: int = WINDOW_PX
              ) -> tuple[int, int, int]:
    """Per-channel median BGR of the ``window_px`` square around (x, y), clipped to the image."""
    h, w = image.shape[:2]
    half = window_px // 2
    patch = image[max(0, y_px - half):min(h, y_px + half + 1),
                  max(0, x_px - half):min(w, x_px + half + 1)].reshape(-1, 3)
    b, g, r = (int(round(float(v))) for v in np.median(patch, axis=0))
    return b, g, r


def calibrate_at(image: np.ndarray, x_px: int, y_px: int, tolerance: float,
                 rgb_tolerance: int = RGB_TOLERANCE, window_px: int = WINDOW_PX
                 ) -> ColorThresholds:
    """Thresholds centred on the colour at (``x_px``, ``y_px``) of a BGR frame."""
    h, w = image.shape[:2]
    if not (0 <= x_px < w and 0 <= y_px < h):
        raise CalibrationError(f"point ({x_px}, {y_px})", f"outside the {w}x{h} image")
    if tolerance <= 0:
        raise CalibrationError("tolerance", f"must be > 0, got {tolerance}")
    if window_px < 1 or window_px % 2 == 0:
        raise CalibrationError("window", f"must be an odd number of pixels >= 1, got {window_px}")
    return thresholds_for(colour_at(image, x_px, y_px, window_px), tolerance, rgb_tolerance)
