"""The paper's detection pipeline, written plainly so that anyone can check it against the paper.

For each colour: threshold the frame in LAB, HLS and RGB; stack the three masks as the B, G, R
channels of one image (B = RGB mask, G = LAB mask, R = HLS mask); convert to grey with the
standard weights 0.114 B + 0.587 G + 0.299 R and threshold at 100, which keeps a pixel when LAB
alone says yes (150) or HLS and RGB together do (105); open, close, find outer contours, fit
circles, keep the blobs that pass the disc tests of :mod:`fleet.vision.detection` (size,
solidity, raw-mask fill, best colour); sort by distance to the image centre.  The drop zone is
found the same way, as the largest blob, fitted with a rotated rectangle.

This is the oracle for :mod:`fleet.vision.fast`, which must give the same masks and detections.
Pure: takes a BGR frame and thresholds, returns data.
"""

from __future__ import annotations

import cv2
import numpy as np

from fleet.vision import detection, prior as prior_tests
from fleet.vision.detection import Result
from fleet.vision.prior import DiscPrior
from fleet.vision.thresholds import ColorThresholds, Thresholds


def hls_mask(hls: np.ndarray, t: ColorThresholds) -> np.ndarray:
    """HLS range test; a hue range with lo > hi wraps through 0 (red)."""
    (h_lo, l_lo, s_lo), (h_hi, l_hi, s_hi) = t.hls_lo, t.hls_hi
    if h_lo <= h_hi:
        return cv2.inRange(hls, np.array(t.hls_lo), np.array(t.hls_hi))
    upper = cv2.inRange(hls, np.array([h_lo, l_lo, s_lo]), np.array([255, l_hi, s_hi]))
    lower = cv2.inRange(hls, np.array([0, l_lo, s_lo]), np.array([h_hi, l_hi, s_hi]))
    return cv2.bitwise_or(upper, lower)


def color_mask(bgr: np.ndarray, lab: np.ndarray, hls: np.ndarray,
               t: ColorThresholds) -> np.ndarray:
    """The merged 0/255 mask of one colour (before morphology)."""
    lab_m = cv2.inRange(lab, np.array(t.lab_lo), np.array(t.lab_hi))
    hls_m = hls_mask(hls, t)
    rgb_m = cv2.inRange(bgr, np.array(t.rgb_lo[::-1]), np.array(t.rgb_hi[::-1]))
    stacked = cv2.merge([rgb_m, lab_m, hls_m])  # B, G, R
    grey = cv2.cvtColor(stacked, cv2.COLOR_BGR2GRAY)
    _, merged = cv2.threshold(grey, 100, 255, cv2.THRESH_BINARY)
    return merged


def masks(image: np.ndarray, th: Thresholds) -> dict[str, np.ndarray]:
    """Merged masks of every colour and (as ``drop_zone``) of the drop zone."""
    lab = cv2.cvtColor(image, cv2.COLOR_BGR2LAB)
    hls = cv2.cvtColor(image, cv2.COLOR_BGR2HLS)
    out = {name: color_mask(image, lab, hls, t) for name, t in th.colors.items()}
    if th.drop_zone is not None:
        out["drop_zone"] = color_mask(image, lab, hls, th.drop_zone)
    return out


def clean(mask: np.ndarray, th: Thresholds) -> np.ndarray:
    """Open (remove specks) then close (fill glints and holes)."""
    p = th.detect
    opened = cv2.morphologyEx(mask, cv2.MORPH_OPEN, detection.kernel(p.open_px))
    return cv2.morphologyEx(opened, cv2.MORPH_CLOSE, detection.kernel(p.close_px))


def cleaned_masks(image: np.ndarray, th: Thresholds) -> dict[str, np.ndarray]:
    return {name: clean(m, th) for name, m in masks(image, th).items()}


def fills_of(raw: dict[str, np.ndarray]) -> detection.Fills:
    """contour -> the fraction of its pixels each colour's raw mask (drop zone aside) sets."""
    def fills(contour) -> dict[str, float]:
        x, y, box = detection.inside(contour)
        h, w = box.shape
        n = np.count_nonzero(box)
        return {name: np.count_nonzero(m[y:y + h, x:x + w][box]) / n
                for name, m in raw.items() if name != "drop_zone"}
    return fills


def detect(image: np.ndarray, th: Thresholds, prior: DiscPrior | None = None) -> Result:
    """Every disc of every colour, closest to the centre first, and the drop zone (or None);
    with a ``prior``, only blobs the size and shape of a disc there (:mod:`prior`)."""
    h, w = image.shape[:2]
    dets: list[detection.Detection] = []
    zone = None
    raw = masks(image, th)
    fills = fills_of(raw)
    for name, m in raw.items():
        contours, _ = cv2.findContours(clean(m, th), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if name == "drop_zone":
            zone = detection.zone(contours, th.detect)
        else:
            dets += (detection.circles(contours, name, th.detect, fills) if prior is None
                     else prior_tests.circles(contours, name, th.detect, fills, prior, (w, h)))
    return Result(detection.by_distance(dets, w, h), zone)
