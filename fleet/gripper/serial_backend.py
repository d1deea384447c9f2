"""The gripper backend for the paper's Arduino on a serial port (see :mod:`.protocol`).

A reader thread keeps the latest push-button state with its time; commands wait for their
``OK`` with a deadline and are resent once.  ``held()`` refuses to answer from a button
state older than ``stale_s``: a silent device must not look like "nothing held".
"""

from __future__ import annotations

import threading
import time

import serial as pyserial

from fleet import log
from fleet.gripper import protocol
from fleet.gripper.base import GripperError

_log = log.get("fleet.gripper")


class SerialGripper:
    def __init__(self, port: str, baudrate: int = protocol.BAUD, timeout_s: float = 0.5,
                 stale_s: float = 0.5) -> None:
        try:
            self._ser = pyserial.Serial(port, baudrate, timeout=0.05)
        except (pyserial.SerialException, OSError) as exc:
            raise GripperError(f"cannot open gripper port {port}: {exc}") from None
        self.port = port
        self.timeout_s = timeout_s
        self.stale_s = stale_s
        self._cv = threading.Condition()
        self._button: int | None = None
        self._button_t = 0.0
        self._acks: list[str] = []
        self._errors: list[str] = []
        self.stats = {"lines": 0, "junk": 0, "errors": 0}
        self._stop = threading.Event()
        self._failure: BaseException | None = None
        self._thread = threading.Thread(target=self._read_loop, name="gripper-reader",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._ser.close()

    def __enter__(self) -> "SerialGripper":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _read_loop(self) -> None:
        try:
            while not self._stop.is_set():
                raw = self._ser.readline()
                if not raw:
                    continue
                reply = protocol.parse_line(raw)
                with self._cv:
                    self.stats["lines"] += 1
                    if reply.kind == "button":
                        self._button, self._button_t = reply.button, time.monotonic()
                    elif reply.kind == "ok":
                        self._acks.append(reply.value)
                    elif reply.kind == "err":
                        self.stats["errors"] += 1
                        self._errors.append(reply.value)
                    else:
                        self.stats["junk"] += 1
                    self._cv.notify_all()
        except (pyserial.SerialException, OSError) as exc:
            if not self._stop.is_set():
                self._failure = exc
                _log.error("gripper port %s failed: %s", self.port, exc)

    def _command(self, line: bytes, name: str) -> None:
        for attempt in range(2):
            with self._cv:
                self._acks.clear()
                self._errors.clear()
            self._write(line)
            deadline = time.monotonic() + self.timeout_s
            with self._cv:
                while True:
                    if name in self._acks:
                        return
                    if self._errors:
                        raise GripperError(f"gripper refused {name!r}: {self._errors[0]}")
                    left = deadline - time.monotonic()
                    if left <= 0 or self._failure:
                        break
                    self._cv.wait(left)
        raise GripperError(f"gripper on {self.port}: no OK for {name!r} after 2 tries of "
                           f"{self.timeout_s:g} s")

    def _write(self, line: bytes) -> None:
        try:
            self._ser.write(line)
            self._ser.flush()
        except (pyserial.SerialException, OSError) as exc:
            raise GripperError(f"gripper port {self.port}: write failed: {exc}") from None

    def statistics(self) -> dict[str, int]:
        with self._cv:
            return dict(self.stats)

    def ping(self) -> None:
        self._command(protocol.PING, "P " + protocol.FIRMWARE)

    def grab(self) -> None:
        self._command(protocol.GRAB, "G")

    def release(self) -> None:
        self._command(protocol.RELEASE, "R")

    def held(self) -> bool:
        with self._cv:
            age = time.monotonic() - self._button_t
            if self._button is None or age > self.stale_s:
                raise GripperError(f"gripper on {self.port}: button state is stale "
                                   f"({'never seen' if self._button is None else f'{age:.2f} s'})")
            return self._button == 1

    def wait_held(self, want: bool, timeout_s: float) -> bool:
        """Block until the button reads ``want`` (True) or the deadline (False)."""
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while True:
                if self._button is not None and (self._button == 1) == want:
                    return True
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cv.wait(left)
