"""``fleet zone status|hold|clear``: operator tools for the drop-zone lease.

``clear`` is answered: every daemon alive or stale acknowledges it on its ack key
(:mod:`fleet.gcs.command`); the command prints who did and exits non-zero naming one that
did not by ``--deadline``.

``hold`` acts as one drone's worker for a few cycles through that drone's daemon (its local
interface) and prints, with ``--json``, one object per line:
``{"event": "request"|"enter"|"exit"|"abort"|"timeout", "t": time.time(), ...}``.  "enter" comes
only once the lease is held with margin, "exit" before the release is sent, and "abort" at the
moment it stops counting itself inside: on a MustExit, a lost daemon, or its own deadline
coming up without a renewal (it fences itself on this host's monotonic clock).  "enter" also
says ``daemon_acquire_ms``: the protocol's part, from the daemon receiving the request to the
lease being held (the rest is the local interface's two hops).
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import threading
import time
from typing import Any

from fleet import config as fconfig
from fleet.errors import ConfigError
from fleet.stopping import on_stop_signals

FENCE_LEAD_S = 0.25  # stop counting ourselves inside this long before the deadline


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("zone", help="drop-zone lease: status, hold, clear")
    zs = p.add_subparsers(dest="zone_command", metavar="COMMAND", required=True)
    st = zs.add_parser("status", help="each zone's holder, epoch, lease left and queue")
    st.add_argument("-c", "--config", required=True)
    st.add_argument("--json", action="store_true")
    st.set_defaults(func=status_main)
    h = zs.add_parser("hold", help="request, hold and release a zone as drone ID's worker")
    h.add_argument("-c", "--config", required=True)
    h.add_argument("--uav", type=int, required=True)
    h.add_argument("--zone", default=None)
    h.add_argument("--seconds", type=float, required=True, help="how long to hold each time")
    h.add_argument("--seconds-max", type=float, default=None,
                   help="hold a uniform random time between --seconds and this (seeded)")
    h.add_argument("--seed", type=int, default=0, help="seed of the random hold times")
    h.add_argument("--cycles", type=int, default=1)
    h.add_argument("--timeout", type=float, default=60.0, help="longest wait for a grant, s")
    h.add_argument("--json", action="store_true")
    h.set_defaults(func=hold_main)
    c = zs.add_parser("clear", help="end the claim of a LOST drone on a zone (operator override)")
    c.add_argument("-c", "--config", required=True)
    c.add_argument("--uav", type=int, required=True, help="the lost drone")
    c.add_argument("--zone", default=None)
    c.add_argument("--force", action="store_true", help="even if the drone does not look lost")
    c.add_argument("--operator", default="")
    c.add_argument("--deadline", type=float, default=3.0,
                   help="seconds to wait for every reachable daemon's answer")
    c.set_defaults(func=clear_main)


def _zone(cfg: fconfig.FleetConfig, name: str | None) -> str:
    names = [z.name for z in cfg.zone]
    if name is None:
        if len(names) != 1:
            raise ConfigError("--zone", f"the fleet has zones {names}: say which")
        return names[0]
    if name not in names:
        raise ConfigError("--zone", f"no zone {name!r}; zones are {names}")
    return name


class Printer:
    def __init__(self, as_json: bool, uav: int) -> None:
        self.as_json = as_json
        self.uav = uav

    def __call__(self, event: str, t: float | None = None, **fields: Any) -> None:
        """Print one event; ``t`` (default: now) is when it happened, by ``time.time()``."""
        rec = {"event": event, "t": time.time() if t is None else t, "uav": self.uav, **fields}
        if self.as_json:
            print(json.dumps(rec), flush=True)
        else:
            extra = " ".join(f"{k}={v}" for k, v in fields.items())
            print(f"{time.strftime('%H:%M:%S')} {event} {extra}".rstrip(), flush=True)


def hold_main(args: argparse.Namespace) -> int:
    from fleet.peer.local import LocalClient

    cfg = fconfig.load(args.config)
    cfg.member(args.uav)
    zone = _zone(cfg, args.zone)
    out = Printer(args.json, args.uav)
    args.rng = random.Random(args.seed)
    stop = on_stop_signals("zone client")
    with LocalClient(cfg.local_endpoint(args.uav)) as client:
        client.wait_daemon(10.0)
        for cycle in range(1, args.cycles + 1):
            tag = {"cycle": cycle} if args.cycles > 1 else {}
            code = _one_cycle(client, zone, args, out, stop, tag)
            if code:
                return code
    return 0


def _one_cycle(client, zone: str, args, out: Printer, stop: threading.Event,
               tag: dict[str, int]) -> int:
    client.lease_updates_nowait(zone)  # forget what an earlier cycle left
    t_request = time.time()
    client.request_lease(zone)
    out("request", t=t_request, **tag)  # printed after sending: the write is not in the wait
    give_up = time.monotonic() + args.timeout
    deadline = epoch = None
    protocol: dict[str, float] = {}
    while deadline is None:
        if stop.is_set() or time.monotonic() > give_up:
            client.release_lease(zone)
            out("timeout", reason="interrupted" if stop.is_set() else "no grant", **tag)
            return 3
        if not client.daemon_alive:
            out("abort", reason="daemon lost while waiting", **tag)
            return 4
        for t_rx, upd in client.wait_lease_updates(zone, 0.1):
            if upd.holding and upd.event in ("entered", "status", "renewed"):
                deadline = min(upd.deadline_mono_s, t_rx + upd.remaining_s)
                epoch = upd.epoch
                if upd.acquire_s is not None:
                    protocol = {"daemon_acquire_ms": round(upd.acquire_s * 1000, 3)}
    # the fence on the machine clock, for histories (the deadline is on this host's monotonic)
    out("enter", epoch=epoch, fence_t=round(time.time() + deadline - time.monotonic(), 4),
        **protocol, **tag)
    hold_s = args.seconds
    if args.seconds_max is not None and args.seconds_max > args.seconds:
        hold_s = args.rng.uniform(args.seconds, args.seconds_max)
    end = time.monotonic() + hold_s
    while True:
        now = time.monotonic()
        if not client.daemon_alive:
            out("abort", reason="daemon lost", **tag)
            return 4
        wake = min(end, deadline - FENCE_LEAD_S, now + 0.1) - now
        for t_rx, upd in client.wait_lease_updates(zone, wake):
            if upd.event == "must_exit" or (upd.epoch == epoch and not upd.holding
                                             and upd.event != "status"):
                out("abort", reason=upd.reason or upd.event, **tag)
                return 5
            if upd.holding and upd.epoch == epoch:
                new = min(upd.deadline_mono_s, t_rx + upd.remaining_s)
                if new > deadline + 0.05 and upd.event == "renewed":
                    out("fence", epoch=epoch,
                        fence_t=round(time.time() + new - time.monotonic(), 4), **tag)
                deadline = max(deadline, new)
        now = time.monotonic()
        if now >= deadline - FENCE_LEAD_S:
            out("abort", reason="lease expiring without renewal", **tag)
            return 5
        if now >= end or stop.is_set():
            break
    out("exit", **tag)
    client.release_lease(zone)
    _wait_idle(client, zone)
    return 0


def _wait_idle(client, zone: str, timeout_s: float = 1.0) -> None:
    """Wait (bounded) until the daemon confirms the release, so that closing our session, and
    with it the worker token, cannot overtake the release."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and client.daemon_alive:
        if any(u.phase == "idle" for _, u in client.wait_lease_updates(zone, 0.1)):
            return


def _views(cfg: fconfig.FleetConfig, wait_s: float = 1.5) -> list:
    import zenoh

    from fleet.wire import messages as m
    from fleet.keys import Keys
    from fleet.peer import zconf
    from fleet.trust.files import default_operator

    keys = Keys(cfg.fleet)
    with zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(), "fleet zone") as s:
        views: dict[int, Any] = {}
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and len(views) < len(cfg.uav):
            for reply in s.get(keys.uav_all("view"), timeout=0.5, target=zenoh.QueryTarget.ALL,
                               consolidation=zenoh.ConsolidationMode.NONE):
                if reply.ok is not None:
                    try:
                        v = m.decode(reply.ok.payload.to_bytes(), m.FleetView)
                    except Exception:
                        continue
                    views[v.uav] = v
        return list(views.values())


def status_main(args: argparse.Namespace) -> int:
    from fleet.consensus.status import merge_zones

    cfg = fconfig.load(args.config)
    zones = merge_zones(_views(cfg))
    for z in cfg.zone:
        zones.setdefault(z.name, {"holder": None, "remaining_s": None, "epoch": None,
                                  "queue": [], "voters": []})
    if args.json:
        print(json.dumps({"fleet": cfg.fleet, "zones": zones}))
        return 0
    for name, z in zones.items():
        holder = z["holder"] if z["holder"] is not None else "-"
        print(f"zone {name}: holder {holder}, lease left {z['remaining_s']} s, epoch "
              f"{z['epoch']}, queue {' '.join(map(str, z['queue'])) or '-'}, voters answering "
              f"{len(z['voters'])}/{len(cfg.uav)}")
    return 0


def clear_main(args: argparse.Namespace) -> int:

    from fleet.wire.zone import Clear, encode
    from fleet.gcs.observer import Observer
    from fleet.keys import Keys
    from fleet.peer import zconf
    from fleet.trust.files import default_operator

    cfg = fconfig.load(args.config)
    cfg.member(args.uav)
    zone = _zone(cfg, args.zone)
    with Observer(cfg) as obs:
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not obs.settled():
            time.sleep(0.05)
        statuses = {d["uav"]: d["status"] for d in obs.snapshot()["drones"]}
    status = statuses[args.uav]
    if status in ("alive", "stale") and not args.force:
        print(f"fleet: drone {args.uav} is {status}, not lost: it clears its own lease. "
              "Use --force only if you know it is out of the zone.", file=sys.stderr)
        return 2
    views = _views(cfg)
    epoch = max((z.epoch for v in views for z in v.zones if z.zone == zone), default=0)
    from fleet.gcs.command import close_bounded, new_cmd_id, send

    cmd_id = new_cmd_id()
    clear = Clear(zone=zone, uav=0, epoch=epoch, stamp=int(time.time() * 1000) << 16,
                  target_uav=args.uav, cmd_id=cmd_id)
    keys = Keys(cfg.fleet)
    others = [u for u, st in statuses.items() if st in ("alive", "stale")]  # who can answer
    s = zconf.open_session(cfg, default_operator(cfg), cfg.gcs_session(),
                          "fleet zone clear")
    try:
        out = send(s, keys, keys.command("zone/clear"), encode(clear), "zone_clear", cmd_id,
                   others, args.deadline)
    finally:
        close_bounded(s)
    print(f"clear drone {args.uav} ({status}) from zone {zone} at epoch {epoch}: "
          + "; ".join(out.lines()))
    if not out.answers:
        print("fleet: no daemon answered the zone clear", file=sys.stderr)
        return 1
    if out.silent:
        print(f"fleet: no answer to the zone clear from drone(s) "
              f"{', '.join(map(str, out.silent))} within {args.deadline:g} s", file=sys.stderr)
    return out.exit_code()
