"""The local interface between a worker and its own peer daemon, on the drone itself.

Transport: a zenoh session over a Unix socket (``unixsock-stream/<runtime dir>/fleet-<fleet>-<uav>.sock``
by default, see :meth:`fleet.config.FleetConfig.local_endpoint`) that the daemon listens on and
the worker connects to; no scouting, no gossip, no TCP listener, and never connected to the fleet
session, so nothing of it crosses the fleet network.

Keys and messages (msgspec, :mod:`fleet.wire.messages`):

======================  ==================  =============================================
``local/worker/alive``  liveliness token    the worker is attached (the daemon mirrors it
                                            as ``fleet/<fleet>/alive/<uav>/worker``)
``local/daemon/alive``  liveliness token    the daemon is up; its loss means "fence now"
``local/worker/report`` worker -> daemon    ``WorkerReport``: mission state, position,
                                            battery, flight mode (at the state rate)
``local/worker/event``  worker -> daemon    ``WorkerEvent``, published on the drone's event key
``local/fleet/view``    daemon -> worker    ``FleetView`` at 2 Hz; also a queryable
``local/fleet/command`` daemon -> worker    ``Command`` from the ground station for this drone
``local/worker/ack``    worker -> daemon    ``WorkerAck``: its answer to one
``local/zone/...``      both ways           the drop-zone lease (see :mod:`fleet.consensus`)
``local/worker/work``   worker -> daemon    a work-sharing ``Message`` to publish
                                            (:mod:`fleet.peer.work`)
``local/fleet/work``    daemon -> worker    a work-sharing ``Message`` from a peer
======================  ==================  =============================================

:class:`LocalClient` is the worker's side.  Its callbacks only store the latest view and queue
commands and sharing messages; the worker's own thread makes every zenoh call.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any, TypeVar

import zenoh

from fleet.wire import messages as m
from fleet.errors import DecodeError, LinkError
from fleet.keys import LocalKeys
from fleet.wire import work as sm
from fleet.peer import zconf

T = TypeVar("T")
WORK_QUEUE = 512  # sharing messages waiting for the worker's tick (a few a second come)


class LocalClient:
    def __init__(self, endpoint: str, *, declare_alive: bool = True) -> None:
        self.endpoint = endpoint
        self.session = zenoh.open(zconf.local_config(endpoint, listen=False))
        self._lock = threading.Lock()
        self._lease_cv = threading.Condition(self._lock)
        self._view: m.FleetView | None = None
        self.commands: collections.deque[m.Command] = collections.deque(maxlen=64)
        self.bad = 0
        self._work: collections.deque[sm.Message] = collections.deque()
        self.work_stats = {"received": 0, "dropped": 0, "bad": 0}
        self.daemon_alive = False
        self.daemon_lost_at: float | None = None
        self._leases: dict[str, collections.deque[tuple[float, m.LeaseUpdate]]] = {}
        # every callback only decodes and stores: run on zenoh's own thread (zconf.direct)
        sub, d = self.session.declare_subscriber, zconf.direct
        self._subs = [
            sub(LocalKeys.VIEW, d(self._on_view)),
            sub(LocalKeys.COMMAND, d(self._on_command)),
            sub(LocalKeys.WORK_IN, d(self._on_work)),
            self.session.liveliness().declare_subscriber(LocalKeys.DAEMON_ALIVE,
                                                         d(self._on_daemon), history=True),
            sub("local/zone/*/status", d(self._on_lease)),
        ]
        self._token = (self.session.liveliness().declare_token(LocalKeys.WORKER_ALIVE)
                       if declare_alive else None)

    def _on_daemon(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            self.daemon_alive = alive
            if not alive:
                self.daemon_lost_at = time.monotonic()
            self._lease_cv.notify_all()

    def _decode(self, sample: zenoh.Sample, kind: type[T]) -> T | None:
        """Decode a sample from the daemon, or count it as bad (never raise in a callback)."""
        try:
            return m.decode(sample.payload.to_bytes(), kind)
        except DecodeError:
            self.bad += 1
            return None

    def _on_lease(self, sample: zenoh.Sample) -> None:
        upd = self._decode(sample, m.LeaseUpdate)
        if upd is None:
            return
        with self._lock:
            self._leases.setdefault(upd.zone, collections.deque(maxlen=256)).append(
                (time.monotonic(), upd))
            self._lease_cv.notify_all()

    # -- the drop-zone lease -----------------------------------------------------------------
    def request_lease(self, zone: str) -> None:
        self._lease_request(zone, "request")

    def release_lease(self, zone: str) -> None:
        self._lease_request(zone, "release")

    def _lease_request(self, zone: str, action: str) -> None:
        self.session.put(LocalKeys.zone(zone, "request"),
                         m.encode(m.LeaseRequest(action=action, stamp_s=time.time())),
                         **zconf.URGENT)

    def lease_updates_nowait(self, zone: str) -> list[tuple[float, m.LeaseUpdate]]:
        """Every lease update received since the last call, with its arrival time."""
        with self._lock:
            return self._take_leases(zone)

    def wait_lease_updates(self, zone: str, timeout_s: float) -> list[tuple[float, m.LeaseUpdate]]:
        """Like :meth:`lease_updates_nowait`, but waits up to ``timeout_s`` for one to come
        (or for the daemon to go away)."""
        with self._lock:
            self._lease_cv.wait_for(lambda: self._leases.get(zone) or not self.daemon_alive,
                                    timeout=max(0.0, timeout_s))
            return self._take_leases(zone)

    def _take_leases(self, zone: str) -> list[tuple[float, m.LeaseUpdate]]:
        """Drain the zone's queued updates (the caller holds ``self._lock``)."""
        q = self._leases.get(zone)
        if not q:
            return []
        out = list(q)
        q.clear()
        return out

    def wait_daemon(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not self.daemon_alive:
            if time.monotonic() > deadline:
                raise LinkError(f"no peer daemon at {self.endpoint} after {timeout_s} s")
            time.sleep(0.02)

    def _on_view(self, sample: zenoh.Sample) -> None:
        view = self._decode(sample, m.FleetView)
        if view is None:
            return
        with self._lock:
            self._view = view

    def _on_command(self, sample: zenoh.Sample) -> None:
        cmd = self._decode(sample, m.Command)
        if cmd is not None:
            self.commands.append(cmd)

    def _on_work(self, sample: zenoh.Sample) -> None:
        try:
            msg = m.decode(sample.payload.to_bytes(), sm.Message)
        except DecodeError:
            with self._lock:
                self.work_stats["bad"] += 1
            return
        with self._lock:
            if len(self._work) >= WORK_QUEUE:
                self.work_stats["dropped"] += 1  # the newest: the core heals a lost message
                return
            self._work.append(msg)
            self.work_stats["received"] += 1

    # -- work sharing ------------------------------------------------------------------------
    def put_work(self, msg: sm.Message) -> None:
        """Hand a message of this drone's sharing core to the daemon, which publishes it.  Never
        blocks (congestion control DROP: the worker's loop streams PX4 setpoints and must not
        wait on a hung daemon; the sharing core heals a lost message)."""
        self.session.put(LocalKeys.WORK_OUT, sm.encode(msg),
                         congestion_control=zenoh.CongestionControl.DROP)

    def work_nowait(self) -> list[sm.Message]:
        """Every peer message received since the last call, oldest first."""
        with self._lock:
            out = list(self._work)
            self._work.clear()
            return out

    def statistics(self) -> dict[str, Any]:
        with self._lock:
            return {"bad": self.bad, "commands": len(self.commands), "work": dict(self.work_stats)}

    def latest_view(self) -> m.FleetView | None:
        with self._lock:
            return self._view

    def put_report(self, report: m.WorkerReport) -> None:
        self.session.put(LocalKeys.REPORT, m.encode(report))

    def put_ack(self, ack: m.WorkerAck) -> None:
        """The worker's answer to an operator command (the daemon publishes it)."""
        self.session.put(LocalKeys.ACK, m.encode(ack))

    def put_event(self, kind: str, text: str = "", data: dict[str, Any] | None = None) -> None:
        ev = m.WorkerEvent(stamp_s=time.time(), kind=kind, text=text, data=data or {})
        self.session.put(LocalKeys.EVENT, m.encode(ev))

    def wait_view(self, timeout_s: float = 2.0) -> m.FleetView:
        """Ask the daemon for its view now; raises LinkError when it does not answer in time."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for reply in self.session.get(LocalKeys.VIEW, timeout=min(0.5, timeout_s)):
                if reply.ok is not None:
                    return m.decode(reply.ok.payload.to_bytes(), m.FleetView)
            time.sleep(0.05)  # daemon not reachable yet: the session is still connecting
        raise LinkError(f"no answer from the peer daemon at {self.endpoint} in {timeout_s} s")

    def close(self) -> None:
        if self._token is not None:
            self._token.undeclare()
        for s in self._subs:
            s.undeclare()
        self.session.close()

    def __enter__(self) -> "LocalClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
