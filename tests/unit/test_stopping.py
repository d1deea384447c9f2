"""Every long-running command stops on SIGTERM/SIGINT/SIGHUP, and a hung orderly stop cannot keep
it alive: the watchdog of fleet.stopping ends it with EXIT_FAILED after the grace, and a second
signal ends it at once.  Real processes, real signals."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from fleet.errors import EXIT_FAILED

CHILD = """
import logging, sys, time
logging.basicConfig(level=logging.INFO, stream=sys.stdout)
from fleet.stopping import on_stop_signals
stop = on_stop_signals("child", grace_s={grace})
print("ready", flush=True)
stop.wait(20)
print("asked", flush=True)
if {hang}:
    time.sleep(30)  # an orderly stop that hangs (a close that never returns)
sys.exit(0)
"""


def _child(grace: float, hang: bool) -> subprocess.Popen[str]:
    p = subprocess.Popen([sys.executable, "-c", CHILD.format(grace=grace, hang=hang)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    return p


def test_an_orderly_stop_exits_with_its_own_code():
    p = _child(5.0, hang=False)
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=10)
    assert p.returncode == 0 and "asked" in out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_hung_stop_is_ended_by_the_watchdog(sig):
    p = _child(0.5, hang=True)
    t0 = time.monotonic()
    p.send_signal(sig)
    out, _ = p.communicate(timeout=10)
    assert p.returncode == EXIT_FAILED, out
    assert time.monotonic() - t0 < 8.0  # the grace, not the 30 s hang
    assert "child: the orderly stop took longer than 0.5 s; exiting now" in out


def test_a_second_signal_ends_a_stopping_process_at_once():
    p = _child(30.0, hang=True)
    p.send_signal(signal.SIGTERM)
    assert p.stdout is not None and p.stdout.readline().strip() == "asked"
    p.send_signal(signal.SIGINT)
    out, _ = p.communicate(timeout=10)
    assert p.returncode == EXIT_FAILED
    assert "SIGINT again while stopping" in out
