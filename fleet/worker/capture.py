"""Real cameras through OpenCV's capture: ``--camera v4l2:/dev/video0``, ``file:VIDEO``,
``gst:PIPELINE`` (only where this OpenCV was built with GStreamer).

:class:`CaptureCamera` follows the worker's camera contract: ``lens`` (the calibrated ground
model, from a calibration file: :func:`fleet.worker.camera.load_calibration`), ``read_nowait() -> Frame | None`` (the newest frame
not yet returned; never blocks) and ``close()``.  A capture thread of its own grabs frames as
the device delivers them and keeps only the newest; a frame overwritten before it was read
counts as dropped (``seq`` has a gap).  ``capture_s`` is on this process's ``time.monotonic()``
clock: the V4L2 driver's buffer time when it gives one on that clock, else the moment the grab
returned.  A ``file:`` video is played at its own frame rate, as a camera would deliver it,
once (``?loop=1``: again and again).  A failure of the thread (the device gone) is raised by
the next ``read_nowait``: the worker stops and its service manager restarts it.
Spec options after ``?``: ``width``, ``height``, ``fps``, ``fourcc`` (v4l2), ``loop`` (file).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from urllib.parse import parse_qsl


from fleet import log
from fleet.errors import EXIT_FAILED, ConfigError, FleetError
from fleet.worker.camera import Frame
from fleet.worker.perception import Lens

_log = log.get("fleet.worker.camera")
FAILED_READS_S = 2.0  # a live camera that delivers nothing this long has failed


class CameraError(FleetError):
    """The camera cannot be opened or stopped delivering (exit 3: the service restarts)."""

    exit_code = EXIT_FAILED


def _open(spec: str):
    import cv2

    kind, _, rest = spec.partition(":")
    target, _, query = rest.partition("?")
    opts = dict(parse_qsl(query))
    if not target:
        raise ConfigError("--camera", f"expected {kind}:SOURCE, got {spec!r}")
    if kind == "file":
        if not Path(target).is_file():
            raise ConfigError("--camera", f"no video file {target}")
        cap = cv2.VideoCapture(target)
    elif kind == "gst":
        if "GStreamer:                   YES" not in cv2.getBuildInformation():
            raise ConfigError("--camera", "this OpenCV was built without GStreamer (install "
                                          "python3-opencv from Debian for gst: pipelines)")
        cap = cv2.VideoCapture(rest, cv2.CAP_GSTREAMER)  # the pipeline, '?' and all
        opts = {}
    else:
        cap = cv2.VideoCapture(int(target) if target.isdigit() else target, cv2.CAP_V4L2)
        if "fourcc" in opts:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*opts["fourcc"][:4].ljust(4)))
        for key, prop in (("width", cv2.CAP_PROP_FRAME_WIDTH),
                          ("height", cv2.CAP_PROP_FRAME_HEIGHT), ("fps", cv2.CAP_PROP_FPS)):
            if key in opts:
                cap.set(prop, float(opts[key]))
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, not a queue of old ones
    if not cap.isOpened():
        raise CameraError(f"camera {spec}: OpenCV cannot open it")
    return cap, kind, opts


class CaptureCamera:
    def __init__(self, spec: str, lens: Lens | None = None) -> None:
        import cv2

        self.spec = spec
        self._cap, self.kind, opts = _open(spec)
        self._loop = opts.get("loop", "0") not in ("0", "false", "")
        w = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and 0 < fps < 1000 else 30.0
        if lens is None:
            from fleet.worker.camera import scaled_model

            _log.warning("camera %s: no lens file, localising with the paper's lens scaled to "
                         "%d px (calibrate it: docs/real-drones.md)", spec, w)
            lens = Lens(scaled_model(w), w, h)
        elif w and h and (lens.width_px, lens.height_px) != (w, h):
            self._cap.release()
            raise ConfigError("--camera-lens", f"the lens is calibrated for {lens.width_px}x"
                                               f"{lens.height_px} but {spec} gives {w}x{h}")
        self.lens = lens
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)  # a frame, a failure or the end
        self._latest: Frame | None = None
        self._returned = -1
        self._failure: BaseException | None = None
        self.eof = False
        self._ended = False  # the capture thread is done (end of a video, a failure, closed)
        self._stats = {"frames": 0, "dropped": 0, "read_errors": 0, "rewinds": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._guarded, name="capture", daemon=True)
        self._thread.start()

    # -- the capture thread -----------------------------------------------------------------
    def _guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reaches the owner thread through read_nowait
            with self._lock:
                self._failure = exc
        finally:
            self._cap.release()
            with self._arrived:
                self._ended = True
                self._arrived.notify_all()

    def _run(self) -> None:
        import cv2

        seq, t0, k = 0, time.monotonic(), 0  # k: frames of the file since t0
        last_ok = time.monotonic()
        while not self._stop.is_set():
            if self.kind == "file" and self._stop.wait(max(0.0, t0 + k / self.fps
                                                            - time.monotonic())):
                return  # paced at the file's rate; stopped meanwhile
            if not self._cap.grab():
                if self.kind == "file":
                    if not self._loop:
                        self.eof = True
                        return
                    self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    self._stats["rewinds"] += 1
                    continue
                self._stats["read_errors"] += 1
                if time.monotonic() - last_ok > FAILED_READS_S:
                    raise CameraError(f"camera {self.spec}: no frame for {FAILED_READS_S:g} s")
                continue
            now = time.monotonic()
            ok, image = self._cap.retrieve()
            if not ok or image is None or image.ndim != 3:
                self._stats["read_errors"] += 1
                continue
            last_ok, k = now, k + 1
            frame = Frame(image, self._stamp(now), seq)
            seq += 1
            with self._lock:
                if self._latest is not None and self._latest.seq > self._returned:
                    self._stats["dropped"] += 1
                self._latest = frame
                self._stats["frames"] += 1
                self._arrived.notify_all()
            if self.kind == "file" and frame.seq == 0:
                # a recording plays from when its first frame is taken, not from when it was
                # opened (a tool that opens it and then waits would get a later frame)
                while self._returned < 0 and not self._stop.wait(0.005):
                    pass
                t0, k = time.monotonic(), 1

    def _stamp(self, grabbed_s: float) -> float:
        """The driver's buffer time when it is on the monotonic clock and plausible."""
        if self.kind == "v4l2":
            import cv2

            t = self._cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if 0.0 < grabbed_s - t < 0.5:
                return t
        return grabbed_s

    # -- the contract -----------------------------------------------------------------------
    def read_nowait(self) -> Frame | None:
        with self._lock:
            if self._failure is not None:
                raise CameraError(f"camera {self.spec}: capture thread failed: "
                                  f"{self._failure}") from self._failure
            f = self._latest
            if f is None or f.seq <= self._returned:
                return None
            self._returned = f.seq
            return f

    def wait_frame(self, timeout_s: float) -> Frame:
        """Block until a frame not yet returned arrives (tools: `fleet vision calibrate`)."""
        def ready() -> bool:
            f = self._latest
            return (f is not None and f.seq > self._returned) or self._ended

        with self._arrived:  # woken by the capture thread: the first frame after the call
            self._arrived.wait_for(ready, timeout_s)
        f = self.read_nowait()
        if f is not None:
            return f
        raise CameraError(f"camera {self.spec}: no frame in {timeout_s:g} s"
                          + (" (end of the video)" if self.eof else ""))

    def statistics(self) -> dict[str, int]:
        with self._lock:
            return {**self._stats, "eof": int(self.eof)}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

