"""Camera backends of the worker: something that gives the latest downward image.

A backend offers ``lens`` (a :class:`~fleet.worker.perception.Lens`: the pixel-to-ground model
and image size the localisation needs), ``frame_nowait(pose, yaw_rad)`` (the newest BGR image, or
None when there is none yet; never blocks on the world) and ``close()``.

``sim``: renders with :class:`fleet.sim.camera.Camera` (the simulator's real, distorted lens and
field effects; the worker's ``lens`` is only the model fitted from a few calibration points, as
``fleet vision fit-camera`` makes it) from the vehicle pose that the worker
reads from PX4 telemetry and from the simulated world's disc states, which it asks the simulator
for over the world channel (:mod:`fleet.sim.world_link`, UDP on 127.0.0.1).  The image is
480 x 360 by default (the paper's lens model scaled: about half the cost of a full frame, and discs 2.5 m off the track at 3 m are still found);
``--camera-size 640x480`` renders the paper's full frame.

``v4l2:DEVICE``, ``file:VIDEO``, ``gst:PIPELINE``: a real camera through OpenCV's capture, with
the lens of a calibration file (:mod:`fleet.worker.capture`).
"""

from __future__ import annotations

import numpy as np

from fleet.vision.model import GroundModel
from fleet.worker.perception import Lens

PAPER_WIDTH_PX = 640


def scaled_model(width_px: int, model: GroundModel = GroundModel()) -> GroundModel:
    """The same lens at another image width: r scales by k, so a -> a / k^2, b -> b / k."""
    k = width_px / PAPER_WIDTH_PX
    return GroundModel(model.a_cm_px2 / (k * k), model.b_cm_px / k, model.calib_alt_m)


class SimCamera:
    def __init__(self, world_port: int, width_px: int = 480, height_px: int = 360,
                 seed: int = 0, query_every: int = 2) -> None:
        from fleet.sim import lens as sim_lens
        from fleet.sim.camera import Camera
        from fleet.sim.texture_light import Light
        from fleet.sim.world_link import WorldClient

        real = sim_lens.field_lens(width_px, height_px)
        self.lens = Lens(sim_lens.fitted_model(real, seed).model, width_px, height_px)
        self._cam = Camera(width_px, height_px, real.model, texture_seed=0, lens=real)
        self._light = Light()
        self._rng = np.random.default_rng(seed)
        self._world = WorldClient(world_port)
        self._every = max(1, query_every)
        self._n = 0
        self.frames = 0

    def wait_world(self, timeout_s: float) -> bool:
        return self._world.wait_snapshot(timeout_s) is not None

    def frame_nowait(self, pose: tuple[float, float, float], yaw_rad: float):
        from fleet.sim.camera import Pose

        if self._n % self._every == 0:
            self._world.query_nowait()
        self._n += 1
        snap = self._world.latest_nowait()
        if snap is None or pose[2] <= 0.05:
            return None
        self.frames += 1
        frame = self._cam.render(Pose(pose[0], pose[1], pose[2], yaw_rad), snap.world(),
                                 self._light, self._rng)
        return frame.image

    def statistics(self) -> dict[str, int]:
        return {"frames": self.frames, **self._world.statistics()}

    def close(self) -> None:
        self._world.close()


def open_camera(kind: str, world_port: int, size: tuple[int, int], seed: int,
                lens_file: str | None = None):
    if kind == "sim":
        return SimCamera(world_port, size[0], size[1], seed)
    from fleet.worker import capture

    if kind.startswith(capture.PREFIXES):
        return capture.open_capture(kind, lens_file)
    from fleet.errors import ConfigError

    raise ConfigError("--camera", f"unknown camera backend {kind!r} (this build has: sim, "
                                  f"{', '.join(p + '...' for p in capture.PREFIXES)})")
