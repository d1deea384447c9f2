"""The drop zone as the downward camera sees it: the offset of its fixes to the surveyed centre
(fleet.mission.zone_sight), and its centre localised from frames of the simulator's real lens
with the six-point field calibration (fleet.worker.perception.locate_zone)."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.mission import zone_sight as zs
from fleet.sim.camera import Camera, Pose
from fleet.sim.lens import field_lens
from fleet.sim.texture_light import Light
from fleet.sim.world import DropZone, World
from fleet.vision import thresholds as vth
from fleet.vision.fast import FastDetector
from fleet.worker import perception
from fleet.worker.camera import load_calibration
from tests.conftest import ROOT

SURVEYED = (0.0, -15.0)
BOX = (-2.0, -17.0, 2.0, -13.0)


def test_no_fix_no_offset():
    s = zs.ZoneSight()
    assert zs.drop_xy(s, SURVEYED, 10.0) is None
    assert zs.box(s, BOX, 10.0) == BOX


def test_the_first_fix_is_taken_whole_then_low_passed():
    s = zs.fold(zs.ZoneSight(), (1.0, -14.0), SURVEYED, 5.0)
    assert zs.drop_xy(s, SURVEYED, 5.1) == pytest.approx((1.0, -14.0))
    s = zs.fold(s, (2.0, -14.0), SURVEYED, 5.2)
    assert zs.drop_xy(s, SURVEYED, 5.3) == pytest.approx((1.3, -14.0))
    assert zs.box(s, BOX, 5.3) == pytest.approx((-0.7, -16.0, 3.3, -12.0))


def test_a_repeated_or_older_fix_counts_once():
    s = zs.fold(zs.ZoneSight(), (1.0, -14.0), SURVEYED, 5.0)
    assert zs.fold(s, (3.0, -14.0), SURVEYED, 5.0) == s
    assert zs.fold(s, (3.0, -14.0), SURVEYED, 4.0) == s


def test_a_fix_too_far_to_be_the_zone_is_refused():
    s = zs.fold(zs.ZoneSight(), (9.0, -15.0), SURVEYED, 5.0)
    assert s.fixes == 0 and s.refused == 1 and zs.drop_xy(s, SURVEYED, 5.0) is None


def test_an_old_offset_is_not_used_and_a_fix_after_it_is_taken_whole():
    cfg = zs.ZoneSightConfig(fresh_s=30.0)
    s = zs.fold(zs.ZoneSight(), (1.0, -14.0), SURVEYED, 5.0, cfg)
    assert zs.drop_xy(s, SURVEYED, 35.0, cfg) is not None
    assert zs.drop_xy(s, SURVEYED, 35.1, cfg) is None
    s = zs.fold(s, (-1.0, -15.5), SURVEYED, 40.0, cfg)
    assert zs.drop_xy(s, SURVEYED, 40.0, cfg) == pytest.approx((-1.0, -15.5))


W, H = 480, 360


@pytest.fixture(scope="module")
def rig():
    real = field_lens(W, H)
    cal = load_calibration(ROOT / "deploy" / "camera-sim.toml")
    world = World([], [DropZone("z", SURVEYED[0], SURVEYED[1], 4.0, 4.0)])
    return (Camera(W, H, real.model, texture_seed=0, lens=real), perception.Lens(cal.model, W, H),
            FastDetector(vth.DEFAULT), world)


@pytest.mark.parametrize("e, n, h, yaw, tol_m", [
    (0.0, -15.0, 2.4, 0.0, 0.1),  # over it at the release height
    (0.3, -15.4, 2.4, 0.0, 0.1),
    (0.0, -12.0, 3.4, 0.0, 0.35),  # 3 m off at search height: the fit under-reports a little
    (-1.0, -13.0, 3.4, 0.0, 0.35),
])
def test_the_zone_is_located_from_a_frame_that_shows_it_whole(rig, e, n, h, yaw, tol_m):
    cam, lens, det, world = rig
    frame = cam.render(Pose(e, n, h, yaw), world, Light(), np.random.default_rng(1))
    xy = perception.locate_zone(det.detect(frame.image), (e, n, h), yaw, lens, (4.0, 4.0))
    assert xy is not None
    assert np.hypot(xy[0] - SURVEYED[0], xy[1] - SURVEYED[1]) <= tol_m


def test_the_fix_carries_the_estimates_bias(rig):
    """The camera sees the true world; the drone localises with its estimate (bias 1.2, -0.7 m):
    the zone's fix is off by the bias, in the frame the drone flies in."""
    cam, lens, det, world = rig
    true, bias = (0.4, -14.6, 2.4), (1.2, -0.7)
    frame = cam.render(Pose(*true, 0.0), world, Light(), np.random.default_rng(2))
    est = (true[0] + bias[0], true[1] + bias[1], true[2])
    xy = perception.locate_zone(det.detect(frame.image), est, 0.0, lens, (4.0, 4.0))
    assert xy == pytest.approx((SURVEYED[0] + bias[0], SURVEYED[1] + bias[1]), abs=0.1)


def test_a_zone_cut_by_the_frames_edge_or_of_the_wrong_size_is_no_fix(rig):
    cam, lens, det, world = rig
    frame = cam.render(Pose(1.5, -16.6, 2.4, 0.0), world, Light(), np.random.default_rng(3))
    assert perception.locate_zone(det.detect(frame.image), (1.5, -16.6, 2.4), 0.0, lens,
                                  (4.0, 4.0)) is None
    frame = cam.render(Pose(0.0, -15.0, 2.4, 0.0), world, Light(), np.random.default_rng(4))
    result = det.detect(frame.image)
    assert perception.locate_zone(result, (0.0, -15.0, 2.4), 0.0, lens, (4.0, 4.0)) is not None
    assert perception.locate_zone(result, (0.0, -15.0, 2.4), 0.0, lens, (10.0, 10.0)) is None
    assert perception.locate_zone(None, (0.0, -15.0, 2.4), 0.0, lens) is None
