"""Full-stack mission benchmark: ``fleet sim mission`` as ``make demo`` runs it (3 drones, 6 discs,
the paper's field, wind 3 m/s with 1 m/s gusts), over ``--runs`` seeds, real processes in real
time.  Prints JSON only.

Per run: mission time, discs delivered, pick attempts (descents) and picks held, each pick's
step time (start of the descent to the confirmed grasp), max drones in the drop zone, min
separation, and per process kind (launcher, sim, peer, worker, anything else the launcher
started) the CPU used as a fraction of one core over the process's life and its peak resident
memory (VmHWM), read from /proc every second, and the camera frames per second each worker's
vision thread processed and each renderer sent (from their logs).  Summary: median mission
time, runs with every disc delivered, attempts per delivered disc, pick success per attempt,
pick step p90, and per kind the mean CPU and the largest peak RSS.  The baseline, measured in
the same run: the same first ``--baseline-runs`` seeds in calm air (``--wind-m-s 0``); the
ratios wind / calm are what count (the machine is shared).  Beside them, the fast strategy
simulator's prediction for the same layouts (:func:`fleet.fastsim.predict.predict`) and its
ratio to the full stack's median, and ``calibration``: the figures the fast simulator's table
(:mod:`fleet.fastsim.calibration`) holds, measured in these runs (pick times by descents,
success per descent, time to search altitude, drops).

``--one-drone S``: instead, one drone's full stack (simulator, its camera at the camera
server's 15 frames per second, its peer and worker) for ``S`` seconds per run, so that the
machine is not saturated by three drones' renderers, and per run the frames per second the
camera took and sent and the worker's vision thread processed (between its first frame and its
stop, from their logs), with the worker's CPU (fraction of one core over its whole life, start-up
included) and peak RSS; the target is a worker at 15 frames per second under 30 % of a core and
under 250 MB.

    .venv/bin/python bench/mission_sim.py [--runs 5] [--baseline-runs 1] [--seed0 0]
    .venv/bin/python bench/mission_sim.py --one-drone 150 [--runs 1]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
TICK_S = 1.0
CLK = 100.0  # USER_HZ: /proc/<pid>/stat counts CPU time in these


def _proc_sample(pid: int) -> tuple[float, int] | None:
    """(CPU seconds so far, peak RSS in kB) of a live process, or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    cpu = (int(stat[11]) + int(stat[12])) / CLK
    hwm = next((int(line.split()[1]) for line in status.splitlines()
                if line.startswith("VmHWM:")), 0)
    return cpu, hwm


def _kind(name: str) -> str:
    return name.rstrip("0123456789") or name


def _free_tcp_ports(n: int) -> list[int]:
    """``n`` free loopback TCP ports below the ephemeral range (zenoh's own connections take
    ephemeral ones)."""
    rng, out = random.Random(), []
    while len(out) < n:
        p = rng.randrange(20000, 30000)
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", p))
            except OSError:
                continue
        if p not in out:
            out.append(p)
    return out


def private_fleet(out: Path, drones: int | None = None) -> Path:
    """deploy/local.toml on ports and sockets of its own: other runs on this machine use the
    same file's fixed ports; ``drones``: only the roster's first that many."""
    import msgspec

    from fleet import config as fconfig
    from fleet.sim.process import free_udp_block

    cfg = fconfig.load(str(ROOT / "deploy/local.toml"))
    if drones is not None:
        cfg = msgspec.structs.replace(cfg, uav=cfg.uav[:drones])
    ports, mav = _free_tcp_ports(len(cfg.uav)), free_udp_block(len(cfg.uav))
    uavs = [msgspec.structs.replace(
        u, listen=[f"tcp/127.0.0.1:{ports[i]}"],
        connect=[f"tcp/127.0.0.1:{ports[j]}" for j in range(i)],
        local=f"unixsock-stream/{out}/local-{u.id}.sock", mavlink=f"udpin:127.0.0.1:{mav + i}")
        for i, u in enumerate(cfg.uav)]
    path = out / "fleet.toml"
    path.write_text(fconfig.dumps(msgspec.structs.replace(cfg, uav=uavs)))
    return path


def one_run(seed: int, wind_m_s: float, out: Path, time_limit_s: float,
            drones: int | None = None) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "fleet.cli_main", "sim", "mission", "--no-live", "--seed",
           str(seed), "--wind-m-s", str(wind_m_s), "--out", str(out), "--time-limit-s",
           str(time_limit_s), "--config", str(private_fleet(out, drones))]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen: dict[str, dict] = {}  # name -> {pid, first, cpu, hwm, last}
    while proc.poll() is None and time.monotonic() - t0 < time_limit_s + 120:
        runs = sorted(out.glob("mission-*/pids.json"))
        pids = {}
        if runs:
            try:
                pids = json.loads(runs[-1].read_text())
            except ValueError:
                pids = {}
        now = time.monotonic()
        for name, pid in pids.items():
            s = _proc_sample(pid)
            if s is None:
                continue
            rec = seen.setdefault(name, {"pid": pid, "first": now, "cpu0": s[0]})
            rec.update(cpu=s[0], hwm=s[1], last=now)
        time.sleep(TICK_S)
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    rep_path = sorted(out.glob("mission-*/report.json"))
    rep = json.loads(rep_path[-1].read_text()) if rep_path else {}
    procs = {n: {"cpu_core": round((r["cpu"] - r["cpu0"]) / max(1e-3, r["last"] - r["first"]), 3),
                 "peak_rss_mb": round(r["hwm"] / 1024, 1)} for n, r in seen.items()}
    picks = rep.get("picks", {})
    layout, frames = _layout_and_frames(rep)
    drones = rep.get("drones", {}).values()
    return {"layout": layout, "frames_per_s": frames, "seed": seed, "wind_m_s": wind_m_s, "exit": proc.returncode,
            "stopped_because": rep.get("stopped_because"),
            "run_dir": str(rep_path[-1].parent) if rep_path else str(out),
            "mission_time_s": rep.get("mission_time_s"), "objects": rep.get("objects"),
            "delivered": rep.get("delivered"), "attempts": picks.get("attempts", 0),
            "held": picks.get("held", 0), "step_s": picks.get("step_s", []),
            "step_descents": [x for d in drones for x in d.get("pick_step_descents", [])],
            "to_search_alt_s": [d["timeline"][0][0] for d in drones if d.get("timeline")],
            "drop_s": [round(b[0] - a[0], 2) for d in drones for a, b in
                       zip(d.get("timeline", []), d.get("timeline", [])[1:]) if a[1] == "drop"],
            "max_in_drop_zone": rep.get("max_in_drop_zone"),
            "min_separation_m": rep.get("min_separation_m"), "procs": procs,
            "frame_rates": _frame_rates(rep)}


def _clock_s(line: str) -> float | None:
    """Seconds of the day of a log line's ``HH:MM:SS.mmm`` stamp."""
    try:
        h, m, s = line[:12].split(":")
        return int(h) * 3600 + int(m) * 60 + float(s)
    except ValueError:
        return None


def _frame_rates(rep: dict) -> dict:
    """Per worker and camera, frames per second over the time it was streaming: a worker's
    vision frames between its first frame and its stop, a camera's frames taken and sent
    between its ready line and its stop (from their logs)."""
    import re

    out = {}
    for name, path in rep.get("logs", {}).items():
        try:
            lines = Path(path).read_text(errors="replace").splitlines()
        except OSError:
            continue
        if name.startswith("worker"):
            first = next((ln for ln in lines if "vision: first frame" in ln), None)
            last = next((ln for ln in reversed(lines) if "'vision': {'frames':" in ln), None)
            if first and last:
                n = int(re.search(r"'vision': \{'frames': (\d+)", last).group(1))
                span = (_clock_s(last) - _clock_s(first)) % 86400
                out[name] = {"processed_per_s": round(n / span, 2) if span > 0 else None,
                             "span_s": round(span, 1)}
        elif name.startswith("camera"):
            first = next((ln for ln in lines if "; ready" in ln), None)
            last = next((ln for ln in reversed(lines) if "camera stopped:" in ln), None)
            if first and last:
                span = (_clock_s(last) - _clock_s(first)) % 86400
                taken = int(re.search(r"'taken': (\d+)", last).group(1))
                sent = int(re.search(r"'sent': (\d+)", last).group(1))
                out[name] = {"taken_per_s": round(taken / span, 2) if span > 0 else None,
                             "sent_per_s": round(sent / span, 2) if span > 0 else None,
                             "span_s": round(span, 1)}
    return out


def one_drone(runs: int, seed0: int, duration_s: float, tmp: Path) -> dict:
    """One drone's full stack, ``duration_s`` per run: the worker's frame rate, CPU and RSS."""
    rows = []
    for k in range(runs):
        r = one_run(seed0 + k, 3.0, tmp / f"one{k}", duration_s, drones=1)
        rates = r["frame_rates"]
        w, c = rates.get("worker1", {}), rates.get("camera1", {})
        p = r["procs"].get("worker1", {})
        rows.append({"seed": r["seed"], "worker_processed_per_s": w.get("processed_per_s"),
                     "camera_taken_per_s": c.get("taken_per_s"),
                     "camera_sent_per_s": c.get("sent_per_s"),
                     "worker_cpu_core": p.get("cpu_core"), "worker_peak_rss_mb": p.get("peak_rss_mb"),
                     "streaming_s": w.get("span_s"), "procs": r["procs"],
                     "attempts": r["attempts"], "held": r["held"]})
    ok = [x for x in rows if x["worker_processed_per_s"] is not None]
    return {"bench": "mission_sim --one-drone", "duration_s": duration_s, "runs": rows,
            "targets": {"worker_15_fps_under_30pct_core_and_250_mb": bool(ok) and all(
                x["worker_processed_per_s"] >= 14.0 and (x["camera_taken_per_s"] or 0) >= 14.5
                and x["worker_cpu_core"] < 0.30 and x["worker_peak_rss_mb"] < 250 for x in ok)},
            "note": "15 fps taken by the camera; about 3 % of frames are dropped on the way by "
                    "the camera server's simulated link (DeliverySpec.drop_rate), so a worker "
                    "that keeps up processes about 14.5 a second"}


def _layout_and_frames(rep: dict) -> tuple[list, dict]:
    """The discs' start positions (the truth file) and each worker's and camera's frames per
    second over its life (their closing log lines)."""
    import re

    layout = []
    truth = Path(rep.get("run", "")) / "truth.json"
    if truth.is_file():
        layout = [(d["e_m"], d["n_m"]) for d in json.loads(truth.read_text()).get("discs_start", [])]
    frames = {}
    wall = rep.get("wall_s") or 0.0
    for name, path in rep.get("logs", {}).items():
        try:
            text = Path(path).read_text(errors="replace")
        except OSError:
            continue
        m = (re.search(r"'vision': \{'frames': (\d+)", text) if name.startswith("worker")
             else re.search(r"camera stopped: \{'taken': (\d+)", text))
        if m and wall > 0:
            frames[name] = round(int(m.group(1)) / wall, 2)
    return layout, frames


def _p90(v: list[float]) -> float | None:
    return sorted(v)[max(0, math.ceil(0.9 * len(v)) - 1)] if v else None


def _frames_by_kind(runs: list[dict]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for r in runs:
        for n, f in r["frames_per_s"].items():
            out.setdefault(_kind(n), []).append(f)
    return out


def calibration(runs: list[dict]) -> dict:
    """The runs' figures in the shape of :data:`fleet.fastsim.calibration.MEASURED`, to compare
    with the fast simulator's table (and to update it from)."""
    descents = [x for r in runs for x in r.get("step_descents", [])]
    held, attempts = sum(r["held"] for r in runs), sum(r["attempts"] for r in runs)
    return {"pick_success_per_descent": round(held / attempts, 3) if attempts else None,
            "pick_first_descent_s": sorted(s for s, k in descents if k == 1),
            "pick_one_failure_s": sorted(s for s, k in descents if k == 2),
            "to_search_alt_s": sorted(t for r in runs for t in r.get("to_search_alt_s", [])),
            "drop_s": sorted(t for r in runs for t in r.get("drop_s", []))}


def prediction(runs: list[dict], wind_m_s: float) -> dict:
    """The fast simulator on each run's own layout (same field, roster, discs, weather), medians."""
    from fleet import config as fconfig
    from fleet.fastsim.predict import predict
    from fleet.mission import field as mfield

    field = mfield.load(str(ROOT / "deploy/field-paper.toml"))
    n = len(fconfig.load(str(ROOT / "deploy/local.toml")).uav)
    rows = [predict(field, r["layout"], n, seed=r["seed"], runs=3, wind_m_s=wind_m_s,
                    wind_gust_m_s=1.0, home_when_delivered=False)  # fleet sim mission's default
            for r in runs if r["layout"]]
    times = [x["mission_s"] for x in rows]
    return {"mission_time_s_median": statistics.median(times) if times else None,
            "per_run": [x["mission_s"] for x in rows]}


def summary(runs: list[dict]) -> dict:
    if not runs:
        return {"runs": 0}
    times = [r["mission_time_s"] for r in runs if r["mission_time_s"] is not None]
    attempts = sum(r["attempts"] for r in runs)
    held = sum(r["held"] for r in runs)
    delivered = sum(r["delivered"] or 0 for r in runs)
    steps = [s for r in runs for s in r["step_s"]]
    kinds: dict[str, list] = {}
    for r in runs:
        for n, p in r["procs"].items():
            kinds.setdefault(_kind(n), []).append(p)
    return {
        "runs": len(runs),
        "mission_time_s_median": statistics.median(times) if times else None,
        "runs_all_delivered": sum(1 for r in runs if r["delivered"] == r["objects"]),
        "discs_delivered": [r["delivered"] for r in runs],
        "attempts_per_delivered_disc": round(attempts / delivered, 2) if delivered else None,
        "pick_success_per_attempt": round(held / attempts, 3) if attempts else None,
        "pick_step_p90_s": _p90(steps),
        "max_in_drop_zone": max((r["max_in_drop_zone"] or 0) for r in runs),
        "min_separation_m": min((r["min_separation_m"] for r in runs
                                 if r["min_separation_m"] is not None), default=None),
        "frames_per_s_median": {k: statistics.median(v) for k, v in _frames_by_kind(runs).items()},
        "per_kind": {k: {"cpu_core_mean": round(statistics.mean(p["cpu_core"] for p in v), 3),
                         "peak_rss_mb_max": max(p["peak_rss_mb"] for p in v)}
                     for k, v in sorted(kinds.items())},
    }


CLOSE_M = 0.5  # two drones nearer than this: a run kept for a look, whatever it delivered


def keep_failed(runs: list[dict], keep: str | None) -> None:
    """Move the run folder of every run that did not deliver every disc, did not exit 0 or
    brought two drones closer than ``CLOSE_M`` out of the temporary folder (its logs, truth and
    recording are what a diagnosis needs); each such run's ``run_dir`` then names where it is
    kept, and the others' is set to None."""
    where: Path | None = Path(keep) if keep else None
    for r in runs:
        src = Path(r["run_dir"])
        sep = r.get("min_separation_m")
        close = sep is not None and sep < CLOSE_M
        if r["exit"] == 0 and r["delivered"] == r["objects"] and not close or not src.exists():
            r["run_dir"] = None
            continue
        if where is None:
            where = Path(tempfile.mkdtemp(prefix="fleet-bench-failed-"))  # 0700
        where.mkdir(mode=0o700, parents=True, exist_ok=True)
        dst = where / f"seed{r['seed']}-wind{r['wind_m_s']:g}-{src.name}"
        shutil.move(str(src), dst)
        r["run_dir"] = str(dst)
        print(f"kept the folder of a run that fell short: {dst}", file=sys.stderr)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--baseline-runs", type=int, default=1)
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--time-limit-s", type=float, default=600.0)
    ap.add_argument("--tmp", default=None, help="where the run folders go (removed at the end)")
    ap.add_argument("--keep-failed", default=None, metavar="DIR",
                    help="where the folders of runs that did not deliver every disc or did not "
                         "exit 0 are kept (default: a new private folder, made when needed)")
    ap.add_argument("--one-drone", type=float, default=None, metavar="S",
                    help="one drone's full stack for S seconds per run: the worker's frame rate")
    args = ap.parse_args()
    if args.one_drone is not None:
        with tempfile.TemporaryDirectory(prefix="fleet-bench-mission-", dir=args.tmp) as tmp:
            print(json.dumps(one_drone(args.runs, args.seed0, args.one_drone, Path(tmp)),
                             indent=1))
        return 0
    with tempfile.TemporaryDirectory(prefix="fleet-bench-mission-", dir=args.tmp) as tmp:
        wind = [one_run(args.seed0 + k, 3.0, Path(tmp) / f"w{k}", args.time_limit_s)
                for k in range(args.runs)]
        calm = [one_run(args.seed0 + k, 0.0, Path(tmp) / f"c{k}", args.time_limit_s)
                for k in range(args.baseline_runs)]
        keep_failed(wind + calm, args.keep_failed)
    w, c = summary(wind), summary(calm)
    pred = prediction(wind, 3.0)
    full, fast = w.get("mission_time_s_median"), pred["mission_time_s_median"]
    pred["ratio_predicted_over_full_stack"] = round(fast / full, 3) if full and fast else None

    def ratio(key):
        return round(w[key] / c[key], 3) if w.get(key) and c.get(key) else None
    print(json.dumps({
        "bench": "mission_sim", "wind": w, "baseline_calm": c, "fast_simulator": pred,
        "calibration": {"wind": calibration(wind), "calm": calibration(calm)},
        "ratio_wind_over_calm": {k: ratio(k) for k in ("mission_time_s_median",
                                                       "pick_success_per_attempt",
                                                       "pick_step_p90_s")},
        "targets": {"every_disc_every_run": w["runs_all_delivered"] == w["runs"],
                    "pick_success_per_attempt_ge_0.90": (w["pick_success_per_attempt"] or 0)
                    >= 0.90,
                    "pick_step_p90_le_25_s": (w["pick_step_p90_s"] or 1e9) <= 25.0,
                    "prediction_within_15_pct": pred["ratio_predicted_over_full_stack"] is not None
                    and abs(pred["ratio_predicted_over_full_stack"] - 1) <= 0.15,
                    "min_separation_ge_close_m": (w["min_separation_m"] or 0.0) >= CLOSE_M,
                    "max_one_in_drop_zone": w["max_in_drop_zone"] <= 1},
        "runs": wind + calm}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
