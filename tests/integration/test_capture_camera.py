"""The OpenCV capture camera (fleet/worker/capture.py) on a video file of simulated frames.

Frames rendered by the simulator's camera (discs of every colour at known ground positions,
2-3.5 m up) are written to a lossless FFV1 video (the camera path is under test, not a codec:
JPEG at quality 95 costs the default thresholds a quarter of the discs; see
docs/real-drones.md on calibrating on the real camera's frames); the
worker's camera path (``open_camera("file:...")`` with a lens file, ``read_nowait``, the fast
detector, :func:`fleet.worker.perception.observe`) must find the discs and put them where they
are on the ground.  Also: frames come in capture order with monotonic capture times and the
file's pace, the end of the file is seen, and `fleet vision calibrate --camera` grabs a frame.
"""

from __future__ import annotations

import json
import math
import time

import cv2
import numpy as np
import pytest

from fleet.sim.camera import Camera
from fleet.sim.camera_field import CLEAN
from fleet.sim.scenes import random_scene
from fleet.sim.texture_light import Light
from fleet.vision import thresholds
from fleet.vision.fast import FastDetector
from fleet.vision.prior import DiscPrior
from fleet.worker import capture, perception
from fleet.worker.camera import Frame, dumps_calibration, open_camera, scaled_model
from tests.wait import wait_for

W, H, FPS, N = 480, 360, 25.0, 12


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("video")
    lens = perception.Lens(scaled_model(W), W, H)
    cam = Camera(W, H, lens.model, texture_seed=0)
    rng = np.random.default_rng(16)
    path = tmp / "flight.mkv"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (W, H))
    assert out.isOpened()
    scenes = []
    for _ in range(N):
        scene = random_scene(rng, cam, (2.0, 3.5), light=Light(), zone_chance=0.0)
        # clean frames (no JPEG, blur, shadows, clutter): this tests the capture path, not the
        # detector under field effects (bench/vision_accuracy.py does that)
        out.write(cam.render(scene.pose, scene.world, scene.light, rng, effects=CLEAN).image)
        scenes.append(scene)
    out.release()
    lens_file = tmp / "lens.toml"
    lens_file.write_text(dumps_calibration(lens))
    return path, lens_file, scenes


def read_all(camera, timeout_s: float) -> list[Frame]:
    """Every frame to the video's end (the test judges what a timeout left it with)."""
    frames: list[Frame] = []

    def at_end() -> bool:
        f = camera.read_nowait()
        if f is not None:
            frames.append(f)
            return False
        return camera.eof
    try:
        wait_for(at_end, timeout_s, "the video's end", every_s=0.002)
    except AssertionError:
        pass
    return frames


def test_video_of_simulated_frames_through_the_worker_camera_path(video):
    path, lens_file, scenes = video
    t0 = time.monotonic()
    camera = open_camera(f"file:{path}", str(lens_file))
    try:
        assert camera.lens == perception.Lens(scaled_model(W), W, H)
        frames = read_all(camera, 10.0)
        stats = camera.statistics()
    finally:
        camera.close()
    assert stats["eof"] == 1 and stats["frames"] == N, stats
    assert len(frames) + stats["dropped"] == N
    assert len(frames) >= N // 2, stats  # the reader polls far faster than 25 Hz
    seqs = [f.seq for f in frames]
    assert seqs == sorted(set(seqs)) and seqs[-1] == N - 1
    stamps = [f.capture_s for f in frames]
    assert all(t0 <= a < b for a, b in zip(stamps, stamps[1:]))
    assert stamps[-1] - stamps[0] >= 0.8 * (seqs[-1] - seqs[0]) / FPS  # played at its pace

    detector = FastDetector(thresholds.DEFAULT)
    found = placed = total = 0
    for f in frames:
        assert f.image.shape == (H, W, 3) and f.image.dtype == np.uint8
        scene = scenes[f.seq]
        truth = {d.color: d for d in scene.world.discs}
        total += len(truth)
        p = scene.pose  # as the worker's vision thread does: the disc prior at this height
        result = detector.detect(f.image, DiscPrior(camera.lens.model,
                                                    p.u_m - scene.object_height_m))
        found += len({d.color for d in result.detections} & set(truth))
        sight = perception.observe(result, (p.e_m, p.n_m, p.u_m), p.yaw_rad, camera.lens, None,
                                   scene.object_height_m)
        if sight.seen:
            disc = truth[sight.color]
            placed += math.dist(sight.object_xy, (disc.e_m, disc.n_m)) < 0.25
    print(f"capture: {len(frames)} frames, {stats}; discs found {found}/{total}, "
          f"the object localised within 0.25 m in {placed}/{len(frames)} frames")
    assert found >= 0.75 * total  # the fast detector on these frames as rendered: 51 of 60
    assert placed >= 0.75 * len(frames)


def test_looping_video_and_bad_specs(video, tmp_path):
    path, lens_file, _ = video
    cam = capture.CaptureCamera(f"file:{path}?loop=1")
    try:
        wait_for(lambda: cam.wait_frame(2.0) is not None and cam.statistics()["rewinds"] >= 1,
                 10, "the looping video to rewind", every_s=0.0)
        assert cam.statistics()["rewinds"] >= 1 and not cam.eof
        assert cam.lens.width_px == W  # no lens file: the paper's lens at this width
    finally:
        cam.close()
    from fleet.errors import ConfigError

    with pytest.raises(ConfigError, match="no video file"):
        open_camera(f"file:{tmp_path}/none.avi", str(lens_file))
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(dumps_calibration(perception.Lens(scaled_model(640), 640, 480)))
    with pytest.raises(ConfigError, match="calibrated for 640x480 but"):
        open_camera(f"file:{path}", str(wrong))
    with pytest.raises(ConfigError, match="unknown camera backend 'usb' in 'usb:0'"):
        open_camera("usb:0")


def test_vision_calibrate_grabs_its_frame_from_the_camera(video, tmp_path, capsys):
    from fleet import cli

    path, _, scenes = video
    cam = Camera(W, H, scaled_model(W))
    disc = scenes[0].world.discs[0]
    x, y = cam.project(scenes[0].pose, disc.e_m, disc.n_m, disc.u_m)[:2]
    out = tmp_path / "th.toml"
    saved = tmp_path / "grab.png"
    rc = cli.main(["vision", "calibrate", "--camera", f"file:{path}", "--save-frame", str(saved),
                   "--color", disc.color, "--at", f"{int(round(float(x)))},{int(round(float(y)))}",
                   "--out", str(out)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["color"] == disc.color and doc["frame"]["seq"] == 0 and out.exists()
    assert cv2.imread(str(saved)).shape == (H, W, 3)
