"""Camera backends of the worker: pixels and the instant they were captured, nothing else.

The contract every backend keeps (the simulator's, a V4L2/OpenCV one, a bridge):

* ``lens``: the calibrated :class:`~fleet.worker.perception.Lens` the worker localises with,
  read from a calibration file (:func:`load_calibration`), never from whatever made the image;
* ``read_nowait() -> Frame | None``: each frame once, oldest first, of at most the last five
  not returned before (a worker that falls behind loses the older ones: the five absorb a
  burst of frames, never a backlog); never blocks;
* ``close()``; and ``statistics()`` (frames, gaps in ``seq``, bad input, reconnects).

:func:`open_camera` picks the backend from a spec: ``sim:<unix socket path or TCP port>`` is the
simulator's renderer (:mod:`fleet.sim.camera_server`) over :mod:`fleet.camera_wire`.
The simulator's frames are rendered from the vehicle's true pose, so the image disagrees with
the worker's estimate exactly as a real camera's would.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from fleet.errors import ConfigError
from fleet.vision.model import GroundModel
from fleet.worker.perception import Lens

PAPER_WIDTH_PX = 640
DEFAULT_CALIBRATION = Path(__file__).resolve().parent.parent.parent / "deploy" / "camera-sim.toml"


@dataclass(frozen=True)
class Frame:
    image: np.ndarray  # H x W x 3 BGR uint8
    capture_s: float  # exposure instant on this host's time.monotonic() clock
    seq: int  # grows by one per frame taken; a gap is a frame dropped before it reached us


class Calibration(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A camera's calibration file: image size and the fitted pixel-to-ground model."""

    width_px: int
    height_px: int
    model: GroundModel
    source: str = ""  # how it was made (the field tool's fit, a lab bench)

    def lens(self) -> Lens:
        return Lens(self.model, self.width_px, self.height_px)


def scaled_model(width_px: int, model: GroundModel = GroundModel()) -> GroundModel:
    """The same lens at another image width: r scales by k, so a -> a / k^2, b -> b / k."""
    k = width_px / PAPER_WIDTH_PX
    return GroundModel(model.a_cm_px2 / (k * k), model.b_cm_px / k, model.calib_alt_m)


def load_calibration(path: str | Path) -> Calibration:
    from fleet.tomlfile import convert_toml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError("--camera-calibration", f"cannot read {p}: {exc.strerror}") from None
    cal = convert_toml(text, Calibration, str(p))
    if cal.width_px <= 0 or cal.height_px <= 0:
        raise ConfigError("$.width_px", f"image size must be positive, got "
                                        f"{cal.width_px}x{cal.height_px}", str(p))
    return cal


def dumps_calibration(lens: Lens, source: str = "") -> str:
    """A calibration file for ``lens`` (what :func:`load_calibration` reads)."""
    m = lens.model
    return (f"width_px = {lens.width_px}\nheight_px = {lens.height_px}\nsource = {source!r}\n\n"
            f"[model]\na_cm_px2 = {m.a_cm_px2!r}\nb_cm_px = {m.b_cm_px!r}\n"
            f"calib_alt_m = {m.calib_alt_m!r}\n")


CAPTURE_PREFIXES = ("v4l2:", "file:", "gst:")  # OpenCV's capture (fleet.worker.capture)


def open_camera(spec: str, calibration: str | Path | None = None, **kw):
    """The backend named by ``spec`` with the lens of ``calibration`` (a file path; the simulated
    camera's default is ``deploy/camera-sim.toml``, a real camera must name its own)."""
    kind, _, where = spec.partition(":")
    if spec.startswith(CAPTURE_PREFIXES):
        if calibration is None:
            raise ConfigError("--camera-calibration", f"a real camera ({spec}) needs its "
                                                      "calibration file (docs/worker.md)")
        from fleet.worker.capture import CaptureCamera

        return CaptureCamera(spec, load_calibration(calibration).lens(), **kw)
    cal = load_calibration(calibration or DEFAULT_CALIBRATION)
    if kind == "sim":
        if not where:
            raise ConfigError("--camera", "expected sim:<socket path or port>, got 'sim'")
        from fleet.worker.camera_socket import SocketCamera

        return SocketCamera(where, cal.lens(), **kw)
    raise ConfigError("--camera", f"unknown camera backend {kind!r} in {spec!r} (this build "
                                  f"has: sim:<socket path or port>, {', '.join(CAPTURE_PREFIXES)}"
                                  "...)")
