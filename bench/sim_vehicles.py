"""How many simulated PX4 vehicles one process keeps in real time, and the CPU each one costs.

Each run puts N vehicles (one runner thread, PX4 onboard default streams, gusts on) in the air
by real MAVLink commands and into OFFBOARD, fed 20 Hz position setpoints and a 1 Hz heartbeat
each by a separate sender process (as the workers would), lets them settle, then measures the
runner thread's CPU time and its late and dropped ticks over a window.  N grows until a run no
longer keeps real time.  The baseline is a single vehicle measured in the same run.  Prints
JSON only, on stdout (each run's line also goes to stderr as it finishes).

    .venv/bin/python bench/sim_vehicles.py [--window-s 4] [--max 256]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time

from pymavlink.dialects.v20 import common as mav

from fleet.px4 import packets
from fleet.sim.process import free_udp_block
from fleet.sim.runner import Runner, RunnerStats
from fleet.sim.vehicle import SimVehicle, VehicleConfig

GCS = mav.MAVLink(None, srcSystem=255, srcComponent=190)


def _deliver(v: SimVehicle, msg, now: float) -> None:
    v.handle(mav.MAVLink(None).parse_buffer(msg.pack(GCS))[0], now)


def sender(ports: list[int], duration_s: float) -> int:
    """Stream setpoints (hover at 3 m) at 20 Hz and heartbeats at 1 Hz to every vehicle."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = mav.MAVLink(None, srcSystem=1, srcComponent=packets.COMPANION_COMPID)
    beat = packets.heartbeat_companion().pack(enc)
    frames = [packets.position_target_enu(i + 1, 0, 0.0, 0.0, 3.0).pack(enc)
              for i in range(len(ports))]
    t0 = time.monotonic()
    for k in range(int(duration_s * 20)):
        for port, frame in zip(ports, frames):
            sock.sendto(frame, ("127.0.0.1", port))
            if k % 20 == 0:
                sock.sendto(beat, ("127.0.0.1", port))
        delay = t0 + (k + 1) / 20 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return 0


def run(n: int, window_s: float, settle_s: float) -> dict:
    out_base = free_udp_block(n)
    sinks = []  # where the streams go; never read, as a busy companion would not be hurried
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", out_base + i))
        sinks.append(s)
    now = time.monotonic()
    vehicles = [SimVehicle(VehicleConfig(instance=i, base_port_in=0, base_port_out=out_base,
                                         seed=i, gps_warmup_s=0.0), now) for i in range(n)]
    runner = Runner(vehicles)
    try:
        for v in vehicles:
            _deliver(v, packets.command_long(v.sysid, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)), now)
            _deliver(v, packets.command_long(v.sysid, mav.MAV_CMD_NAV_TAKEOFF,
                                             packets.takeoff_params(v.alt0 + 3.0)), now)
        ports = [str(v.sock.getsockname()[1]) for v in vehicles]
        feed = subprocess.Popen([sys.executable, __file__, "--sender",
                                 str(settle_s + window_s + 2.0), *ports],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        stop = threading.Event()
        runner.run(stop, settle_s)
        for v in vehicles:
            _deliver(v, packets.command_long(v.sysid, mav.MAV_CMD_DO_SET_MODE,
                                             packets.set_mode_params("OFFBOARD")),
                     time.monotonic())
        airborne = sum(1 for v in vehicles if v.s.u_m > 2.0)
        runner.stats = RunnerStats()
        tx0 = sum(v.counts["tx"] for v in vehicles)
        cpu0, wall0 = time.thread_time(), time.monotonic()
        runner.run(stop, window_s)
        cpu, wall = time.thread_time() - cpu0, time.monotonic() - wall0
        st = runner.statistics()
        sent = sum(v.counts["tx"] for v in vehicles) - tx0
        offboard = sum(1 for v in vehicles if v.ap.mode == "OFFBOARD")
        feed.kill()
        feed.wait()
        return {
            "vehicles": n,
            "airborne": airborne,
            "offboard_at_end": offboard,
            "cpu_fraction": round(cpu / wall, 4),
            "cpu_per_vehicle": round(cpu / wall / n, 5),
            "msgs_per_s_per_vehicle": round(sent / wall / n, 1),
            "ticks": st.ticks,
            "late_ticks": st.late_ticks,
            "dropped_ticks": st.dropped_ticks,
            "max_lag_ms": round(st.max_lag_s * 1000, 1),
            "real_time": st.keeps_real_time(),
        }
    finally:
        runner.close()
        for s in sinks:
            s.close()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--sender"]:
        return sender([int(p) for p in argv[2:]], float(argv[1]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window-s", type=float, default=4.0)
    ap.add_argument("--settle-s", type=float, default=3.0)
    ap.add_argument("--max", type=int, default=256)
    args = ap.parse_args(argv)
    baseline = run(1, args.window_s, args.settle_s)
    runs = []
    largest = 1 if baseline["real_time"] else 0
    for n in (8, 16, 24, 32, 48, 64, 96, 128, 192, 256):
        if n > args.max:
            break
        r = run(n, args.window_s, args.settle_s)
        if not r["real_time"]:  # a shared machine: one more try before calling it
            r = {**run(n, args.window_s, args.settle_s), "first_try": r}
        runs.append(r)
        print(json.dumps(r), file=sys.stderr)
        if not r["real_time"]:
            break
        largest = n
    at24 = next((r for r in runs if r["vehicles"] == 24), None)
    print(json.dumps({
        "bench": "sim_vehicles",
        "cores": os.cpu_count(),
        "tick_hz": 100,
        "default_streams_hz": "PX4 onboard: ATTITUDE 100, GLOBAL_POSITION_INT 50, "
                              "ATTITUDE_QUATERNION 50, LOCAL_POSITION_NED 30, ...",
        "baseline_1_vehicle": baseline,
        "runs": runs,
        "cpu_per_vehicle_at_24": at24["cpu_per_vehicle"] if at24 else None,
        "per_vehicle_cost_ratio_24_vs_1": (round(at24["cpu_per_vehicle"]
                                                 / baseline["cpu_per_vehicle"], 2)
                                           if at24 and baseline["cpu_per_vehicle"] else None),
        "largest_real_time": largest,
        "target_24_met": largest >= 24,
        "note": "largest_real_time is the largest N tried that kept real time (no dropped "
                "tick, <= 5 % late, one retry); the machine is shared, so CPU is noisy",
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
