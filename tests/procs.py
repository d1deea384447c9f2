"""Real fleet processes for system tests: each in its own process group, logs to a file, stopped
by signal, logs shown when a test fails."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

FLEET = [sys.executable, "-m", "fleet.cli_main"]


class Proc:
    def __init__(self, name: str, args: list[str], logdir: Path) -> None:
        self.name = name
        self.log_path = logdir / f"{name}.log"
        self._log = open(self.log_path, "wb")
        self.p = subprocess.Popen(FLEET + args, stdout=self._log, stderr=subprocess.STDOUT,
                                  start_new_session=True)

    @property
    def pid(self) -> int:
        return self.p.pid

    def signal(self, sig: int) -> None:
        if self.p.poll() is None:
            os.killpg(self.p.pid, sig)

    def stop(self, timeout_s: float = 5.0) -> int:
        self.signal(signal.SIGCONT)
        self.signal(signal.SIGTERM)
        try:
            return self.p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.signal(signal.SIGKILL)
            return self.p.wait(timeout_s)
        finally:
            self._log.close()

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-4000:]
        except OSError:
            return ""


class Fleet:
    """A set of processes that are all stopped at the end; logs printed on failure."""

    def __init__(self, logdir: Path) -> None:
        self.logdir = logdir
        self.procs: dict[str, Proc] = {}

    def start(self, name: str, args: list[str]) -> Proc:
        p = Proc(name, args, self.logdir)
        self.procs[name] = p
        return p

    def stop_all(self) -> dict[str, int]:
        return {n: p.stop() for n, p in self.procs.items()}

    def dump_logs(self) -> str:
        return "\n".join(f"----- {n} -----\n{p.log()}" for n, p in self.procs.items())


def run_fleet(args: list[str], timeout_s: float = 20.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(FLEET + args, capture_output=True, text=True, timeout=timeout_s)


def snapshot(config: Path, wait_s: float = 3.0) -> dict:
    r = run_fleet(["gcs", "snapshot", "--config", str(config), "--json", "--wait", str(wait_s)])
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def statuses(snap: dict) -> dict[int, str]:
    return {d["uav"]: d["status"] for d in snap["drones"]}


