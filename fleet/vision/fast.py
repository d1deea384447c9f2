"""The fast detector: the same masks and detections as :mod:`fleet.vision.reference`, cheaper.

Each colour's merged mask is a pure function of the pixel's BGR value (per-pixel colour
conversions, range tests and the grey merge), so we evaluate the reference's own
:func:`~fleet.vision.reference.color_mask` once on all 2^24 BGR values and keep a 16 MiB uint8
table with one bit per colour (the drop zone included).  Per frame:

1. one ``cvtColor`` to BGRA, viewed as uint32, masked to 24 bits and widened to the index type
   in one pass: the table index;
2. one table gather: every colour's mask bit for every pixel (the codes);
3. the OR of the codes along rows and along columns (as uint64 words, eight pixels at a time)
   gives each present colour's bounding box, without a full-frame pass per colour;
4. for each present colour, its mask, open/close and contours on that box only, padded so that
   morphology near the box edge sees the same zeros as the full frame would (then
   ``findContours`` with the box offset gives identical coordinates); the disc tests read the
   colours' raw-mask fills from the codes.

Building the table costs about a second; :class:`FastDetector` keeps it per thresholds value.
Pure: takes frames, returns data.
"""

from __future__ import annotations

import cv2
import numpy as np

from fleet.vision import detection, prior as prior_tests, reference
from fleet.vision.detection import Result
from fleet.vision.prior import DiscPrior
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
        self._colors = [n for n in self.names if n != "drop_zone"]
        self._bgra: np.ndarray | None = None  # per-frame buffers, kept between frames
        self._idx: np.ndarray | None = None

    def codes(self, image: np.ndarray) -> np.ndarray:
        """H x W uint8: bit k set where the pixel passes colour ``names[k]``."""
        h, w = image.shape[:2]
        if self._bgra is None or self._bgra.shape[:2] != (h, w):
            self._bgra = np.empty((h, w, 4), np.uint8)
            self._idx = np.empty((h, w), np.intp)
        cv2.cvtColor(image, cv2.COLOR_BGR2BGRA, dst=self._bgra)
        # drop alpha and widen in one pass: take() would otherwise copy uint32 indices to intp
        np.bitwise_and(self._bgra.view(np.uint32).reshape(h, w), np.uint32(0xFFFFFF),
                       out=self._idx, casting="unsafe")
        return np.take(self.table, self._idx, out=np.empty((h, w), np.uint8), mode="clip")

    def masks(self, image: np.ndarray) -> dict[str, np.ndarray]:
        """Full-frame merged masks (0/255), as :func:`reference.masks` gives them."""
        codes = self.codes(image)
        return {name: self._bit_mask(codes, bit) for bit, name in enumerate(self.names)}

    @staticmethod
    def _bit_mask(codes: np.ndarray, bit: int) -> np.ndarray:
        return cv2.compare(cv2.bitwise_and(codes, 1 << bit), 0, cv2.CMP_GT)

    @staticmethod
    def _spans(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(per-row, per-column) OR of the codes: which colours each row and column holds.
        Eight pixels per uint64 word, so the reductions touch an eighth of the elements."""
        h, w = codes.shape
        if w % 8:
            return np.bitwise_or.reduce(codes, axis=1), np.bitwise_or.reduce(codes, axis=0)
        words = codes.view(np.uint64)
        cols = np.bitwise_or.reduce(words, axis=0).view(np.uint8)
        rows = np.bitwise_or.reduce(words, axis=1)
        rows |= rows >> np.uint64(32)
        rows |= rows >> np.uint64(16)
        rows |= rows >> np.uint64(8)
        return (rows & np.uint64(0xFF)).astype(np.uint8), cols

    def _boxes(self, codes: np.ndarray) -> dict[int, tuple[int, int, int, int]]:
        """bit -> padded box (x0, y0, x1, y1) around the pixels with that bit (present bits)."""
        rows, cols = self._spans(codes)
        present = int(np.bitwise_or.reduce(rows))
        h, w = codes.shape
        p = self._pad
        out = {}
        for bit in range(len(self.names)):
            b = 1 << bit
            if not present & b:
                continue
            ys = np.flatnonzero(rows & b)
            xs = np.flatnonzero(cols & b)
            out[bit] = (max(0, int(xs[0]) - p), max(0, int(ys[0]) - p),
                        min(w, int(xs[-1]) + 1 + p), min(h, int(ys[-1]) + 1 + p))
        return out

    def _clean(self, roi: np.ndarray) -> np.ndarray:
        opened = cv2.morphologyEx(roi, cv2.MORPH_OPEN, self._open)
        return cv2.morphologyEx(opened, cv2.MORPH_CLOSE, self._close)

    def cleaned_masks(self, image: np.ndarray) -> dict[str, np.ndarray]:
        """Full-frame cleaned masks, pasted from the boxes (for comparison with the reference)."""
        codes = self.codes(image)
        boxes = self._boxes(codes)
        out = {}
        for bit, name in enumerate(self.names):
            full = np.zeros(codes.shape, np.uint8)
            if bit in boxes:
                x0, y0, x1, y1 = boxes[bit]
                full[y0:y1, x0:x1] = self._clean(self._bit_mask(codes[y0:y1, x0:x1], bit))
            out[name] = full
        return out

    def _fills(self, codes: np.ndarray) -> detection.Fills:
        colors = [(name, 1 << self.names.index(name)) for name in self._colors]

        def fills(contour) -> dict[str, float]:
            x, y, box = detection.inside(contour)
            h, w = box.shape
            values = codes[y:y + h, x:x + w][box]
            n = values.size
            return {name: np.count_nonzero(values & b) / n for name, b in colors}
        return fills

    def detect(self, image: np.ndarray, prior: DiscPrior | None = None) -> Result:
        """As :func:`reference.detect`."""
        h, w = image.shape[:2]
        codes = self.codes(image)
        fills = self._fills(codes)
        dets: list[detection.Detection] = []
        zone = None
        p = self.thresholds.detect
        for bit, (x0, y0, x1, y1) in self._boxes(codes).items():
            name = self.names[bit]
            box = self._clean(self._bit_mask(codes[y0:y1, x0:x1], bit))
            contours, _ = cv2.findContours(box, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE,
                                           offset=(x0, y0))
            if name == "drop_zone":
                zone = detection.zone(contours, p)
            else:
                dets += (detection.circles(contours, name, p, fills) if prior is None
                         else prior_tests.circles(contours, name, p, fills, prior, (w, h)))
        return Result(detection.by_distance(dets, w, h), zone)
