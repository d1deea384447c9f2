"""Full-stack mission benchmark, the processes' side: CPU and peak memory per process kind.

Runs ``fleet sim mission`` (real processes, real time) ``--runs`` times with seeds
``--seed0 ..``, samples every process it started from ``/proc`` twice a second (user+system
CPU, ``VmHWM`` peak resident memory), and prints JSON only: per kind (``sim`` the vehicles and
world, ``camera`` a renderer, ``peer``, ``worker``, ``launcher``) the mean CPU in % of one core
over each process's life (median and max over processes and runs) and the peak RSS (max), the
worker's camera frames per second (frames its vision thread processed / its life) and the
renderers' frame rate, plus each run's discs delivered and completion time from its report.
``cpu_pct_at_15_fps_derived``: the worker's CPU without its frame threads (vision, camera
reader; their own ``time.thread_time``) plus 15 times their CPU per frame, for when the
renderers of a busy machine cannot keep 15 frames/s.  ``worker+camera`` is the old worker's
cost, rendering included (before the camera moved into the simulator, about 46 % and 195 MB
were measured): the baseline for the ratio.
(This script is the camera/worker part of issue 11's benchmark; the mission figures of that
issue are measured by the mission's own benchmark code.)

    .venv/bin/python bench/mission_sim.py [--runs 5] [--seed0 0] [--out DIR] [-- more args]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
TICK_S = os.sysconf("SC_CLK_TCK")
KINDS = (("sim world", "sim"), ("sim camera", "camera"), ("sim mission", "launcher"),
         (" peer ", "peer"), (" worker ", "worker"))


def _kind(cmdline: str) -> str | None:
    for needle, kind in KINDS:
        if needle in f" {cmdline} ":
            return kind
    return None


def _children(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as f:
                    kids = [int(x) for x in f.read().split()]
                out += kids
                todo += kids
        except OSError:
            continue
    return out


def _sample(pid: int):
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open(f"/proc/{pid}/status") as f:
            hwm = next((int(line.split()[1]) for line in f if line.startswith("VmHWM")), 0)
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
    except (OSError, StopIteration, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / TICK_S, hwm / 1024, cmd


def private_fleet(src: Path, out_dir: Path) -> Path:
    """``src`` with ports and a fleet name of this run's own (no cross-talk with other runs
    on the machine: the demo's fleet file has fixed MAVLink and zenoh ports)."""
    import msgspec

    from fleet import config as fconfig
    from fleet.sim.process import free_udp_block
    from tests.ports import free_ports

    cfg = fconfig.load(src)
    n = len(cfg.uav)
    tcp, mav = free_ports(n), free_udp_block(n)
    uavs = [msgspec.structs.replace(
        u, listen=[f"tcp/127.0.0.1:{tcp[i]}"], connect=[f"tcp/127.0.0.1:{tcp[j]}" for j in range(i)],
        local="",  # the default: /tmp/fleet-<fleet>-<uav>.sock, this run's own by its name
        mavlink=f"udpin:127.0.0.1:{mav + i}") for i, u in enumerate(cfg.uav)]
    cfg = msgspec.structs.replace(cfg, uav=uavs, fleet=f"bench{os.getpid()}")
    path = out_dir / "fleet.toml"
    path.write_text(fconfig.dumps(cfg))
    return path


def run_once(seed: int, extra: list[str], out_dir: Path) -> dict:
    fleet = private_fleet(ROOT / "deploy" / "local.toml", out_dir)
    cmd = [sys.executable, "-m", "fleet.cli_main", "sim", "mission", "--no-live", "--seed",
           str(seed), "--config", str(fleet), "--out", str(out_dir), *extra]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    log = open(out_dir / f"launcher-{seed}.log", "wb")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env)
    seen: dict[int, dict] = {}
    while proc.poll() is None:
        now = time.monotonic()
        for pid in [proc.pid, *_children(proc.pid)]:
            s = _sample(pid)
            if s is None:
                continue
            rec = seen.setdefault(pid, {"first_s": now, "kind": None})
            rec.update(cpu_s=s[0], rss_mb=max(s[1], rec.get("rss_mb", 0.0)), last_s=now)
            # the newest command line: a child sampled between fork and exec has its parent's
            rec["kind"] = _kind(s[2]) or rec["kind"]
        time.sleep(0.5)
    log.close()
    reports = sorted(out_dir.glob("mission-*/report.json"), key=os.path.getmtime)
    report = json.loads(reports[-1].read_text()) if reports else {}
    procs = [dict(r, life_s=r["last_s"] - r["first_s"]) for r in seen.values()
             if r["kind"] and r["last_s"] - r["first_s"] > 5.0]
    fps, threads = {}, {}
    for name, path in report.get("logs", {}).items():
        text = Path(path).read_text(errors="replace")
        m = re.search(r"'vision': \{'frames': (\d+)", text)
        if m and name.startswith("worker"):
            fps[name] = int(m.group(1))
            v = re.search(r"'thread_cpu_s': ([\d.]+)", text)
            c = re.search(r"'reader_cpu_s': ([\d.]+)", text)
            if v and c:  # the worker's CPU spent on frames: its vision and reader threads
                threads[name] = float(v.group(1)) + float(c.group(1))
        m = re.search(r"camera stopped: \{'taken': (\d+)", text)
        if m:
            fps[name] = int(m.group(1))
    return {"seed": seed, "procs": procs, "frames": fps, "frame_cpu_s": threads,
            "exit": proc.returncode,
            "discs": report.get("discs"), "delivered": report.get("discs_delivered"),
            "completion_s": report.get("completion_s"), "wall_s": report.get("wall_s")}


def summarise(runs: list[dict]) -> dict:
    kinds: dict[str, list] = {}
    for r in runs:
        for p in r["procs"]:
            kinds.setdefault(p["kind"], []).append(p)
    out = {}
    for kind, ps in sorted(kinds.items()):
        cpu = [100 * p["cpu_s"] / p["life_s"] for p in ps]
        out[kind] = {"processes": len(ps), "cpu_pct_median": round(statistics.median(cpu), 1),
                     "cpu_pct_max": round(max(cpu), 1),
                     "peak_rss_mb_max": round(max(p["rss_mb"] for p in ps), 1)}
    life = {k: statistics.median(p["life_s"] for p in ps) for k, ps in kinds.items()}
    wf = [n / life["worker"] for r in runs for k, n in r["frames"].items() if k.startswith("worker")]
    cf = [n / life["camera"] for r in runs for k, n in r["frames"].items() if k.startswith("camera")]
    if wf:
        out["worker"]["frames_per_s_median"] = round(statistics.median(wf), 1)
    if cf:
        out["camera"]["frames_per_s_median"] = round(statistics.median(cf), 1)
    per_frame = [r["frame_cpu_s"][k] / n for r in runs for k, n in r["frames"].items()
                 if k in r["frame_cpu_s"] and n > 0]
    if per_frame and "worker" in out:
        # the worker at 15 frames/s, from what this run measured: its CPU without the frame
        # threads (per second of life) + 15 x their CPU per frame
        rest = statistics.median(
            (p["cpu_s"] - statistics.median(r["frame_cpu_s"].values())) / p["life_s"]
            for r in runs for p in r["procs"] if p["kind"] == "worker" and r["frame_cpu_s"])
        pf = statistics.median(per_frame)
        out["worker"]["frame_threads_cpu_ms_per_frame"] = round(1000 * pf, 2)
        out["worker"]["cpu_pct_at_15_fps_derived"] = round(100 * (rest + 15 * pf), 1)
    if "worker" in out and "camera" in out:
        both = out["worker"]["cpu_pct_median"] + out["camera"]["cpu_pct_median"]
        out["worker+camera"] = {"cpu_pct_median": round(both, 1),
                                "baseline_old_worker_cpu_pct": 46.0,
                                "worker_ratio_to_baseline": round(
                                    out["worker"]["cpu_pct_median"] / 46.0, 2)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--out", default=None, help="keep the run folders here (default: a "
                                                "temporary folder, removed)")
    ap.add_argument("extra", nargs="*", help="after --: more `fleet sim mission` arguments")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="fleet-bench-mission-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        runs = [run_once(args.seed0 + k, args.extra, out) for k in range(args.runs)]
    print(json.dumps({
        "load_average_1min_at_end": round(os.getloadavg()[0], 1), "cores": os.cpu_count(),
        "runs": [{k: r[k] for k in ("seed", "exit", "discs", "delivered", "completion_s",
                                    "wall_s")} for r in runs],
        "per_process_kind": summarise(runs),
        "targets": {"worker_cpu_pct_below": 30.0, "worker_peak_rss_mb_below": 250.0,
                    "worker_frames_per_s": 15.0}}, indent=1))
    return 0 if all(r["exit"] == 0 for r in runs) else 1


if __name__ == "__main__":
    raise SystemExit(main())
