"""The localisation chain: scaling, yaw, the fit, and the two mistakes of the paper's code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.vision.errors import CalibrationError
from fleet.vision.localise import CalibrationRow, fit_model, locate, parse_table
from fleet.vision.model import GroundModel

M = GroundModel()
CX, CY = 319.5, 239.5


def test_paper_model_at_calibration_altitude():
    d = M.distance_m(100.0, 1.3)
    assert d == pytest.approx((0.0018037 * 100 ** 2 + 0.3124266 * 100) / 100)


@pytest.mark.parametrize("alt_m", [0.65, 1.3, 2.6, 3.9])
def test_distance_scales_with_altitude(alt_m):
    fix = locate(CX + 80, CY, 0.0, 0.0, alt_m, math.pi / 2)
    assert fix.distance_m == pytest.approx(M.distance_m(80.0, 1.3) * alt_m / 1.3)


def test_object_height_shortens_the_lever():
    on_ground = locate(CX + 80, CY, 0, 0, 2.0, 0.0)
    on_stand = locate(CX + 80, CY, 0, 0, 2.0, 0.0, object_height_m=0.3)
    assert on_stand.distance_m == pytest.approx(on_ground.distance_m * 1.7 / 2.0)


# a disc straight ahead in the image (pixel above the centre) lies along the drone's heading
@pytest.mark.parametrize("yaw_rad, east, north", [
    (0.0, 1, 0), (math.pi / 2, 0, 1), (math.pi, -1, 0), (-math.pi / 2, 0, -1),
    (math.pi / 4, 1, 1), (3 * math.pi / 4, -1, 1), (-3 * math.pi / 4, -1, -1), (-math.pi / 4, 1, -1),
])
def test_forward_pixel_lands_along_heading_in_each_quadrant(yaw_rad, east, north):
    fix = locate(CX, CY - 120, 10.0, 20.0, 2.0, yaw_rad)
    d = fix.distance_m
    assert (fix.e_m - 10.0, fix.n_m - 20.0) == pytest.approx(
        (d * east / math.hypot(east, north), d * north / math.hypot(east, north)), abs=1e-9)


def test_right_pixel_is_to_the_drones_right():
    fix = locate(CX + 120, CY, 0.0, 0.0, 2.0, math.pi / 2)  # facing north: right is east
    assert fix.e_m > 0 and fix.n_m == pytest.approx(0.0, abs=1e-9)


def test_paper_mistake_unscaled_distance_check():
    # the paper's code compared the distance at the calibration altitude with its threshold;
    # our distance is the scaled one and agrees with the set-point it belongs to
    fix = locate(CX + 150, CY - 40, 3.0, 4.0, 3.9, 0.3)
    unscaled = M.distance_m(math.hypot(150, 40), 1.3)
    assert fix.distance_m == pytest.approx(3 * unscaled)
    assert fix.distance_m == pytest.approx(math.hypot(fix.e_m - 3.0, fix.n_m - 4.0))


def test_paper_mistake_drone_position_stored_as_object_position():
    drone = (5.0, -7.0)
    fix = locate(CX - 60, CY + 90, *drone, 2.5, 1.0)
    assert math.hypot(fix.e_m - drone[0], fix.n_m - drone[1]) > 0.3
    centred = locate(CX, CY, *drone, 2.5, 1.0)
    assert (centred.e_m, centred.n_m) == drone


def test_fit_recovers_known_coefficients_from_a_noisy_table():
    rng = np.random.default_rng(11)
    a, b, h = 0.0021, 0.29, 1.5
    r = rng.uniform(5, 380, 60)
    d_m = (a * r * r + b * r) / 100 + rng.normal(0, 0.005, r.size)
    rows = [CalibrationRow(float(x), float(y), h) for x, y in zip(r, d_m)]
    fit = fit_model(rows)
    assert fit.model.calib_alt_m == h
    assert fit.model.a_cm_px2 == pytest.approx(a, rel=0.03)
    assert fit.model.b_cm_px == pytest.approx(b, rel=0.05)
    assert 0.2 < fit.rms_cm < 1.0


def test_fit_normalises_rows_taken_at_other_altitudes():
    rows = [CalibrationRow(r, float(M.distance_m(r, alt)), alt)
            for r, alt in [(50, 1.0), (120, 2.0), (200, 2.6), (300, 1.3), (350, 3.0)]]
    fit = fit_model(rows, calib_alt_m=1.3)
    assert fit.model.a_cm_px2 == pytest.approx(M.a_cm_px2, rel=1e-6)
    assert fit.model.b_cm_px == pytest.approx(M.b_cm_px, rel=1e-6)


def test_table_parsing_and_errors():
    rows = parse_table("r_px,distance_cm\n10,3.3\n20,7\n")
    assert rows[1] == CalibrationRow(20.0, 0.07, 1.3)
    with pytest.raises(CalibrationError, match="needs columns r_px and distance_m"):
        parse_table("x,y\n1,2\n")
    with pytest.raises(CalibrationError, match="table line 3: not a number"):
        parse_table("r_px,distance_m\n1,2\nx,3\n")
    with pytest.raises(CalibrationError, match="at least 2 rows"):
        fit_model(parse_table("r_px,distance_m\n1,2\n"))
