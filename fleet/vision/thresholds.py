"""Colour thresholds and detector parameters: typed records, defaults, TOML in and out.

Values are in OpenCV's 8-bit conventions: LAB as (L*255/100, a+128, b+128); HLS as (H/2 in
0..179, L, S); RGB as (R, G, B).  A hue range whose low end is above its high end wraps through 0
(red).  The file looks like ``deploy/thresholds.toml``::

    [colors.red]
    lab_lo = [0, 170, 150]
    ...
    [drop_zone]
    ...
    [detect]
    min_radius_px = 3.0

Parsing is strict (unknown fields fail with their path).  Only :func:`loads`/:func:`dumps` here;
the CLI does the file I/O.
"""

from __future__ import annotations


import msgspec


Triple = tuple[int, int, int]


class ColorThresholds(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    lab_lo: Triple
    lab_hi: Triple
    hls_lo: Triple
    hls_hi: Triple
    rgb_lo: Triple
    rgb_hi: Triple


class DetectParams(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    min_radius_px: float = 3.0  # smaller circles are noise
    open_px: int = 2  # opening kernel (removes specks; 3 would erase far, foreshortened discs)
    close_px: int = 5  # elliptical closing kernel (fills glints)
    # contour area over circle area; low because the wide lens foreshortens discs at the image
    # edge to about a third of their enclosing circle (raggedness is min_solidity's job)
    min_score: float = 0.1
    zone_min_area_px: float = 400.0  # smallest drop zone blob
    min_area_px: float = 20.0  # contour area; a disc 2.5 px in radius (counted ones are >= 5 px)
    min_solidity: float = 0.4  # contour area over its convex hull's; grass clumps are ragged
    min_fill: float = 0.67  # fraction of the blob its colour's raw (pre-morphology) mask fills
    # with a disc prior (the altitude, the lens and the disc's size; fleet.vision.prior): each
    # semi-axis of the blob's moment ellipse over the expected one, within [size_lo, size_hi]
    size_lo: float = 0.5
    size_hi: float = 1.4
    prior_min_solidity: float = 0.35  # fragments' area over their hull's (glints notch discs)
    max_axis_deg: float = 35.0  # major axis off the expected one (when both are elongated)
    prior_min_fill: float = 0.4  # the colour's raw mask over the hull (a glint's bloom is not)
    prior_near_frac: float = 0.25  # expected semi-axis over the frame: nearer, shape tests off


class Thresholds(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    colors: dict[str, ColorThresholds]
    drop_zone: ColorThresholds | None = None
    detect: DetectParams = DetectParams()


def _t(lab_lo, lab_hi, hls_lo, hls_hi, rgb_lo, rgb_hi) -> ColorThresholds:
    return ColorThresholds(lab_lo, lab_hi, hls_lo, hls_hi, rgb_lo, rgb_hi)


# Centred (tolerance 12) on the simulated discs in neutral light; deploy/thresholds.toml holds
# the same values and a test keeps the two equal.
DEFAULT = Thresholds(
    colors={
        "red": _t((0, 176, 157), (228, 200, 181), (168, 0, 55), (12, 235, 255),
                  (163, 6, 6), (223, 66, 66)),
        "green": _t((32, 60, 161), (255, 84, 185), (53, 0, 44), (77, 220, 255),
                    (6, 135, 27), (66, 195, 87)),
        "blue": _t((0, 133, 61), (220, 157, 85), (96, 0, 72), (120, 224, 255),
                   (0, 59, 153), (56, 119, 213)),
        "yellow": _t((85, 110, 194), (255, 134, 218), (14, 6, 82), (38, 246, 255),
                     (196, 170, 0), (255, 230, 56)),
        "orange": _t((38, 159, 181), (255, 183, 205), (1, 10, 98), (25, 250, 255),
                     (207, 85, 0), (255, 145, 53)),
    },
    drop_zone=_t((0, 160, 80), (205, 184, 104), (131, 0, 2), (155, 212, 242),
                 (86, 18, 106), (146, 78, 166)),
)


def loads(text: str, source: str | None = None) -> Thresholds:
    """Parse a thresholds TOML document; errors name the bad field's path."""
    from fleet.tomlfile import convert_toml

    return convert_toml(text, Thresholds, source)


def _triple(v: Triple) -> str:
    return "[" + ", ".join(str(int(x)) for x in v) + "]"


def _table(name: str, t: ColorThresholds) -> list[str]:
    lines = [f"[{name}]"]
    for field in ColorThresholds.__struct_fields__:
        lines.append(f"{field} = {_triple(getattr(t, field))}")
    return lines + [""]


def dumps(th: Thresholds) -> str:
    """TOML text for ``th`` (the inverse of :func:`loads`)."""
    lines = ["# fleet vision thresholds (OpenCV 8-bit LAB, HLS; RGB in R,G,B order)", ""]
    for name, t in th.colors.items():
        lines += _table(f"colors.{name}", t)
    if th.drop_zone is not None:
        lines += _table("drop_zone", th.drop_zone)
    lines.append("[detect]")
    for field in DetectParams.__struct_fields__:
        lines.append(f"{field} = {getattr(th.detect, field)!r}")
    return "\n".join(lines) + "\n"


def with_color(th: Thresholds, name: str, t: ColorThresholds) -> Thresholds:
    """``th`` with colour ``name`` (or ``drop_zone``) replaced by ``t``."""
    if name == "drop_zone":
        return msgspec.structs.replace(th, drop_zone=t)
    return msgspec.structs.replace(th, colors={**th.colors, name: t})
