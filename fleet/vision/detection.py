"""What the detectors return, and the contour-to-record steps both detectors share.

``Detection`` is one disc: its colour, pixel centre and radius from the paper's circle fit
(``cv2.minEnclosingCircle`` of an outer contour) and a score, the contour's area over the circle's
(1 for a clean disc seen from above, about a third for one foreshortened at the edge of the wide
lens).  A blob is a disc when it is large enough, solid (area over convex hull: grass clumps that
closing joins are ragged), filled by its colour's raw mask before morphology (closing also joins
scattered grass pixels into blobs they barely fill), and filled by no other colour's mask more
(red and orange overlap: each blob goes to the colour whose mask fills it best).
With a disc prior (the altitude, the lens, the disc's size) the tests of
:mod:`fleet.vision.prior` replace these.
``ZoneDetection`` is the drop zone's rotated rectangle.  Detections come sorted by distance to the
image centre, so the paper's choice, the closest disc, is the first of its colour
(:func:`closest`).  Pure functions of masks; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import msgspec
import numpy as np

from fleet.vision.thresholds import DetectParams


class Detection(msgspec.Struct, frozen=True):
    color: str
    x: float
    y: float
    radius: float
    score: float


class ZoneDetection(msgspec.Struct, frozen=True):
    x: float
    y: float
    width: float
    height: float
    angle_deg: float
    corners: list[tuple[float, float]]
    score: float


class Result(msgspec.Struct, frozen=True):
    detections: list[Detection]
    drop_zone: ZoneDetection | None


def kernel(size_px: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size_px, size_px))


def inside(contour) -> tuple[int, int, np.ndarray]:
    """(x0, y0, boolean box) of the pixels an outer contour encloses, its boundary included."""
    x, y, w, h = cv2.boundingRect(contour)
    box = np.zeros((h, w), np.uint8)
    cv2.drawContours(box, [contour], -1, 1, cv2.FILLED, offset=(-x, -y))
    return x, y, box.view(bool)


# contour -> the fraction of its pixels each colour's raw mask sets
Fills = Callable[[np.ndarray], dict[str, float]]


def circles(contours, color: str, params: DetectParams, fills: Fills) -> list[Detection]:
    """One detection per outer contour that passes the disc tests (module docstring); the cheap
    tests first, the mask fills (``fills(contour)``, every colour's raw mask) last."""
    out = []
    for c in contours:
        (x, y), r = cv2.minEnclosingCircle(c)
        if r < params.min_radius_px:
            continue
        area = cv2.contourArea(c)
        if area < params.min_area_px:
            continue
        score = min(1.0, area / (math.pi * r * r))
        if score < params.min_score:
            continue
        if area < params.min_solidity * cv2.contourArea(cv2.convexHull(c)):
            continue
        f = fills(c)
        own = f[color]
        if own < params.min_fill or any(v > own for v in f.values()):
            continue
        out.append(Detection(color, float(x), float(y), float(r), round(float(score), 4)))
    return out


def by_distance(dets: list[Detection], width: int, height: int) -> list[Detection]:
    cx, cy = (width - 1) / 2, (height - 1) / 2
    return sorted(dets, key=lambda d: ((d.x - cx) ** 2 + (d.y - cy) ** 2, d.color, d.y, d.x))


def zone(contours, params: DetectParams) -> ZoneDetection | None:
    """The largest blob above the minimum area, as a rotated rectangle."""
    best = max(contours, key=cv2.contourArea, default=None)
    if best is None:
        return None
    area = cv2.contourArea(best)
    if area < params.zone_min_area_px:
        return None
    (x, y), (w, h), angle = cv2.minAreaRect(best)
    corners = [(float(px), float(py)) for px, py in cv2.boxPoints(((x, y), (w, h), angle))]
    score = min(1.0, area / max(w * h, 1e-9))
    return ZoneDetection(float(x), float(y), float(w), float(h), float(angle), corners,
                         round(float(score), 4))


def closest(dets: list[Detection], color: str) -> Detection | None:
    """The paper's choice: the disc of ``color`` closest to the image centre, or None."""
    return next((d for d in dets if d.color == color), None)
