"""The line protocol of the paper's gripper Arduino (ASCII lines ending in ``\\n``, 57600 8N1).

Host to device:

=========  =========================================================================
``G``      grab: retract the release servo so the magnet can take a disc; reply ``OK G``
``R``      release: push the disc off the magnet with the servo; reply ``OK R``
``P``      ping; reply ``OK P <firmware>``
=========  =========================================================================

Device to host:

=========  =========================================================================
``B0/B1``  the push-button under the magnet: 1 = a disc is pressed against it.  Sent at
           10 Hz, at once on every change, and after each command before its ``OK``, so
           the host has a fresh value as soon as a command returns
``OK ..``  a command was carried out
``ERR ..`` a command was not understood or could not be carried out (a reason follows)
=========  =========================================================================

Pure: :func:`parse_line` turns one received line into a :class:`Reply`.
"""

from __future__ import annotations

from dataclasses import dataclass

GRAB = b"G\n"
RELEASE = b"R\n"
PING = b"P\n"
BAUD = 57600
BUTTON_HZ = 10.0
FIRMWARE = "fleet-gripper/1"


@dataclass(frozen=True)
class Reply:
    kind: str  # "button", "ok", "err" or "junk"
    value: str = ""

    @property
    def button(self) -> int:
        return 1 if self.value == "1" else 0


def parse_line(raw: bytes) -> Reply:
    line = raw.decode("ascii", "replace").strip()
    if line in ("B0", "B1"):
        return Reply("button", line[1])
    if line.startswith("OK"):
        return Reply("ok", line[2:].strip())
    if line.startswith("ERR"):
        return Reply("err", line[3:].strip())
    return Reply("junk", line)


def button_line(pressed: bool) -> bytes:
    return b"B1\n" if pressed else b"B0\n"
