"""The fast simulator's stand-in for the peer daemon's local link, so that the worker's own
work-sharing shell (:class:`fleet.worker.sharing.WorkSharing`) runs in it unchanged.

:class:`SimLink` gives one simulated drone what ``fleet.peer.local.LocalClient`` gives a
worker: ``put_work`` (broadcast to the other drones over the simulator's delayed bus),
``work_nowait`` (what has arrived), ``latest_view`` (the daemon's ``FleetView``, refreshed at
the fleet file's ``local_view_hz``) and ``put_event``.  The view follows what a daemon sees
when a drone is powered off at ``lost_at_s``: its state stops, so it is ``stale`` after
``stale_after_s``, and ``lost`` with its worker not alive when its liveliness tokens go with the
zenoh session, after the transport lease.  So the worker's own rules decide when a drone counts as
lost (``LOST_CONFIRM_S`` after that), who is in a minority and who rejoins.  Timing defaults
come from ``deploy/local.toml`` (2 s lease, 1 s stale, 2 Hz view).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleet.wire import messages as m

Msg = object


@dataclass(frozen=True)
class LinkTiming:
    transport_lease_s: float = 2.0  # deploy/local.toml [zenoh] lease_ms
    stale_after_s: float = 1.0  # [status] stale_after_s
    view_period_s: float = 0.5  # 1 / [rates] local_view_hz
    bus_delay_s: float = 0.05  # peer to peer through two daemons


@dataclass
class Fleet:
    """What every drone's link shares: the roster, when each drone went down, the bus."""

    roster: list[int]
    timing: LinkTiming = LinkTiming()
    lost_at_s: dict[int, float] = field(default_factory=dict)
    bus: list[tuple[float, int, Msg]] = field(default_factory=list)  # (due, dst, msg)
    now: float = 0.0
    events: dict[str, int] = field(default_factory=dict)

    def alive(self, uav: int) -> bool:
        return uav not in self.lost_at_s

    def status(self, uav: int, t: float) -> tuple[str, bool]:
        """(daemon status, worker alive) of ``uav`` as a daemon sees it at time ``t``."""
        down = self.lost_at_s.get(uav)
        if down is None or t < down + self.timing.stale_after_s:
            return "alive", True
        if t < down + self.timing.transport_lease_s:
            return "stale", True  # its tokens (daemon and worker) go with the zenoh session
        return "lost", False


class SimLink:
    def __init__(self, uav: int, fleet: Fleet, view_phase_s: float = 0.0) -> None:
        self.uav, self.fleet = uav, fleet
        self.view_phase_s = view_phase_s % fleet.timing.view_period_s
        self._view: m.FleetView | None = None
        self._view_t = -1.0

    def put_work(self, msg: Msg) -> None:
        f = self.fleet
        for u in f.roster:
            if u != self.uav and f.alive(u):
                f.bus.append((f.now + f.timing.bus_delay_s, u, msg))

    def work_nowait(self) -> list[Msg]:
        f = self.fleet
        if not f.bus:
            return []
        due = [x for x in f.bus if x[1] == self.uav and x[0] <= f.now]
        if not due:
            return []
        f.bus[:] = [x for x in f.bus if not (x[1] == self.uav and x[0] <= f.now)]
        return [x[2] for x in sorted(due, key=lambda x: x[0])]

    def latest_view(self) -> m.FleetView:
        f = self.fleet
        period = f.timing.view_period_s
        t = f.now - ((f.now - self.view_phase_s) % period)  # the last 2 Hz view
        if self._view is None or t != self._view_t:
            self._view_t = t
            members = []
            for u in f.roster:
                st, worker = f.status(u, t)
                members.append(m.MemberView(uav=u, status=st, worker_alive=worker))
            self._view = m.FleetView(uav=self.uav, stamp_s=t, members=members)
        return self._view

    def put_event(self, kind: str, text: str, data: dict) -> None:
        self.fleet.events[kind] = self.fleet.events.get(kind, 0) + 1
