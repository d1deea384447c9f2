"""The worker's vision thread: camera frames to localised discs, off the 20 Hz control loop.

The thread (``vision``) takes each new frame from the camera backend (``read_nowait``), runs
the detector, looks up the pose at the frame's capture instant (:class:`PoseHistory`) and
localises every detection with it (:func:`fleet.worker.perception.localise`), and the drop
zone's centre when the frame shows it whole (:func:`fleet.worker.perception.locate_zone`).  The newest
result is kept as a :class:`Look`; the owner loop reads it on its own tick and never waits for
it, so a slow frame delays no set-point, no FSM step and no lease fence.  A frame whose
capture instant is outside the pose history (too old, or the clock is off) is dropped and
counted.  An exception ends the thread with a log line naming it; :meth:`VisionLoop.check`
raises it in the owner, which ends the process non-zero.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from fleet import log
from fleet.errors import FleetError
from fleet.vision.prior import DiscPrior
from fleet.worker import perception
from fleet.worker.pose_history import PoseHistory, camera_position

_log = log.get("fleet.worker.vision")
POLL_S = 0.005


class VisionThreadError(FleetError):
    """The worker's vision thread died."""


@dataclass(frozen=True)
class Look:
    fixes: tuple[perception.Fix, ...]  # localised discs, nearest the image centre first
    capture_s: float
    seq: int
    done_s: float  # when the result was ready (monotonic)
    zone_xy: tuple[float, float] | None = None  # the drop zone's centre, when seen whole


class VisionLoop:
    def __init__(self, camera, detector, poses: PoseHistory, object_height_m: float,
                 camera_above_pad_m: float, name: str = "vision",
                 zone_size_m: tuple[float, float] | None = None) -> None:
        self.camera, self.detector, self.poses = camera, detector, poses
        self.zone_size_m = zone_size_m  # the drop zone's width and length (what it looks like)
        self.object_height_m, self.above_pad_m = object_height_m, camera_above_pad_m
        self.name = name
        self._latest: Look | None = None
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self._thread: threading.Thread | None = None
        self.stats = {"frames": 0, "no_pose": 0, "detect_s": 0.0, "max_detect_s": 0.0,
                      "thread_cpu_s": 0.0, "zone_fixes": 0}

    def start(self) -> None:
        self._thread = threading.Thread(target=self._guard, name=self.name, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def check(self) -> None:
        if self._failure is not None:
            raise VisionThreadError(f"worker thread {self.name!r} died: "
                                    f"{self._failure!r}") from self._failure

    def latest_nowait(self) -> Look | None:
        return self._latest  # one reference read: atomic

    def statistics(self) -> dict:
        st = dict(self.stats)
        st["detect_ms_mean"] = round(1000 * st.pop("detect_s") / max(1, st["frames"]), 1)
        st["max_detect_ms"] = round(1000 * st.pop("max_detect_s"), 1)
        st["thread_cpu_s"] = round(st["thread_cpu_s"], 2)  # this thread's CPU time, polls included
        return st

    # -- the thread -----------------------------------------------------------------------------
    def _guard(self) -> None:
        try:
            while not self._stop.is_set():
                frame = self.camera.read_nowait()
                if frame is None:
                    self._stop.wait(POLL_S)
                else:
                    self._process(frame)
                self.stats["thread_cpu_s"] = time.thread_time()
        except BaseException as exc:  # reaches the owner loop through check()
            self._failure = exc
            _log.exception("worker thread %r died", self.name)

    def _process(self, frame) -> None:
        pose = self.poses.at(frame.capture_s)
        if pose is None:
            self.stats["no_pose"] += 1
            return
        cam = camera_position(pose, self.above_pad_m)
        # the disc's expected size in the image, from the lens and the height at capture time
        prior = DiscPrior(self.camera.lens.model, cam[2] - self.object_height_m)
        t0 = time.monotonic()
        result = self.detector.detect(frame.image, prior)
        dt = time.monotonic() - t0
        st = self.stats
        st["frames"] += 1
        st["detect_s"] += dt
        st["max_detect_s"] = max(st["max_detect_s"], dt)
        fixes = perception.localise(result, cam, pose.yaw_rad, self.camera.lens,
                                    self.object_height_m)
        zone_xy = perception.locate_zone(result, cam, pose.yaw_rad, self.camera.lens,
                                         self.zone_size_m)
        st["zone_fixes"] += zone_xy is not None
        self._latest = look = Look(tuple(fixes), frame.capture_s, frame.seq, time.monotonic(),
                                   zone_xy)
        if st["frames"] == 1:
            _log.info("vision: first frame (seq %d) localised %.0f ms after its capture",
                      frame.seq, 1000 * (look.done_s - frame.capture_s))
