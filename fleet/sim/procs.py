"""The launcher's children (``fleet sim mission``, ``fleet demo``): started so that none outlives it.

Each child is a real ``fleet`` process in its own process group with its log in the run folder.
Linux's ``PR_SET_PDEATHSIG`` (through ctypes, set between fork and exec) sends the child SIGTERM
the moment the launcher dies, SIGKILL included, so a killed launcher leaves nothing running; a
child whose launcher was already gone before the call exits at once.  :class:`StopSignals` turns
SIGTERM, SIGINT and SIGHUP into :class:`Stopped` in the main thread, so the launcher's ``finally``
stops every child in order (workers, then daemons, then the simulator); signals that arrive
during that stop are ignored.  :meth:`Procs.write_pids` leaves ``pids.json`` in the run folder
for tests and operators.
"""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None, use_errno=True)


class Stopped(Exception):
    """The launcher was asked to stop by a signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopSignals:
    """``with StopSignals():`` SIGTERM/SIGINT/SIGHUP raise :class:`Stopped` once; ``quiet()``
    ignores them from then on (during the ordered stop); the old handlers come back on exit."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)

    def __init__(self) -> None:
        self._old: dict[int, object] = {}
        self._quiet = False
        self.received: int | None = None

    def _handler(self, signum, _frame) -> None:
        if self.received is None:
            self.received = signum
        if not self._quiet:
            self._quiet = True
            raise Stopped(signum)

    def quiet(self) -> None:
        self._quiet = True

    def __enter__(self) -> "StopSignals":
        for s in self.SIGNALS:
            self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def _die_with(parent_pid: int):
    def pre_exec() -> None:  # runs in the child between fork and exec: no Python state used
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent_pid:  # the launcher died before prctl took effect
            os._exit(1)
    return pre_exec


class Procs:
    """Child processes in their own process groups, each with its log file."""

    def __init__(self, run: Path) -> None:
        self.run = run
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, str] = {}

    def spawn(self, name: str, args: list[str]) -> None:
        path = self.run / f"{name}.log"
        self.logs[name] = str(path)
        with open(path, "wb") as fh:
            self.procs[name] = subprocess.Popen(
                [sys.executable, "-m", "fleet.cli_main", *args], stdout=fh,
                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
                preexec_fn=_die_with(os.getpid()))
        self.write_pids()

    def write_pids(self) -> None:
        pids = {"launcher": os.getpid(), **{n: p.pid for n, p in self.procs.items()}}
        tmp = self.run / "pids.json.tmp"
        tmp.write_text(json.dumps(pids))
        tmp.replace(self.run / "pids.json")

    def exited(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def log_text(self, name: str) -> str:
        return Path(self.logs[name]).read_text(errors="replace")

    def stop(self, names: list[str], grace_s: float = 10.0) -> dict[str, int]:
        """SIGTERM to each group of ``names``, then wait; SIGKILL what outlives ``grace_s``."""
        names = [n for n in names if n in self.procs]
        for n in names:
            p = self.procs[n]
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        codes = {}
        for n in names:
            p = self.procs[n]
            try:
                codes[n] = p.wait(grace_s)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                codes[n] = p.wait(5)
        return codes

    def stop_all_in_order(self) -> dict[str, int]:
        """Workers, then their cameras, the peer daemons, the recorder and the map, then
        everything else (the simulator)."""
        codes: dict[str, int] = {}
        done: list[str] = []
        for prefix in ("worker", "camera", "peer", "recorder", "map"):
            names = [n for n in self.procs if n.startswith(prefix)]
            codes |= self.stop(names)
            done += names
        codes |= self.stop([n for n in self.procs if n not in done])
        return codes
