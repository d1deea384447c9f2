"""Two field networks joined by zenoh routers (issue 16), each node in its own namespace
(tests/faults/sitelab.py): 3 drones per site as clients of their site's `fleet router`, the two
routers linked, the ground station a client of site a's router.

- every drone and the ground station see all six alive (during the cut, the ground station
  sees site a's three); the ground station hears site a's states at the full rate and site b's
  at the routers' `remote_state_hz` (zenoh's downsampling on the router link);
- a lease cycle runs across the sites (every drone enters; 0 overlaps);
- cutting the router link leaves each site seeing its own three alive and the other three
  lost, and keeps both sites (3 of 6 each: minorities) out of the zone; healing serves
  everyone again, still with 0 overlaps.

The holders (`fleet zone hold`) and the view probes run in the root namespace over each daemon's
local Unix socket, as the worker does on a drone.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from tests import lease_check as lc
from tests.faults import netns
from tests.faults.sitelab import SiteLab, two_site_fleet
from tests.wait import wait_for

pytestmark = [pytest.mark.faults, pytest.mark.system]
L = 1.5
REMOTE_HZ = 2.0


@pytest.fixture
def sitelab():
    why = netns.available()
    if why is not None:
        pytest.skip(f"fault tests: {why}")
    lab = SiteLab(netns.lab_prefix("s"), 3).open()
    yield lab
    lab.close()


def statuses(cfg) -> dict[int, dict[int, str]] | None:
    v = lc.views(cfg, timeout_s=1.0)
    return v and {u: {m.uav: m.status for m in fv.members} for u, fv in v.items()}


def gcs_snapshot(lab: SiteLab, path) -> dict[int, str]:
    r = subprocess.run(["ip", "netns", "exec", lab.gcs_ns(), sys.executable, "-m",
                        "fleet.cli_main", "gcs", "snapshot", "--config", str(path), "--json",
                        "--wait", "2"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr[-2000:]
    return {d["uav"]: d["status"] for d in json.loads(r.stdout)["drones"]}


def state_rates(lab: SiteLab, path, seconds: float) -> dict[int, float]:
    """States per second per drone as the ground station (a client of router a) hears them."""
    r = subprocess.run(["ip", "netns", "exec", lab.gcs_ns(), sys.executable, "-m",
                        "tests.faults.state_rates", str(path), str(seconds)],
                       capture_output=True, text=True, timeout=30 + seconds)
    assert r.returncode == 0, r.stderr[-2000:]
    return {int(u): hz for u, hz in json.loads(r.stdout.splitlines()[-1]).items()}


def test_two_sites_through_routers(tmp_path, fleet, sitelab):
    lab = sitelab
    cfg, path = two_site_fleet(lab, tmp_path, remote_state_hz=REMOTE_HZ,
                               lease=lc.fast_lease(L))
    for site in "ab":
        p = lab.start(lab.router_ns(site), f"router{site}",
                      ["router", "--config", str(path), "--name", f"r{site}"], tmp_path)
        fleet.procs[p.name] = p
    wait_for(lambda: all("links: 1 routers" in fleet.procs[f"router{s}"].log() for s in "ab"),
               20, "the two routers linked")
    for u in cfg.roster:
        fleet.procs[f"peer{u}"] = lab.start(lab.drone_ns(u), f"peer{u}",
                                            ["peer", "--config", str(path), "--uav", str(u)],
                                            tmp_path)
    lc.wait_mesh(cfg, timeout_s=25)
    assert set(gcs_snapshot(lab, path).values()) == {"alive"}  # the GCS on router a: all six
    rates = state_rates(lab, path, 4.0)
    print(f"states per second heard by the ground station on router a: {rates}")
    near = [rates[u] for u in cfg.roster[:3]]
    far = [rates[u] for u in cfg.roster[3:]]
    assert all(r > 0.8 * cfg.rates.state_hz for r in near), rates
    assert all(0.5 * REMOTE_HZ <= r <= 1.25 * REMOTE_HZ for r in far), rates

    loops = {u: lc.HoldLoop(fleet, path, u, 0.1) for u in cfg.roster}
    try:
        wait_for(lambda: all(loop.enters() for loop in loops.values()), 60,
                   "every drone of both sites served before the cut")
        t_cut = time.time()
        lab.cut()
        site_a, site_b = set(cfg.roster[:3]), set(cfg.roster[3:])

        def split():
            v = statuses(cfg)
            return v is not None and all(
                all(s == ("alive" if (w in site_a) == (u in site_a) else "lost")
                    for w, s in v[u].items()) for u in cfg.roster) and v

        wait_for(split, 20, "each site sees its own three alive and the other three lost")
        t_split = time.time()
        # a fresh ground station on site a's side of the cut: site a alive, site b lost (its
        # router may still be closing the dead link: asked again until a deadline)
        want = {u: "alive" if u in site_a else "lost" for u in cfg.roster}
        seen_gcs: list[dict[int, str]] = []
        try:
            wait_for(lambda: seen_gcs.append(gcs_snapshot(lab, path)) or seen_gcs[-1] == want,
                       20, "the ground station's view of the cut", every_s=0.5)
        except AssertionError as exc:
            raise AssertionError(f"{exc}: saw {seen_gcs}") from None
        wait_for(lambda: time.time() > max(t_split, t_cut + 4 * L), 15, "4 leases of cut")
        drops = (lab.dropped("a"), lab.dropped("b"))
        t_heal = time.time()
        lab.heal()
        wait_for(lambda: all(loop.enters(t_heal) for loop in loops.values()), 60,
                   "every drone served again after healing")
    finally:
        for loop in loops.values():
            loop.stop()
    rep = lc.report([s for loop in loops.values() for s in loop.streams()], label="two sites")
    during = {u: loop.enters(t_cut + L, t_heal) for u, loop in loops.items()}
    print(f"cut seen as a split after {t_split - t_cut:.2f} s; router drops {drops}; "
          f"entries during the cut {during}")
    assert all(d > 0 for d in drops)
    assert not any(during.values()), f"a minority site entered while cut off: {during}"
    assert rep.entries >= 2 * len(cfg.roster)
