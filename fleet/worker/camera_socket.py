"""The ``sim:`` camera backend: frames from a stream socket (:mod:`fleet.camera_wire`).

A reader thread (``camera-reader``) connects to the camera's socket (again and again while it
is not there: the renderer may start after the worker, or restart), reads frames and keeps the
last ``QUEUE_FRAMES`` not yet handed out; :meth:`SocketCamera.read_nowait` hands each frame out
once, oldest first (frames come in bursts when the renderer or the vision thread is
descheduled; why five: docs/worker.md).  A frame pushed out of a full queue is ``missed``.
A frame whose size is not the calibration's is dropped and counted (its lens would be wrong);
a broken stream is counted and reconnected.  Anything else that kills the thread is raised by the next ``read_nowait``.
"""

from __future__ import annotations

import collections
import socket
import threading
import time

from fleet import log
from fleet.errors import FleetError
from fleet import camera_wire
from fleet.worker.camera import Frame
from fleet.worker.perception import Lens

_log = log.get("fleet.worker.camera")
RETRY_S = 0.2
QUEUE_FRAMES = 5


class CameraError(FleetError):
    """The camera's reader thread died."""


class SocketCamera:
    def __init__(self, address: str, lens: Lens) -> None:
        self.address, self.lens = address, lens
        self._lock = threading.Lock()
        self._queue: collections.deque[Frame] = collections.deque()
        self._last_seq: int | None = None
        self._sock: socket.socket | None = None
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self.stats = {"frames": 0, "gaps": 0, "missed": 0, "bad_size": 0, "bad_stream": 0,
                      "connects": 0, "reader_cpu_s": 0.0}
        self._latency_s = [0.0, 0.0]  # sum and max of arrival - capture
        self._thread = threading.Thread(target=self._guard, name="camera-reader", daemon=True)
        self._thread.start()

    def read_nowait(self) -> Frame | None:
        if self._failure is not None:
            raise CameraError(f"camera reader thread died: {self._failure!r}") from self._failure
        with self._lock:
            return self._queue.popleft() if self._queue else None

    def statistics(self) -> dict[str, float]:
        with self._lock:
            total, top = self._latency_s
            return {**self.stats, "latency_ms_mean": round(1000 * total / max(1, self.stats[
                "frames"]), 1), "latency_ms_max": round(1000 * top, 1)}

    def close(self) -> None:
        self._stop.set()
        s = self._sock
        if s is not None:
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self._thread.join(timeout=2.0)

    # -- the reader thread ----------------------------------------------------------------------
    def _guard(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reaches the caller through read_nowait
            self._failure = exc
            _log.exception("camera reader thread died")

    def _run(self) -> None:
        warned = False
        while not self._stop.is_set():
            try:
                sock = camera_wire.connect(self.address)
            except OSError as exc:
                if not warned:
                    warned = True
                    _log.info("camera %s not there yet (%s); retrying", self.address, exc)
                self._stop.wait(RETRY_S)
                continue
            sock.settimeout(None)
            self._sock = sock
            with self._lock:  # a restarted camera counts its frames from 0 again
                self.stats["connects"] += 1
                self._queue.clear()
                self._last_seq = None
            _log.info("camera %s connected", self.address)
            try:
                self._read_all(sock)
            except (OSError, camera_wire.FrameWireError) as exc:
                if not self._stop.is_set():
                    with self._lock:
                        self.stats["bad_stream"] += 1
                    _log.warning("camera %s: %s; reconnecting", self.address, exc)
            finally:
                self._sock = None
                sock.close()
            self._stop.wait(RETRY_S)

    def _read_all(self, sock: socket.socket) -> None:
        while not self._stop.is_set():
            got = camera_wire.read_frame(sock)
            if got is None:
                _log.info("camera %s closed the stream", self.address)
                return
            seq, capture_s, image = got
            latency = time.monotonic() - capture_s
            with self._lock:
                if image.shape[:2] != (self.lens.height_px, self.lens.width_px):
                    self.stats["bad_size"] += 1
                    if self.stats["bad_size"] == 1:
                        _log.warning("camera %s: a %dx%d frame, the calibration is for %dx%d: "
                                     "dropped (and counted)", self.address, image.shape[1],
                                     image.shape[0], self.lens.width_px, self.lens.height_px)
                    continue
                st = self.stats
                st["frames"] += 1
                if self._last_seq is not None and seq > self._last_seq + 1:
                    st["gaps"] += seq - self._last_seq - 1
                if len(self._queue) >= QUEUE_FRAMES:
                    self._queue.popleft()
                    st["missed"] += 1  # never read: the worker was busy
                self._last_seq = seq
                self._queue.append(Frame(image, capture_s, seq))
                self._latency_s[0] += latency
                self._latency_s[1] = max(self._latency_s[1], latency)
                st["reader_cpu_s"] = round(time.thread_time(), 3)

