"""Start ``fleet sim vehicles`` as a child process in its own process group, and stop it.

For system tests and benchmarks: ``with SimProcess(count=2) as sim: ...`` picks free UDP port
blocks (so parallel runs on one machine do not collide), waits until every vehicle's socket is
bound, and on exit sends SIGTERM to the group, then SIGKILL after a grace period.  ``log()``
returns what the process wrote, for failure messages.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

from fleet.errors import FleetError


def free_udp_block(n: int, tries: int = 200) -> int:
    """A base port such that base..base+n-1 are all free on 127.0.0.1 (UDP)."""
    for _ in range(tries):
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        base = probe.getsockname()[1]
        probe.close()
        if base + n > 65535:
            continue
        held = []
        try:
            for p in range(base, base + n):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                held.append(s)
                s.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for s in held:
                s.close()
    raise FleetError(f"no block of {n} free UDP ports found")


class SimProcess:
    def __init__(self, count: int = 1, extra: list[str] | None = None,
                 base_port_in: int | None = None, base_port_out: int | None = None) -> None:
        self.count = count
        self.port_in = base_port_in or free_udp_block(count)
        self.port_out = base_port_out or free_udp_block(count)
        self.extra = extra or []
        self._logf = tempfile.NamedTemporaryFile("w+", prefix="fleet-sim-", suffix=".log")
        self.proc: subprocess.Popen | None = None

    def start(self, ready_timeout_s: float = 15.0) -> "SimProcess":
        cmd = [sys.executable, "-c", "from fleet.cli import entry; entry()", "sim", "vehicles",
               "--count", str(self.count), "--base-port-in", str(self.port_in),
               "--base-port-out", str(self.port_out), *self.extra]
        self.proc = subprocess.Popen(cmd, stdout=self._logf, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + ready_timeout_s
        while self.log().count("listening on") < self.count:
            if self.proc.poll() is not None:
                raise FleetError(f"fleet sim exited with {self.proc.returncode}:\n{self.log()}")
            if time.monotonic() > deadline:
                self.stop()
                raise FleetError(f"fleet sim not ready after {ready_timeout_s} s:\n{self.log()}")
            time.sleep(0.05)
        return self

    def log(self) -> str:
        self._logf.flush()
        with open(self._logf.name, encoding="utf-8", errors="replace") as f:
            return f.read()

    def stop(self, grace_s: float = 5.0) -> int | None:
        if self.proc is None or self.proc.poll() is not None:
            return None if self.proc is None else self.proc.returncode
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)
            return self.proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            return self.proc.wait(grace_s)
        except ProcessLookupError:
            return self.proc.wait(grace_s)

    def __enter__(self) -> "SimProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
        self._logf.close()
