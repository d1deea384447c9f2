"""The fast detector: the same masks and detections as :mod:`fleet.vision.reference`, cheaper.

Each colour's merged mask is a pure function of the pixel's BGR value (per-pixel colour
conversions, range tests and the grey merge), so we evaluate the reference's own
:func:`~fleet.vision.reference.color_mask` once on all 2^24 BGR values and keep a 16 MiB uint8
table with one bit per colour (the drop zone included).  Per frame:

1. one ``cvtColor`` to BGRA, viewed as uint32 and masked to 24 bits: the table index;
2. one table gather: every colour's mask bit for every pixel;
3. a 256-bin histogram of the codes tells which colours are present at all;
4. for each present colour, its mask, the bounding box of its pixels, and open/close/contours on
   that box only, padded so that morphology near the box edge sees the same zeros as the full
   frame would (then ``findContours`` with the box offset gives identical coordinates).

Building the table costs about a second; :class:`FastDetector` keeps it per thresholds value.
Pure: takes frames, returns data.
"""

from __future__ import annotations

import cv2
import numpy as np

from fleet.vision import detection, reference
from fleet.vision.detection import Result
from fleet.vision.thresholds import Thresholds

_ROWS = 4096  # 2^24 colours as a 4096 x 4096 image


def _all_colors(row0: int, rows: int) -> np.ndarray:
    """Rows ``row0 .. row0+rows`` of the image whose pixel i is BGR (i & 255, i>>8 & 255, i>>16)."""
    idx = np.arange(row0 * _ROWS, (row0 + rows) * _ROWS, dtype=np.uint32)
    return np.ascontiguousarray(idx.view(np.uint8).reshape(rows, _ROWS, 4)[:, :, :3])


def build_table(th: Thresholds) -> tuple[np.ndarray, list[str]]:
    """The 2^24-entry table (bit k set when entry's colour passes ``names[k]``) and the names."""
    names = list(th.colors) + (["drop_zone"] if th.drop_zone is not None else [])
    if len(names) > 8:
        raise ValueError(f"at most 8 colours fit the table, got {len(names)}")
    table = np.zeros(_ROWS * _ROWS, np.uint8)
    step = 512
    for row0 in range(0, _ROWS, step):
        chunk = _all_colors(row0, step)
        for bit, m in enumerate(reference.masks(chunk, th).values()):
            part = table[row0 * _ROWS:(row0 + step) * _ROWS]
            part |= (m.reshape(-1) & np.uint8(1 << bit))
    return table, names


class FastDetector:
    """Build once per thresholds value (about a second), then :meth:`detect` per frame."""

    def __init__(self, th: Thresholds) -> None:
        self.thresholds = th
        self.table, self.names = build_table(th)
        p = th.detect
        self._open = detection.kernel(p.open_px)
        self._close = detection.kernel(p.close_px)
        # each of open and close moves a boundary by at most its kernel radius, twice
        self._pad = p.open_px + p.close_px + 2
        self._idx: np.ndarray | None = None

    def codes(self, image: np.ndarray) -> np.ndarray:
        """H x W uint8: bit k set where the pixel passes colour ``names[k]``."""
        h, w = image.shape[:2]
        bgra = cv2.cvtColor(image, cv2.COLOR_BGR2BGRA)
        packed = bgra.view(np.uint32).reshape(h, w)
        if self._idx is None or self._idx.shape != (h, w):
            self._idx = np.empty((h, w), np.uint32)
        np.bitwise_and(packed, np.uint32(0xFFFFFF), out=self._idx)
        return np.take(self.table, self._idx)

    def masks(self, image: np.ndarray) -> dict[str, np.ndarray]:
        """Full-frame merged masks (0/255), as :func:`reference.masks` gives them."""
        codes = self.codes(image)
        return {name: self._bit_mask(codes, bit) for bit, name in enumerate(self.names)}

    @staticmethod
    def _bit_mask(codes: np.ndarray, bit: int) -> np.ndarray:
        m = cv2.bitwise_and(codes, 1 << bit)
        return cv2.threshold(m, 0, 255, cv2.THRESH_BINARY)[1]

    def _clean_roi(self, mask: np.ndarray):
        """(cleaned box, (x0, y0)) of the mask's non-zero pixels, or None if there are none."""
        x, y, w, h = cv2.boundingRect(mask)
        if w == 0:
            return None
        p = self._pad
        x0, y0 = max(0, x - p), max(0, y - p)
        x1, y1 = min(mask.shape[1], x + w + p), min(mask.shape[0], y + h + p)
        roi = mask[y0:y1, x0:x1]
        opened = cv2.morphologyEx(roi, cv2.MORPH_OPEN, self._open)
        return cv2.morphologyEx(opened, cv2.MORPH_CLOSE, self._close), (x0, y0)

    def cleaned_masks(self, image: np.ndarray) -> dict[str, np.ndarray]:
        """Full-frame cleaned masks, pasted from the boxes (for comparison with the reference)."""
        out = {}
        for name, m in self.masks(image).items():
            full = np.zeros_like(m)
            got = self._clean_roi(m)
            if got is not None:
                box, (x0, y0) = got
                full[y0:y0 + box.shape[0], x0:x0 + box.shape[1]] = box
            out[name] = full
        return out

    def detect(self, image: np.ndarray) -> Result:
        h, w = image.shape[:2]
        codes = self.codes(image)
        hist = cv2.calcHist([codes], [0], None, [256], [0, 256]).ravel()
        present = 0
        for value in np.nonzero(hist[1:])[0] + 1:
            present |= int(value)
        dets: list[detection.Detection] = []
        zone = None
        p = self.thresholds.detect
        for bit, name in enumerate(self.names):
            if not present & (1 << bit):
                continue
            got = self._clean_roi(self._bit_mask(codes, bit))
            if got is None:
                continue
            box, offset = got
            contours, _ = cv2.findContours(box, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                           offset=offset)
            if name == "drop_zone":
                zone = detection.zone(contours, p)
            else:
                dets += detection.circles(contours, name, p)
        return Result(detection.by_distance(dets, w, h), zone)
