"""Disc tests that use what the drone knows: a disc is a circle of known size seen from a known
height through a known lens.

:class:`DiscPrior` holds the localiser's lens model, the camera's height above the discs' plane
and the discs' diameter; :meth:`DiscPrior.axes_px` gives the ellipse a disc makes at a place in
the image (the wide lens foreshortens it radially off-centre).  :func:`circles` replaces
:func:`fleet.vision.detection.circles` when a prior is given:

1. fragments of one colour that fit together inside one disc's outline are one blob (a glint
   bloom, a shadow band or motion blur splits a disc's mask; a fragment is never a disc);
2. the blob must be whole (its hull not touching the frame's border), fill its convex hull
   (``prior_min_solidity``: a jacket or a crumpled strap does not), have the semi-axes of the
   expected ellipse within ``size_lo``..``size_hi`` (its hull's second moments: a tarp, a lid
   of the wrong size, a strap or a painted line does not) and, when elongated, its orientation
   within ``max_axis_deg``; all but the last when the disc is expected to be over
   ``prior_near_frac`` of the frame (at the bottom of a descent the border may cut it);
3. its colour's raw mask fills at least ``prior_min_fill`` of the hull, no other colour's more.

Shared by the reference and the fast detector (same contours in, same detections out).  Pure.
"""

from __future__ import annotations

import math

import cv2
import msgspec
import numpy as np

from fleet.vision.detection import Detection, Fills
from fleet.vision.model import GroundModel
from fleet.vision.thresholds import DetectParams

DISC_DIAMETER_M = 0.2  # the paper's discs


class DiscPrior(msgspec.Struct, frozen=True):
    """What the detector knows of the discs in one frame: the localiser's lens ``model``, the
    camera's ``height_m`` above the discs' plane and the discs' ``diameter_m``."""

    model: GroundModel
    height_m: float
    diameter_m: float = DISC_DIAMETER_M

    def axes_px(self, x_px: float, y_px: float, width_px: int, height_px: int
                ) -> tuple[float, float, float]:
        """(radial, tangential) semi-axes in pixels of a disc centred at (x, y), and the radial
        direction's angle (image x right, y down)."""
        dx, dy = x_px - (width_px - 1) / 2, y_px - (height_px - 1) / 2
        r = math.hypot(dx, dy)
        k = self.diameter_m / 2 / max(self.height_m, 1e-3)  # disc radius over height
        radial = k / float(self.model.dtan_dr(r))
        tangential = k * r / float(self.model.tan_angle(r)) if r > 1e-6 else radial
        return radial, tangential, math.atan2(dy, dx)


def moment_axes(points) -> tuple[float, float, float] | None:
    """(major, minor) semi-axes and the major axis' angle of the ellipse with the outline's
    second moments (a filled ellipse gives back its own), each plus the half pixel by which an
    outline through the boundary pixels' centres falls short of the blob's edge."""
    m = cv2.moments(points)
    if m["m00"] <= 0:
        return None
    a, b, c = m["mu20"] / m["m00"], m["mu11"] / m["m00"], m["mu02"] / m["m00"]
    root = math.sqrt(max(0.0, ((a - c) / 2) ** 2 + b * b))
    l1, l2 = (a + c) / 2 + root, (a + c) / 2 - root
    return (2 * math.sqrt(max(l1, 0.0)) + 0.5, 2 * math.sqrt(max(l2, 0.0)) + 0.5,
            0.5 * math.atan2(2 * b, a - c))


def shaped_like_disc(hull, prior: DiscPrior, params: DetectParams, x: float, y: float,
                     size: tuple[int, int]) -> bool:
    """Border, semi-axes and orientation tests of a blob's hull whose enclosing circle is at
    (x, y) in a frame of ``size`` (width, height)."""
    w, h = size
    radial, tangential, radial_angle = prior.axes_px(x, y, w, h)
    big, small = max(radial, tangential), min(radial, tangential)
    if big > params.prior_near_frac * min(w, h):
        return True  # the last of a descent: the disc fills the frame, the border may cut it
    bx, by, bw, bh = cv2.boundingRect(hull)
    if bx <= 0 or by <= 0 or bx + bw >= w or by + bh >= h:
        return False
    axes = moment_axes(hull)
    if axes is None:
        return False
    major, minor, angle = axes
    lo, hi = params.size_lo, params.size_hi
    if not (lo * big <= major <= hi * big and lo * small <= minor <= hi * small):
        return False
    if big > 1.25 * small and major > 1.25 * minor:
        expect = radial_angle if radial >= tangential else radial_angle + math.pi / 2
        off = abs((angle - expect + math.pi / 2) % math.pi - math.pi / 2)
        if math.degrees(off) > params.max_axis_deg:
            return False
    return True


def fragments(contours, prior: DiscPrior, params: DetectParams, size: tuple[int, int]
              ) -> list[list[int]]:
    """Groups of contour indices: largest first, each takes the nearest others while the
    group's enclosing circle stays within ``size_hi`` of the disc expected there."""
    w, h = size
    circles_ = [cv2.minEnclosingCircle(c) for c in contours]
    areas = [cv2.contourArea(c) for c in contours]
    centres = np.array([c[0] for c in circles_], np.float64).reshape(-1, 2)
    order = sorted(range(len(contours)),
                   key=lambda i: (-areas[i], centres[i, 0], centres[i, 1]))
    used = np.zeros(len(contours), bool)
    groups = []
    for i in order:
        if used[i]:
            continue
        used[i] = True
        group = [i]
        (x, y), r = circles_[i]
        reach = params.size_hi * max(prior.axes_px(x, y, w, h)[:2])
        if r < reach:
            dist = np.hypot(centres[:, 0] - x, centres[:, 1] - y)
            for j in np.argsort(dist, kind="stable"):
                if dist[j] > 2 * reach:
                    break
                if used[j]:
                    continue
                pts = np.vstack([contours[k] for k in group] + [contours[j]])
                if cv2.minEnclosingCircle(pts)[1] <= reach:
                    group.append(int(j))
                    used[j] = True
        groups.append(group)
    return groups


def circles(contours, color: str, params: DetectParams, fills: Fills, prior: DiscPrior,
            size: tuple[int, int]) -> list[Detection]:
    """One detection per group of fragments that passes the prior's tests (module docstring)."""
    out = []
    for group in fragments(contours, prior, params, size):
        members = [contours[k] for k in group]
        hull = cv2.convexHull(np.vstack(members))
        (x, y), r = cv2.minEnclosingCircle(hull)
        if r < params.min_radius_px:
            continue
        area = sum(cv2.contourArea(c) for c in members)
        hull_area = cv2.contourArea(hull)
        if area < params.min_area_px or area < params.prior_min_solidity * hull_area:
            continue
        if not shaped_like_disc(hull, prior, params, x, y, size):
            continue
        f = fills(hull)
        own = f[color]
        if own < params.prior_min_fill or any(v > own for v in f.values()):
            continue
        score = min(1.0, hull_area / (math.pi * r * r))
        out.append(Detection(color, float(x), float(y), float(r), round(float(score), 4)))
    return out
