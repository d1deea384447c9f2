"""``fleet vision``: field tools around the vision core (the only place here that opens files).

* ``calibrate IMAGE --color NAME --at X,Y [--tolerance T] [--window PX] --out FILE.toml``;
  ``--camera SPEC [--save-frame PNG]`` instead of IMAGE grabs the frame from a camera backend
* ``detect IMAGE... [--thresholds FILE.toml] --json``: one JSON object per image and line
* ``fit-camera TABLE.csv [--alt M]``: fitted coefficients and the fit error, as JSON
* ``render --out DIR [--frames N] [--seed S] [--alt LO,HI]``: simulated frames plus ground truth
"""

from __future__ import annotations

import json
from pathlib import Path

import msgspec

from fleet import log
from fleet.errors import ConfigError
from fleet.vision import calibrate, localise, thresholds
from fleet.vision.errors import VisionError

_log = log.get("fleet.vision")


def _pair(text: str, what: str, kind=int) -> tuple:
    try:
        a, b = (kind(v) for v in text.split(","))
    except ValueError as exc:
        raise ConfigError(what, f"expected two numbers like 12,34, got {text!r}") from exc
    return a, b


def _read_image(path: str):
    import cv2

    image = cv2.imread(path, cv2.IMREAD_COLOR)
    if image is None:
        raise VisionError(f"cannot read image {path}")
    return image


def _load_thresholds(path: str | None) -> thresholds.Thresholds:
    if path is None:
        return thresholds.DEFAULT
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError("$", f"cannot read: {exc.strerror}", path) from exc
    return thresholds.loads(text, source=path)


def _grab(spec: str, save: str | None, timeout_s: float = 10.0):
    """One fresh frame from a camera backend (``v4l2:``, ``file:``, ``gst:``; see
    fleet.worker.capture), saved as an image when asked (to point at with an image viewer)."""
    from fleet.worker.capture import CaptureCamera

    camera = CaptureCamera(spec)
    try:
        frame = camera.wait_frame(timeout_s)
    finally:
        camera.close()
    if save:
        import cv2

        if not cv2.imwrite(save, frame.image):
            raise VisionError(f"cannot write the grabbed frame to {save}")
    return frame


def cmd_calibrate(args) -> int:
    if (args.image is None) == (args.camera is None):
        raise ConfigError("calibrate", "give an IMAGE or --camera SPEC (one of the two)")
    grabbed = None
    if args.camera is not None:
        grabbed = _grab(args.camera, args.save_frame)
        image = grabbed.image
    else:
        image = _read_image(args.image)
    x, y = _pair(args.at, "--at")
    t = calibrate.calibrate_at(image, x, y, args.tolerance, window_px=args.window)
    out = Path(args.out)
    base = _load_thresholds(str(out)) if out.exists() else thresholds.DEFAULT
    out.write_text(thresholds.dumps(thresholds.with_color(base, args.color, t)))
    _log.info("calibrated %s at (%d, %d), tolerance %s, into %s", args.color, x, y,
              args.tolerance, out)
    doc = {"color": args.color, "at": [x, y], "thresholds": msgspec.to_builtins(t),
           "out": str(out)}
    if grabbed is not None:
        doc["frame"] = {"camera": args.camera, "seq": grabbed.seq, "saved": args.save_frame}
    print(json.dumps(doc))
    return 0


def cmd_detect(args) -> int:
    th = _load_thresholds(args.thresholds)
    if args.reference:
        from fleet.vision import reference

        run = lambda img: reference.detect(img, th)  # noqa: E731
    else:
        from fleet.vision.fast import FastDetector

        run = FastDetector(th).detect
    for path in args.images:
        result = run(_read_image(path))
        doc = {"image": path, **msgspec.to_builtins(result)}
        print(json.dumps(doc), flush=True)
    return 0


def cmd_fit_camera(args) -> int:
    try:
        text = Path(args.table).read_text()
    except OSError as exc:
        raise VisionError(f"cannot read calibration table {args.table}: {exc.strerror}") from exc
    fit = localise.fit_model(localise.parse_table(text, args.alt), args.calib_alt)
    print(json.dumps({**msgspec.to_builtins(fit.model), "rms_cm": fit.rms_cm,
                      "max_cm": fit.max_cm, "rows": fit.rows}))
    return 0


def cmd_render(args) -> int:
    import cv2
    import numpy as np

    from fleet.sim.camera import Camera
    from fleet.sim.scenes import random_scene

    camera = Camera(args.width, args.height)
    lo, hi = _pair(args.alt, "--alt", float)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    for i in range(args.frames):
        scene = random_scene(rng, camera, (lo, hi))
        frame = camera.render(scene.pose, scene.world, scene.light, rng)
        png = out / f"frame_{i:04d}.png"
        cv2.imwrite(str(png), frame.image)
        truth = {"image": str(png), "object_height_m": scene.object_height_m,
                 **msgspec.to_builtins(frame.truth)}
        (out / f"frame_{i:04d}.json").write_text(json.dumps(truth, indent=1))
        print(json.dumps({"image": str(png), "truth": str(out / f"frame_{i:04d}.json")}))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("vision", help="find discs and the drop zone; calibrate; render")
    sub = p.add_subparsers(dest="vision_command", metavar="COMMAND", required=True)

    c = sub.add_parser("calibrate", help="centre a colour's thresholds on a pointed-at pixel")
    c.add_argument("image", nargs="?", default=None, help="a saved frame (or --camera)")
    c.add_argument("--camera", default=None, metavar="SPEC",
                   help="grab the frame from a camera: v4l2:/dev/video0, file:VIDEO, gst:...")
    c.add_argument("--save-frame", default=None, metavar="PNG", help="keep the grabbed frame")
    c.add_argument("--color", required=True, help="red, green, blue, yellow, orange or drop_zone")
    c.add_argument("--at", required=True, metavar="X,Y")
    c.add_argument("--tolerance", type=float, default=12.0)
    c.add_argument("--window", type=int, default=calibrate.WINDOW_PX, metavar="PX",
                   help="median of this odd-sided square around the point (1: the pixel alone)")
    c.add_argument("--out", required=True, metavar="FILE.toml")
    c.set_defaults(func=cmd_calibrate)

    d = sub.add_parser("detect", help="detect discs and the drop zone in images")
    d.add_argument("images", nargs="+", metavar="IMAGE")
    d.add_argument("--thresholds", metavar="FILE.toml")
    d.add_argument("--json", action="store_true", help="JSON lines (the only output format)")
    d.add_argument("--reference", action="store_true", help="use the plain reference pipeline")
    d.set_defaults(func=cmd_detect)

    f = sub.add_parser("fit-camera", help="fit d(r) = a r^2 + b r from a calibration table")
    f.add_argument("table", metavar="TABLE.csv")
    f.add_argument("--alt", type=float, default=1.3, help="altitude of rows without alt_m")
    f.add_argument("--calib-alt", type=float, default=None, help="altitude to fit the model at")
    f.set_defaults(func=cmd_fit_camera)

    r = sub.add_parser("render", help="write simulated frames and their ground truth")
    r.add_argument("--out", required=True, metavar="DIR")
    r.add_argument("--frames", type=int, default=10)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--alt", default="1,4", metavar="LO,HI")
    r.add_argument("--width", type=int, default=640)
    r.add_argument("--height", type=int, default=480)
    r.set_defaults(func=cmd_render)
