"""The worker's camera path on a real Unix socket: the frame wire and the ``sim:`` backend,
localisation with the pose at the capture instant, and the vision thread off the 20 Hz loop (a
deliberately slow detector delays no set-point; a detector that raises ends the worker with a
line naming the thread)."""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time

import cv2
import numpy as np
import pytest

from fleet.mission import fsm
from fleet.mission.coverage import Lane
from fleet.sim.camera import DISC_BGR, Pose as CamPose, project
from fleet.vision.fast import FastDetector
from fleet.vision.thresholds import DEFAULT
from fleet import camera_wire
from fleet.worker.camera import (DEFAULT_CALIBRATION, Frame, load_calibration, open_camera,
                                 scaled_model)
from fleet.worker.frames import HomeFrame
from fleet.worker.pose_history import Pose, PoseHistory
from fleet.worker.shell import Worker
from fleet.worker.vision_loop import VisionLoop, VisionThreadError
from tests.conftest import wait_for
from tests.unit.test_worker import FakeClient, FakeGripper, LoopLink

W, H = 480, 360


class FrameSource:
    """The camera's side of the wire in a thread: sends ``image`` at ``fps`` with gaps in seq."""

    def __init__(self, path: str, image: np.ndarray, fps: float = 15.0, skip_every: int = 0):
        self.server = camera_wire.listen(path)
        self.image, self.period, self.skip = image, 1.0 / fps, skip_every
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        self.server.settimeout(5.0)
        conn, _ = self.server.accept()
        seq = 0
        with conn:
            while not self.stop.is_set():
                seq += 1
                if self.skip and seq % self.skip == 0:
                    continue  # a dropped frame: a gap in seq
                try:
                    conn.sendall(camera_wire.pack_header(seq, time.monotonic() - 0.2, self.image))
                    conn.sendall(self.image.tobytes())
                except OSError:
                    return
                self.stop.wait(self.period)

    def close(self):
        self.stop.set()
        self.thread.join(5.0)
        self.server.close()


def test_sim_backend_reads_pixels_capture_instants_and_counts_gaps(tmp_path):
    img = np.full((H, W, 3), 77, np.uint8)
    src = FrameSource(str(tmp_path / "c.sock"), img, fps=50.0, skip_every=5)
    cam = open_camera(f"sim:{tmp_path / 'c.sock'}")
    try:
        assert (cam.lens.width_px, cam.lens.height_px) == (W, H)  # from the calibration file
        frames = []

        def twelve() -> bool:
            f = cam.read_nowait()
            if f is not None:
                frames.append(f)
            return len(frames) >= 12
        wait_for(twelve, 10.0, "12 frames", every_s=0.002)
        assert all(isinstance(f, Frame) and f.image.shape == (H, W, 3) and f.image[0, 0, 0] == 77
                   for f in frames)
        assert all(a.seq < b.seq for a, b in zip(frames, frames[1:]))  # each handed out once
        assert all(0.19 < time.monotonic() - f.capture_s < 5 for f in frames[-1:])
        st = cam.statistics()
        assert st["gaps"] >= 2 and st["connects"] == 1
    finally:
        cam.close()
        src.close()


@contextlib.contextmanager
def served_camera(tmp_path):
    """A ``sim:`` camera and the listening socket it connects to (a renderer's place), closed
    after."""
    path = str(tmp_path / "c.sock")
    server = camera_wire.listen(path)
    server.settimeout(5.0)
    cam = open_camera(f"sim:{path}")
    try:
        yield cam, server
    finally:
        cam.close()
        server.close()


def test_a_wrong_size_or_a_garbage_stream_is_counted_never_a_crash(tmp_path):
    with served_camera(tmp_path) as (cam, server):
        conn, _ = server.accept()
        small = np.zeros((10, 20, 3), np.uint8)
        conn.sendall(camera_wire.pack_header(1, time.monotonic(), small) + small.tobytes())
        wait_for(lambda: cam.statistics()["bad_size"] == 1, 5.0, "the wrong size counted")
        conn.sendall(b"not a frame header at all, just bytes" * 2)
        wait_for(lambda: cam.statistics()["bad_stream"] == 1, 5.0, "the garbage counted")
        conn.close()
        conn, _ = server.accept()  # it reconnects
        wait_for(lambda: cam.statistics()["connects"] >= 2, 5.0, "a reconnection")
        conn.close()
        assert cam.read_nowait() is None


def test_a_burst_of_frames_is_handed_out_in_order_and_only_the_last_five_kept(tmp_path):
    """Frames that arrive together (a renderer or a vision thread descheduled a moment) are
    each handed out, oldest first; of a burst longer than the queue the oldest are missed."""
    with served_camera(tmp_path) as (cam, server):
        conn, _ = server.accept()
        img = np.full((H, W, 3), 5, np.uint8)
        for seq in range(1, 8):
            conn.sendall(camera_wire.pack_header(seq, time.monotonic(), img) + img.tobytes())
        wait_for(lambda: cam.statistics()["frames"] == 7, 5.0, "seven frames read")
        got = []
        while (f := cam.read_nowait()) is not None:
            got.append(f.seq)
        assert got == [3, 4, 5, 6, 7] and cam.statistics()["missed"] == 2
        conn.close()


def _disc_frame(cam_pose: CamPose, disc_e: float, disc_n: float) -> np.ndarray:
    """A red disc of 0.1 m radius on its stand's top (0.3 m), drawn where the lens puts it
    (a flat drawing: building the simulator's full camera takes seconds on a busy machine)."""
    model = scaled_model(W)
    img = np.full((H, W, 3), 90, np.uint8)
    cx, cy = project(model, (W - 1) / 2, (H - 1) / 2, cam_pose, [disc_e], [disc_n], [0.3])
    ex, ey = project(model, (W - 1) / 2, (H - 1) / 2, cam_pose, [disc_e + 0.1], [disc_n], [0.3])
    r = max(3, int(round(math.hypot(ex[0] - cx[0], ey[0] - cy[0]))))
    cv2.circle(img, (int(round(cx[0])), int(round(cy[0]))), r, DISC_BGR["red"], -1)
    return img


def test_a_frame_is_localised_with_the_pose_at_its_capture_not_at_its_arrival(tmp_path):
    """Flying east at 2 m/s, a frame exposed 0.2 s before it is processed: localised with the
    pose of its capture instant the disc is where it is; with the newest pose 0.4 m off."""
    poses = PoseHistory()
    for k in range(61):
        t = 100.0 + k * 0.05
        poses.add(t, Pose(2.0 * (t - 100.0), 0.0, 2.8, 0.0, 0.0, 0.0))
    capture = 102.8
    image = _disc_frame(CamPose(2.0 * 2.8, 0.0, 3.0, 0.0), 6.4, 0.5)

    class OneFrame:
        lens = load_calibration(DEFAULT_CALIBRATION).lens()

    vl = VisionLoop(OneFrame(), FastDetector(DEFAULT), poses, 0.3, 0.2)
    vl._process(Frame(image, capture, 1))
    [fix] = vl.latest_nowait().fixes
    assert math.dist((fix.e_m, fix.n_m), (6.4, 0.5)) < 0.08
    vl._process(Frame(image, 103.0, 2))  # as if it were exposed when it arrived
    [late] = vl.latest_nowait().fixes
    assert math.dist((late.e_m, late.n_m), (6.4, 0.5)) > 0.3


class TimedLink(LoopLink):
    def __init__(self, pos):
        super().__init__(pos)
        self.times: list[float] = []

    def set_position_enu(self, e, n, u, yaw_rad=None, vel_enu_m_s=None):
        self.times.append(time.monotonic())
        super().set_position_enu(e, n, u, yaw_rad, vel_enu_m_s)


class SlowDetector:
    """The real detector behind a deliberate stall per frame (or an exception)."""

    def __init__(self, stall_s: float = 1.0, fail: bool = False):
        self.inner = None if fail else FastDetector(DEFAULT)
        self.stall_s, self.fail, self.calls = stall_s, fail, 0

    def detect(self, image, prior=None):
        self.calls += 1
        if self.fail:
            raise ValueError("detector broke")
        time.sleep(self.stall_s)
        return self.inner.detect(image, prior)


def _worker(tmp_path, detector):
    path = str(tmp_path / "c.sock")
    src = FrameSource(path, _disc_frame(CamPose(5.0, 5.0, 3.2, 0.0), 5.5, 5.0), fps=15.0)
    cam = open_camera(f"sim:{path}")
    cfg = fsm.MissionConfig(wait_xy=(0.0, 6.0), drop_xy=(0.0, 0.0), home_xy=(0.0, 12.0))
    st = fsm.MissionState(mode="search", lanes=(Lane(0, (5.0, 5.0), (5.0, 25.0)),))
    link = TimedLink((5.0, 5.0, 3.0))
    w = Worker(1, link, cam, detector, FakeGripper(), FakeClient(), HomeFrame(0.0, 0.0, 22.3, 39.1),
               cfg, st, "drop", (-2.0, -2.0, 2.0, 2.0), 0.3, 10.0)
    return w, link, src, cam


@pytest.mark.timeout(60)
def test_a_slow_detector_delays_no_setpoint(tmp_path):
    """The detector stalls 1 s a frame; inline, every frame would stop the loop for 1 s.  The
    bounds are half of that, so a busy machine's own scheduling does not fail the test."""
    det = SlowDetector(1.0)
    w, link, src, cam = _worker(tmp_path, det)
    stop = threading.Event()
    runner = threading.Thread(target=w.run, args=(stop,))
    try:
        t0 = time.monotonic()
        runner.start()
        wait_for(lambda: det.calls >= 3, 30.0, "three slow frames")
        stop.set()
        runner.join(10.0)
        span = time.monotonic() - t0
    finally:
        stop.set()
        cam.close()
        src.close()
    gaps = [b - a for a, b in zip(link.times, link.times[1:])]
    assert max(gaps) < 0.5, f"set-point gaps: max {max(gaps):.3f} s"
    assert len(link.times) > 0.5 * 20 * span, f"{len(link.times)} set-points in {span:.1f} s"
    vs = w.vision.statistics()
    assert vs["frames"] >= 2 and vs["max_detect_ms"] >= 1000  # it was slow, in its own thread
    assert w.stats["seen"] >= 1  # and its results still reached the FSM


@pytest.mark.timeout(60)
def test_a_detector_that_raises_ends_the_worker_with_a_line_naming_the_thread(tmp_path, caplog):
    det = SlowDetector(fail=True)
    w, link, src, cam = _worker(tmp_path, det)
    stop = threading.Event()
    try:
        with caplog.at_level(logging.ERROR, logger="fleet.worker.vision"):
            with pytest.raises(VisionThreadError, match="worker thread 'vision' died: "
                                                        "ValueError\\('detector broke'\\)"):
                w.run(stop)  # the owner loop raises; the process's main exits non-zero
    finally:
        stop.set()
        cam.close()
        src.close()
    assert any("worker thread 'vision' died" in r.getMessage() for r in caplog.records)
    assert not w.vision._thread.is_alive()
