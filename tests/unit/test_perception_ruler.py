"""The last metres of a pick are measured by the disc's own size: rendered through the
simulator's real lens and localised with the six-point field calibration, a disc 5 cm off
the camera axis at 0.4 to 1.2 m above it is placed within 1.5 cm; the lens model alone
under-reported that offset by up to 40 %."""

from __future__ import annotations

import math

import pytest

from fleet.sim.camera import Camera, Pose
from fleet.sim.lens import field_lens
from fleet.sim.world import Disc, World
from fleet.vision import thresholds as vth
from fleet.vision.fast import FastDetector
from fleet.vision.localise import ruler_offset
from fleet.vision.prior import DiscPrior
from fleet.worker import perception
from fleet.worker.camera import load_calibration
from tests.conftest import ROOT

W, H, TOP = 480, 360, 0.3


def test_the_ruler_scales_pixels_by_the_discs_own_radius():
    assert ruler_offset(239.5, 179.5, 20.0, 0.1, W, H) == (0.0, 0.0)
    x, y = ruler_offset(239.5 + 10, 179.5 - 20, 20.0, 0.1, W, H)  # right and up the image
    assert x == pytest.approx(0.05) and y == pytest.approx(0.10)  # right and forward


@pytest.fixture(scope="module")
def rig():
    real = field_lens(W, H)
    cal = load_calibration(ROOT / "deploy" / "camera-sim.toml")
    return (Camera(W, H, real.model, texture_seed=0, lens=real),
            perception.Lens(cal.model, W, H), FastDetector(vth.DEFAULT))


def _placement_error(rig, world, off: tuple[float, float], above_m: float, k: int) -> float:
    """How far from the disc (at the origin) perception places it, seen from ``off`` at
    ``above_m`` over its top."""
    camera, lens, detector = rig
    cam = (off[0], off[1], TOP + above_m)
    frame = camera.render(Pose(*cam, 0.4), world, rng=k)
    result = detector.detect(frame.image, DiscPrior(lens.model, above_m))
    fixes = perception.localise(result, cam, 0.4, lens, TOP)
    assert fixes, f"no disc seen from {above_m} m"
    return math.hypot(fixes[0].e_m, fixes[0].n_m)


@pytest.mark.parametrize("above_m", [0.4, 0.7, 1.2])
def test_a_disc_close_below_is_placed_by_its_own_size(rig, above_m):
    world = World([Disc(0, "red", 0.0, 0.0, TOP)], [])
    for k, (dx, dy) in enumerate([(0.05, 0.0), (0.0, -0.05), (-0.035, 0.035)]):
        err = _placement_error(rig, world, (dx, dy), above_m, k)
        assert err <= 0.015, f"{above_m} m above, {dx:+.3f} {dy:+.3f} off: {100 * err:.1f} cm"


@pytest.mark.parametrize("above_m", [0.28, 0.35, 0.45])
def test_in_the_last_half_metre_a_disc_well_off_the_axis_is_placed_by_its_own_size(rig, above_m):
    """At the hover over the disc (8 cm above its top, the lens 28 cm) a gust puts it 10-20 cm
    off: the ruler still measures it (the lens model alone placed it a third short there)."""
    world = World([Disc(0, "red", 0.0, 0.0, TOP)], [])
    for k, (dx, dy) in enumerate([(0.1, 0.0), (0.0, 0.1), (-0.07, 0.07), (0.15, 0.0),
                                  (0.12, -0.1)]):
        err = _placement_error(rig, world, (dx, dy), above_m, k)
        assert err <= 0.02, f"{above_m} m above, {dx:+.3f} {dy:+.3f} off: {100 * err:.1f} cm"
