"""A shortened run of ``bench/scale.py`` (3 daemons, a full mesh and through a router, 2 s
windows): the JSON the full-size benchmark prints, from real daemons and a real router; the
full run (3 to 48 drones) is docs/real-drones.md, section 10."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.system]
ROOT = Path(__file__).resolve().parents[2]


def test_the_scale_benchmark_prints_every_figure_for_both_shapes():
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "scale.py"), "--sizes", "3",
                          "--window-s", "2", "--cycles", "3"],
                         capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout)
    for shape, routers in (("mesh", 0), ("routers", 1)):
        r = res[shape]["3"]
        assert r["drones"] == 3 and r["routers"] == routers and r["unseen_at_start"] == 0
        for key in ("cpu_pct", "rss_mb", "fanin_p50_ms", "fanin_p99_ms", "acquire_p50_ms",
                    "busiest_msgs_s"):
            assert isinstance(r[key], (int, float)) and r[key] > 0, (shape, key, r[key])
        assert r["fanin_near_hz_per_drone"] >= 7.0  # each of the 3 at its 10 Hz, heard
        assert r["fanin_far_hz_per_drone"] is None  # one site: nobody is far
        assert r["acquire_samples"] >= 1
    assert res["routers"]["3"]["routers_cpu_pct"] > 0
    assert set(res["cpu_growth_3_to_3"]) == {"mesh", "routers"}
    assert res["target"]["routers_cpu_growth_max"] == 3.0
