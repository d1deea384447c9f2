"""The field tools end to end through `fleet vision ...`, and the thresholds file."""

from __future__ import annotations

import json

import cv2
import pytest

from fleet.cli import main
from fleet.errors import ConfigError
from fleet.sim.camera import Camera, Pose
from fleet.sim.texture_light import Light
from fleet.sim.world import Disc, World
from fleet.vision import thresholds
from fleet.vision.calibrate import thresholds_for


def test_deploy_file_holds_the_defaults(root):
    assert thresholds.loads((root / "deploy" / "thresholds.toml").read_text()) == thresholds.DEFAULT


def test_bad_thresholds_file_names_the_field():
    text = thresholds.dumps(thresholds.DEFAULT).replace("lab_lo = [", "lab_low = [", 1)
    with pytest.raises(ConfigError, match=r"colors.red.*lab_low|lab_low"):
        thresholds.loads(text, source="x.toml")


def test_calibration_tolerances_without_the_hls_swap():
    t = thresholds_for((40, 38, 196), 10)
    lab = cv2.cvtColor(__import__("numpy").array([[[40, 38, 196]]], "uint8"), cv2.COLOR_BGR2LAB)[0, 0]
    hls = cv2.cvtColor(__import__("numpy").array([[[40, 38, 196]]], "uint8"), cv2.COLOR_BGR2HLS)[0, 0]
    assert t.lab_lo[1:] == (lab[1] - 10, lab[2] - 10) and t.lab_hi[1:] == (lab[1] + 10, lab[2] + 10)
    assert t.hls_lo[1] == max(0, hls[1] - 100) and t.hls_hi[1] == min(255, hls[1] + 100)  # L is L
    assert t.hls_lo[2] == max(0, hls[2] - 100)  # S is S
    assert t.hls_lo[0] > t.hls_hi[0]  # red's hue wraps through 0
    assert t.rgb_lo == (166, 8, 10) and t.rgb_hi == (226, 68, 70)


def test_calibrate_detect_and_fit_camera(tmp_path, capsys):
    cam = Camera()
    world = World(discs=[Disc(1, "orange", 0.4, 0.3), Disc(2, "blue", -0.5, -0.2)])
    frame = cam.render(Pose(0, 0, 2.0, 0.4), world, Light(glints=0), 3)
    img = tmp_path / "f.png"
    cv2.imwrite(str(img), frame.image)
    out = tmp_path / "th.toml"
    orange = next(d for d in frame.truth.discs if d.color == "orange")
    at = f"{round(orange.x_px)},{round(orange.y_px)}"
    assert main(["vision", "calibrate", str(img), "--color", "orange", "--at", at,
                 "--tolerance", "10", "--out", str(out)]) == 0
    th = thresholds.loads(out.read_text())
    assert th.colors["orange"] != thresholds.DEFAULT.colors["orange"]
    assert th.colors["blue"] == thresholds.DEFAULT.colors["blue"]
    capsys.readouterr()
    assert main(["vision", "detect", str(img), str(img), "--thresholds", str(out), "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    doc = json.loads(lines[0])
    assert doc["image"] == str(img) and doc["drop_zone"] is None
    got = {d["color"]: d for d in doc["detections"]}
    assert set(got) == {"orange", "blue"}
    assert abs(got["orange"]["x"] - orange.x_px) < 3 and abs(got["orange"]["y"] - orange.y_px) < 3
    assert set(got["blue"]) == {"color", "x", "y", "radius", "score"}
    table = tmp_path / "t.csv"
    table.write_text("r_px,distance_cm\n" + "".join(
        f"{r},{0.0018037 * r * r + 0.3124266 * r}\n" for r in (20, 80, 150, 240, 330)))
    assert main(["vision", "fit-camera", str(table)]) == 0
    fit = json.loads(capsys.readouterr().out)
    assert fit["a_cm_px2"] == pytest.approx(0.0018037) and fit["rms_cm"] < 1e-9


def test_render_writes_frames_and_truth(tmp_path, capsys):
    assert main(["vision", "render", "--out", str(tmp_path), "--frames", "2", "--seed", "4"]) == 0
    truth = json.loads((tmp_path / "frame_0001.json").read_text())
    assert cv2.imread(truth["image"]).shape == (480, 640, 3)
    assert {d["color"] for d in truth["discs"]} == {"red", "green", "blue", "yellow", "orange"}


def test_bad_point_is_an_error(tmp_path, capsys):
    img = tmp_path / "f.png"
    cv2.imwrite(str(img), Camera().render(Pose(0, 0, 2), World(), Light(), 0).image)
    assert main(["vision", "calibrate", str(img), "--color", "red", "--at", "700,10",
                 "--out", str(tmp_path / "t.toml")]) == 2
    assert "outside the 640x480 image" in capsys.readouterr().err
