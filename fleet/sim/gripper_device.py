"""The gripper Arduino's side of the line protocol (:mod:`fleet.gripper.protocol`), served by
the simulator on a file descriptor (a pty master) with the magnet physics behind it.

Non-blocking: ``on_readable(now)`` when the fd has data, ``tick(now)`` to apply the physics
and stream the button at 10 Hz (and at once on a change); the same object runs inside the
vehicle runner's loop or in a small thread of its own (``serve``).  The button line is what
the magnet really holds.
"""

from __future__ import annotations

import os
import select
import threading
import tty

from fleet.gripper import protocol
from fleet.sim.magnet import Magnet


class GripperDevice:
    def __init__(self, fd: int, magnet: Magnet) -> None:
        self.fd = fd
        os.set_blocking(fd, False)
        self.magnet = magnet
        self._buf = b""
        self._next_button = 0.0
        self._last_button: int | None = None
        self.commands: list[str] = []

    @classmethod
    def on_new_pty(cls, magnet: Magnet) -> tuple["GripperDevice", int]:
        """A device on a fresh pty pair; returns it and the slave fd (open it by its name)."""
        master, slave = os.openpty()
        tty.setraw(slave)
        return cls(master, magnet), slave

    @property
    def state(self):
        return self.magnet.state

    def fileno(self) -> int:
        return self.fd

    def _write(self, data: bytes) -> None:
        try:
            os.write(self.fd, data)
        except OSError:
            pass  # nobody has the port open, or its buffer is full: a real UART drops too

    def on_readable(self, now: float) -> None:
        try:
            data = os.read(self.fd, 256)
        except OSError:
            return
        self._buf += data
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            self._command(line.strip().decode("ascii", "replace"), now)
        if len(self._buf) > 256:
            self._buf = b""

    def _command(self, cmd: str, now: float) -> None:
        self.commands.append(cmd)
        if cmd == "G":
            self.magnet.grab()
        elif cmd == "R":
            self.magnet.release()
        elif cmd == "P":
            self._write(f"OK P {protocol.FIRMWARE}\n".encode())
            return
        else:
            self._write(f"ERR unknown command {cmd!r}\n".encode())
            return
        self.tick(now, force=True)  # the button line after a command comes before its OK
        self._write(f"OK {cmd}\n".encode())

    def tick(self, now: float, force: bool = False) -> None:
        self.magnet.update()
        b = self.magnet.button
        if force or b != self._last_button or now >= self._next_button:
            self._last_button = b
            self._next_button = now + 1.0 / protocol.BUTTON_HZ
            self._write(protocol.button_line(b == 1))


def serve(device: GripperDevice, stop: threading.Event, clock) -> None:
    """Run a device on its own: poll the fd and tick at 50 Hz until ``stop``."""
    while not stop.is_set():
        r, _, _ = select.select([device.fd], [], [], 0.02)
        now = clock()
        if r:
            device.on_readable(now)
        device.tick(now)
