"""A daemon's local interface keeps answering its worker through a 1 | 2 partition.

Each drone's daemon is in its own network namespace; a stand-in worker process per drone asks
its daemon's view over the local socket every 0.1 s for 15 s while the partition is on.  Before
``fleet.peer.zconf.runtime_env`` a cut-off daemon's local session went silent for about 10 s
in most runs (zenoh closing the links to the far side with SO_LINGER blocked its receiving
runtime's threads).
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from tests.faults.fleets import lab_daemons

pytestmark = [pytest.mark.faults, pytest.mark.system]

ASKER = """
import sys, time
from fleet.peer.local import LocalClient
with LocalClient(sys.argv[1], declare_alive=False) as c:
    c.wait_daemon(10)
    print("up", flush=True)
    sys.stdin.readline()
    t_end = time.monotonic() + float(sys.argv[2])
    worst, at = 0.0, 0.0
    while time.monotonic() < t_end:
        t0 = time.monotonic()
        try:
            c.wait_view(20.0)
        except Exception:  # a LinkError after 20 s: as silent as it gets
            pass
        if time.monotonic() - t0 > worst:
            worst, at = time.monotonic() - t0, t0
        time.sleep(0.1)
    print(f"{worst:.3f} {at:.3f}", flush=True)
"""


def test_the_local_interface_answers_through_a_partition(tmp_path, fleet, netlab):
    lab, cfg, _path = lab_daemons(tmp_path, fleet, netlab)
    askers = {u: subprocess.Popen([sys.executable, "-c", ASKER, cfg.local_endpoint(u), "15"],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
              for u in (1, 2)}
    try:
        for p in askers.values():
            assert p.stdout is not None and p.stdout.readline().strip() == "up"
        t_cut = time.monotonic()
        lab.partition([1], [2, 3])
        for p in askers.values():
            assert p.stdin is not None
            p.stdin.write("go\n")
            p.stdin.flush()
        worst = {}
        for u, p in askers.items():
            assert p.stdout is not None
            w, at = p.stdout.readline().split()
            worst[u] = (float(w), round(float(at) - t_cut, 2))
    finally:
        for p in askers.values():
            p.kill()
            p.wait(5)
            for f in (p.stdin, p.stdout):
                if f is not None:
                    f.close()
        lab.heal()
    print(f"longest view round trip during the partition (s, at s after the cut): {worst}")
    assert all(w < 1.0 for w, _at in worst.values()), (worst, fleet.dump_logs())
