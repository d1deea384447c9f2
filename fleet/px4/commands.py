"""COMMAND_LONG with COMMAND_ACK: register the expectation, then send; wait with a deadline;
resend with a raised confirmation number; a refusal raises :class:`CommandRejected` naming the
command, the result and what we were doing."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import packets
from fleet.px4.errors import CommandRejected, CommandTimeout, Px4Error


class _Slot:
    __slots__ = ("event", "result")

    def __init__(self) -> None:
        self.event = threading.Event()
        self.result: int | None = None


class CommandTable:
    """One outstanding COMMAND_LONG per command id; acks resolve them from the reader thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending: dict[int, _Slot] = {}
        self.stats = {"sent": 0, "acked": 0, "retries": 0, "stray_acks": 0}

    def on_ack(self, msg) -> None:
        with self._lock:
            slot = self._pending.get(msg.command)
            if slot is None:
                self.stats["stray_acks"] += 1
                return
            if msg.result == mav.MAV_RESULT_IN_PROGRESS:
                return  # keep waiting; the final answer follows
            slot.result = msg.result
            self.stats["acked"] += 1
        slot.event.set()

    def run(self, send: Callable[[object], None], target_system: int, command: int,
            params: tuple[float, ...], doing: str, timeout_s: float = 0.5,
            attempts: int = 3) -> None:
        """Send a command and block until it is accepted; raise on refusal or silence."""
        name = packets.command_name(command)
        slot = _Slot()
        with self._lock:
            if command in self._pending:
                raise Px4Error(f"{name} already in flight (while {doing})")
            self._pending[command] = slot
        try:
            for attempt in range(attempts):
                self.stats["sent"] += 1
                if attempt:
                    self.stats["retries"] += 1
                send(packets.command_long(target_system, command, params, attempt))
                if slot.event.wait(timeout_s):
                    break
            else:
                raise CommandTimeout(name, attempts, timeout_s, doing)
        finally:
            with self._lock:
                self._pending.pop(command, None)
        if slot.result != mav.MAV_RESULT_ACCEPTED:
            raise CommandRejected(name, packets.result_name(slot.result), doing)


def wait_until(cond: Callable[[], object], timeout_s: float, every_s: float = 0.02):
    """Poll ``cond`` until truthy or the deadline; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = cond()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(every_s)
